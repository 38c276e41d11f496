"""Batch pipelines from a TOML config: validate, plan, run.

A config names the inputs, the stages with their parameters and the outputs::

    [input]
    paths = ["sprites/*.png"]        # files, globs and folders, relative to the config's folder

    [output]
    dir = "out"                      # NAME.mcdf for every input

Everything else has a default (every key is listed, with its default, in ``examples/pipeline.toml``
and in :func:`parse_config`). From Python::

    from mcdf import pipeline

    config = pipeline.load_config("pipeline.toml")   # ConfigError on any problem, before any work
    summary = pipeline.run(config)                   # also written to OUT/summary.json
    summary["counts"]                                # {'inputs': 6, 'done': 6, 'skipped': 0, 'failed': 0}

Each item is independent: one that fails is reported (with the stage and plugin at
fault) and the others go on. Every output is written atomically, and a stamp per item
(``OUT/.mcdf-stamps/NAME.json``: a hash of the input's bytes, of the settings that shape
its outputs and of the mcdf version) lets a re-run skip what is up to date, so an
interrupted batch resumes where it stopped.

Executors: ``inprocess``; ``process`` (the default), a local pool of spawned processes, one
per core; ``dask``, a Dask distributed cluster (``pip install 'mcdf[dask]'``). Work items
are a path and the config, so nothing big is pickled; with a pool or a cluster the
workers load the installed plugins themselves (a custom ``registry`` needs ``inprocess``).
"""

from __future__ import annotations

import dataclasses
import functools
import glob
import hashlib
import inspect
import json
import math
import os
import re
import shutil
import time
import tomllib
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from mcdf import __version__
from mcdf.atomic import atomic_output, atomic_write_bytes
from mcdf.errors import McdfError, StageError
from mcdf.model import OUTLINE_METRICS
from mcdf.stages import StageRegistry

#: Executors ``[run] executor`` may name.
EXECUTORS = ("process", "inprocess", "dask")
#: Folder (inside the output folder) holding one stamp per item.
STAMP_DIR = ".mcdf-stamps"
SUMMARY_NAME = "summary.json"
#: The pipeline steps timed per item, in order.
STEPS = ("load", "encode", "write", "render", "export", "metrics")
MAX_FIELD_SIZE = 8192
MAX_INPUT_PIXELS = 64 * 1024 * 1024


class ConfigError(McdfError, ValueError):
    """A pipeline config is invalid. ``str()`` is one line: ``FILE:LINE: KEY: problem``."""

    def __init__(self, message: str, *, source: Path | str | None = None, key: str | None = None,
                 line: int | None = None):
        self.message, self.source, self.key, self.line = message, source, key, line
        where = str(source) if source is not None else "config"
        if line is not None:
            where += f":{line}"
        super().__init__(f"{where}: {key}: {message}" if key else f"{where}: {message}")


# --------------------------------------------------------------------------- config dataclasses


@dataclass(frozen=True)
class StageConfig:
    """One stage choice: the registered ``name`` of a ``kind`` and the parameters passed to it."""

    kind: str
    name: str
    params: dict = field(default_factory=dict)


@dataclass(frozen=True)
class InputConfig:
    """``[input]``: what to encode.

    ``paths`` as written (files, globs, folders); ``files`` the resolved, absolute input files.
    """

    paths: tuple[str, ...]
    files: tuple[Path, ...] = ()
    recursive: bool = False
    svg_size: int | None = None  # None: twice encode.size
    max_pixels: int = MAX_INPUT_PIXELS


@dataclass(frozen=True)
class EncodeConfig:
    """``[encode]``: the parameters of :func:`mcdf.encode` that belong to no single stage."""

    size: int = 256
    spread: float = 4.0
    reach: float = 2.0
    cutoff: float | None = None  # None: calibrated per image
    bits: int = 8
    min_region_area: int = 4


@dataclass(frozen=True)
class StagesConfig:
    """``[stages.KIND]``: which stage of each kind runs, and its parameters."""

    flatten: StageConfig = StageConfig("flatten", "default")
    outline: StageConfig = StageConfig("outline", "dark")
    field_metric: StageConfig = StageConfig("field_metric", "relsdf", {"base": 2.0, "rate": 10.0})
    colouring: StageConfig = StageConfig("colouring", "graph")
    regions: StageConfig = StageConfig("regions", "regsdf")
    renderer: StageConfig = StageConfig("renderer", "cpu")

    def all(self) -> list[StageConfig]:
        return [getattr(self, f.name) for f in dataclasses.fields(self)]


@dataclass(frozen=True)
class RenderConfig:
    """One ``[[output.render]]``: a PNG per item, at ``scale`` or ``width``/``height``."""

    scale: float | None = None
    width: int | None = None
    height: int | None = None
    cutoff: float | None = None
    background: tuple[int, int, int, int] | None = None  # None: transparent
    suffix: str = ""
    dir: str = "."

    def filename(self, name: str) -> str:
        """Path of this render of item ``name``, relative to the output folder."""
        return (Path(self.dir) / f"{name}{self.suffix}.png").as_posix()


@dataclass(frozen=True)
class ExportConfig:
    """One ``[[output.export]]``: an item's textures in the format of a registered ``exporter`` stage.

    ``layout`` is the one written: the config's, else the exporter's ``default_layout`` (None
    for a format without layouts, such as ``exr``). ``extension`` is the exporter's own
    ``suffix`` attribute: "" for a folder format (``png-set``, ``ktx2``), ``.exr`` for ``exr``.
    """

    format: str
    layout: str | None = None
    suffix: str = ""
    dir: str = "."
    extension: str = ""

    def filename(self, name: str) -> str:
        """Path of this export of item ``name`` (a folder or a file), relative to the output folder."""
        return (Path(self.dir) / f"{name}{self.suffix}{self.extension}").as_posix()

    @property
    def is_folder(self) -> bool:
        return not self.extension


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``: where results go and which ones."""

    dir: Path
    mcdf: bool = True
    summary: bool = True
    renders: tuple[RenderConfig, ...] = ()
    exports: tuple[ExportConfig, ...] = ()
    metrics: tuple[str, ...] = ()
    metrics_background: tuple[int, int, int, int] = (255, 255, 255, 255)


@dataclass(frozen=True)
class RunConfig:
    """``[run]``: how to run. ``workers`` 0 means one per core; ``progress`` None means 'on a TTY'."""

    executor: str = "process"
    workers: int = 0
    address: str | None = None
    progress: bool | None = None


@dataclass(frozen=True)
class PipelineConfig:
    """A validated pipeline config (from :func:`load_config` or :func:`parse_config`)."""

    input: InputConfig
    output: OutputConfig
    encode: EncodeConfig = EncodeConfig()
    stages: StagesConfig = StagesConfig()
    run: RunConfig = RunConfig()
    source: Path | None = None
    base_dir: Path = Path(".")

    @property
    def svg_size(self) -> int:
        return self.input.svg_size or 2 * self.encode.size

    def outputs(self, name: str) -> list[str]:
        """Files (and export folders) one item writes, relative to the output folder (the stamp aside)."""
        files = [f"{name}.mcdf"] if self.output.mcdf else []
        return (files + [r.filename(name) for r in self.output.renders]
                + [e.filename(name) for e in self.output.exports])

    def folder_outputs(self, name: str) -> set[str]:
        """The entries of :meth:`outputs` that are folders (exports of folder formats)."""
        return {e.filename(name) for e in self.output.exports if e.is_folder}

    def item_settings(self, registry: StageRegistry | None = None) -> dict:
        """Everything that shapes an item's outputs, as plain JSON data (hashed into each stamp)."""
        infos = _plugin_infos()

        def provenance(kind: str, name: str) -> dict:
            if registry is None:
                return {}
            plugin = registry.get(kind, name).plugin
            info = infos.get(plugin)
            return {"plugin": plugin, "distribution": info and info.distribution, "version": info and info.version}

        stages = {}
        for stage in self.stages.all():
            entry = {"name": stage.name, "params": stage.params}
            if not (stage.kind == "field_metric" and stage.name == "none"):
                entry.update(provenance(stage.kind, stage.name))
            stages[stage.kind] = entry
        output = {
            "mcdf": self.output.mcdf,
            "renders": [dataclasses.asdict(r) for r in self.output.renders],
            "metrics": list(self.output.metrics),
            "metrics_background": list(self.output.metrics_background),
        }
        if self.output.exports:  # absent without exports: stamps written before exports existed stay valid
            output["exports"] = [{**dataclasses.asdict(e), **provenance("exporter", e.format)}
                                 for e in self.output.exports]
        return {
            "input": {"svg_size": self.svg_size, "max_pixels": self.input.max_pixels},
            "encode": dataclasses.asdict(self.encode),
            "stages": stages,
            "output": output,
        }


# --------------------------------------------------------------------------- parsing and validation


def load_config(path: str | os.PathLike, *, registry: StageRegistry | None = None) -> PipelineConfig:
    """Read and validate a TOML pipeline config; relative paths resolve against its folder.

    Raises
    ------
    ConfigError
        Naming the file, the key and (where it can be found) the line: unknown keys,
        unknown stage names, bad types or ranges, inputs that do not exist.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("no such file", source=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", source=path) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"at line (\d+)", str(exc))
        raise ConfigError(f"invalid TOML: {exc}", source=path, line=int(found[1]) if found else None) from None
    return parse_config(data, base_dir=path.resolve().parent, source=path, text=text, registry=registry)


def parse_config(data: Mapping, *, base_dir: str | os.PathLike = ".", source: str | os.PathLike | None = None,
                 text: str | None = None, registry: StageRegistry | None = None) -> PipelineConfig:
    """Validate config data (as :mod:`tomllib` returns it) into a :class:`PipelineConfig`.

    ``text``, the TOML source, lets errors give line numbers. ``registry`` (default: the
    installed plugins) is what stage names and parameters are checked against.

    Tables and keys (all optional but ``input.paths`` and ``output.dir``)::

        [input]   paths, recursive = false, svg_size = 2 * encode.size, max_pixels
        [encode]  size = 256, spread = 4.0, reach = 2.0, cutoff = calibrated, bits = 8,
                  min_region_area = 4
        [stages.flatten]      name = "default", and the stage's own parameters
        [stages.outline]      name = "dark", and the stage's own parameters
        [stages.field_metric] name = "relsdf" (or sdf, df, none), base = 2.0, rate = 10.0
        [stages.colouring]    name = "graph"
        [stages.regions]      name = "regsdf"
        [stages.renderer]     name = "cpu"
        [output]  dir, mcdf = true, summary = true, metrics = [], metrics_background = "white",
                  allow_outside = false (let render and export dirs leave the output folder: ../, absolute)
        [[output.render]]     scale | width | height, cutoff, background = "transparent",
                              suffix, dir = "."
        [[output.export]]     format (an exporter stage: png-set, ktx2, exr, a plugin's),
                              layout = the format's default, suffix = "", dir = "."
        [run]     executor = "process" | "inprocess" | "dask", workers = 0 (all cores),
                  address = "tcp://host:8786" (dask), progress = "auto" | true | false
    """
    if registry is None:
        from mcdf.pluginmanager import default_registry

        registry = default_registry()
    ck = _Checker(Path(source) if source is not None else None, text)
    base = Path(base_dir).resolve()
    if not isinstance(data, Mapping):
        raise ck.error((), "the config must be a table")
    ck.keys(data, (), ("input", "encode", "stages", "output", "run"))

    table = ck.table(data, ("encode",))
    ck.keys(table, ("encode",), [f.name for f in dataclasses.fields(EncodeConfig)])
    encode = EncodeConfig(
        size=ck.number(table, ("encode", "size"), 256, integer=True, lo=1, hi=MAX_FIELD_SIZE),
        spread=ck.number(table, ("encode", "spread"), 4.0, lo=0.5, hi=64),
        reach=ck.number(table, ("encode", "reach"), 2.0, lo=0.5, hi=64),
        cutoff=ck.number(table, ("encode", "cutoff"), None, lo=0, hi=1),
        bits=ck.choice(table, ("encode", "bits"), 8, (8, 16)),
        min_region_area=ck.number(table, ("encode", "min_region_area"), 4, integer=True, lo=1, hi=1 << 24),
    )

    table = ck.table(data, ("input",), required=True)
    ck.keys(table, ("input",), ("paths", "recursive", "svg_size", "max_pixels"))
    paths = ck.get(table, ("input", "paths"), required=True)
    if isinstance(paths, str):
        paths = [paths]
    if not isinstance(paths, list) or not paths or not all(isinstance(p, str) and p for p in paths):
        raise ck.error(("input", "paths"), "must be a non-empty list of paths, globs or folders (strings)")
    recursive = ck.boolean(table, ("input", "recursive"), False)
    svg_size = ck.number(table, ("input", "svg_size"), None, integer=True, lo=1, hi=16384)
    max_pixels = ck.number(table, ("input", "max_pixels"), MAX_INPUT_PIXELS, integer=True, lo=1)
    files = _resolve_inputs(ck, paths, base, recursive, registry)

    stages = _parse_stages(ck, ck.table(data, ("stages",)), registry)

    table = ck.table(data, ("output",), required=True)
    ck.keys(table, ("output",), ("dir", "mcdf", "summary", "render", "export", "metrics", "metrics_background",
                                 "allow_outside"))
    out_dir = ck.get(table, ("output", "dir"), required=True)
    if not isinstance(out_dir, str) or not out_dir:
        raise ck.error(("output", "dir"), "must be a folder path (a string)")
    out_dir = (base / Path(out_dir).expanduser()).resolve()
    if out_dir.exists() and not out_dir.is_dir():
        raise ck.error(("output", "dir"), f"{out_dir} exists and is not a folder")
    # Outputs are never inputs (a folder or glob that holds the output folder would take in its renders).
    kept = tuple(f for f in files if not f.is_relative_to(out_dir))
    if not kept:
        raise ck.error(("input", "paths"), f"every input lies inside the output folder {out_dir}")
    inputs = InputConfig(tuple(paths), kept, recursive, svg_size, max_pixels)
    allow_outside = ck.boolean(table, ("output", "allow_outside"), False)
    renders = _parse_renders(ck, table, out_dir, allow_outside)
    exports = _parse_exports(ck, table, out_dir, allow_outside, registry)
    metrics = ck.get(table, ("output", "metrics"), [])
    if isinstance(metrics, str):
        metrics = [metrics]
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise ck.error(("output", "metrics"), "must be a list of quality metric names")
    for name in metrics:
        ck.stage_name("quality_metric", name, ("output", "metrics"), registry)
    background = ck.colour(table, ("output", "metrics_background"), "white")
    if background is None:
        raise ck.error(("output", "metrics_background"), "metrics need an opaque background, not transparent")
    output = OutputConfig(
        dir=out_dir,
        mcdf=ck.boolean(table, ("output", "mcdf"), True),
        summary=ck.boolean(table, ("output", "summary"), True),
        renders=renders,
        exports=exports,
        metrics=tuple(dict.fromkeys(metrics)),
        metrics_background=background,
    )
    if not (output.mcdf or output.renders or output.exports or output.metrics):
        raise ck.error(("output", "mcdf"), "nothing to write: mcdf = false and no renders, exports or metrics")

    table = ck.table(data, ("run",))
    ck.keys(table, ("run",), ("executor", "workers", "address", "progress"))
    executor = ck.choice(table, ("run", "executor"), "process", EXECUTORS)
    address = ck.get(table, ("run", "address"), None)
    if address is not None and (not isinstance(address, str) or not address):
        raise ck.error(("run", "address"), "must be a scheduler address such as 'tcp://host:8786'")
    if address is not None and executor != "dask":
        raise ck.error(("run", "address"), 'only the dask executor takes an address (executor = "dask")')
    progress = ck.get(table, ("run", "progress"), "auto")
    if progress not in ("auto", True, False):
        raise ck.error(("run", "progress"), f'must be "auto", true or false, got {progress!r}')
    run_config = RunConfig(
        executor=executor,
        workers=ck.number(table, ("run", "workers"), 0, integer=True, lo=0, hi=4096),
        address=address,
        progress=None if progress == "auto" else progress,
    )

    config = PipelineConfig(inputs, output, encode, stages, run_config, Path(source) if source else None, base)
    _check_output_names(ck, config)
    return config


def _parse_stages(ck: _Checker, table: dict, registry: StageRegistry) -> StagesConfig:
    defaults = StagesConfig()
    ck.keys(table, ("stages",), [f.name for f in dataclasses.fields(StagesConfig)],
            hint=" (quality metrics are output.metrics)")
    chosen = {}
    for default in defaults.all():
        kind = default.kind
        key = ("stages", kind)
        section = ck.table(table, key, parent=("stages",))
        name = ck.get(section, (*key, "name"), default.name)
        if not isinstance(name, str) or not name:
            raise ck.error((*key, "name"), f"must be the name of a {kind} stage (a string)")
        params = {k: v for k, v in section.items() if k != "name"}
        if kind == "field_metric":
            ck.keys(section, key, ("name", "base", "rate"))
            if name not in OUTLINE_METRICS:
                raise ck.error((*key, "name"), f"must be one of {', '.join(OUTLINE_METRICS)} (the metrics .mcdf "
                                               f"files can store), got {name!r}")
            if name != "none":
                ck.stage_name(kind, name, (*key, "name"), registry)
            params = {
                "base": ck.number(section, (*key, "base"), 2.0, lo=1, lo_open=True, hi=1e6),
                "rate": ck.number(section, (*key, "rate"), 10.0, lo=0, lo_open=True, hi=1e6),
            }
        else:
            stage = ck.stage_name(kind, name, (*key, "name"), registry)
            if kind in ("flatten", "outline"):
                params = ck.stage_params(stage, params, key)
            elif params:
                extra = next(iter(params))
                hint = f"; did you mean encode.{extra}?" if extra in {f.name for f in dataclasses.fields(EncodeConfig)} else ""
                raise ck.error((*key, extra), f"unknown key: {kind} stages take no parameters from the config "
                                              f"(only name){hint}")
        chosen[kind] = StageConfig(kind, name, params)
    return StagesConfig(**chosen)


def _output_tables(ck: _Checker, table: dict, name: str) -> list[tuple[tuple, dict]]:
    """The ``[output.NAME]`` table or ``[[output.NAME]]`` tables, each with its config key."""
    entries = ck.get(table, ("output", name), [])
    if isinstance(entries, dict):
        entries = [entries]
    if not isinstance(entries, list):
        raise ck.error(("output", name), f"must be a table ([output.{name}]) or tables ([[output.{name}]])")
    found = []
    for i, entry in enumerate(entries):
        key = ("output", name, i) if isinstance(table.get(name), list) else ("output", name)
        if not isinstance(entry, dict):
            raise ck.error(key, f"each {name} must be a table")
        found.append((key, entry))
    return found


def _parse_renders(ck: _Checker, table: dict, out_dir: Path, allow_outside: bool) -> tuple[RenderConfig, ...]:
    renders = []
    for key, entry in _output_tables(ck, table, "render"):
        ck.keys(entry, key, ("scale", "width", "height", "cutoff", "background", "suffix", "dir"))
        scale = ck.number(entry, (*key, "scale"), None, lo=0, lo_open=True, hi=64)
        width = ck.number(entry, (*key, "width"), None, integer=True, lo=1, hi=32768)
        height = ck.number(entry, (*key, "height"), None, integer=True, lo=1, hi=32768)
        if scale is not None and (width or height):
            raise ck.error((*key, "scale"), "give scale or width/height, not both")
        cutoff = ck.number(entry, (*key, "cutoff"), None, lo=0, hi=1)
        background = ck.colour(entry, (*key, "background"), "transparent")
        suffix = ck.get(entry, (*key, "suffix"), None)
        if suffix is None:
            suffix = _default_suffix(scale, width, height, cutoff)
        elif not isinstance(suffix, str) or not _SAFE_NAME.fullmatch(suffix or "x"):
            raise ck.error((*key, "suffix"), f"must be a string of letters, digits and ._@+-, got {suffix!r}")
        folder = _output_folder(ck, entry, key, out_dir, allow_outside)
        renders.append(RenderConfig(scale, width, height, cutoff, background, suffix, folder))
    return tuple(renders)


def _parse_exports(ck: _Checker, table: dict, out_dir: Path, allow_outside: bool,
                   registry: StageRegistry) -> tuple[ExportConfig, ...]:
    from mcdf.export import KIND, check_layout_option

    exports = []
    for key, entry in _output_tables(ck, table, "export"):
        ck.keys(entry, key, ("format", "layout", "dir", "suffix"))
        fmt = ck.get(entry, (*key, "format"), required=True)
        if not isinstance(fmt, str) or not fmt:
            raise ck.error((*key, "format"),
                           f"must be the name of an {KIND} stage (a string), got {_toml_repr(fmt)}")
        stage = ck.stage_name(KIND, fmt, (*key, "format"), registry)
        layout = ck.get(entry, (*key, "layout"), None)
        if layout is not None and not isinstance(layout, str):
            raise ck.error((*key, "layout"), f"must be a texture layout name (a string), got {_toml_repr(layout)}")
        try:
            check_layout_option(stage, layout)
        except McdfError as exc:
            raise ck.error((*key, "layout"), f"{exc} (plugin {stage.plugin})") from None
        if layout is None:
            layout = stage.attributes.get("default_layout")
        suffix = ck.get(entry, (*key, "suffix"), "")
        if not isinstance(suffix, str) or not _SAFE_NAME.fullmatch(suffix):
            raise ck.error((*key, "suffix"),
                           f"must be a string of letters, digits and ._@+-, got {_toml_repr(suffix)}")
        folder = _output_folder(ck, entry, key, out_dir, allow_outside)
        extension = stage.attributes.get("suffix") or ""
        exports.append(ExportConfig(fmt, layout, suffix, folder, str(extension)))
    return tuple(exports)


def _output_folder(ck: _Checker, entry: dict, key: tuple, out_dir: Path, allow_outside: bool) -> str:
    """The ``dir`` of a render or an export: inside the output folder unless ``output.allow_outside``."""
    folder = ck.get(entry, (*key, "dir"), ".")
    if not isinstance(folder, str) or not folder:
        raise ck.error((*key, "dir"), f"must be a folder path (a string), got {_toml_repr(folder)}")
    if not allow_outside and (Path(folder).is_absolute() or ".." in Path(folder).parts
                              or not (out_dir / folder).resolve().is_relative_to(out_dir)):  # links too
        raise ck.error((*key, "dir"), f"must be a folder inside the output folder, got {folder!r} "
                                      "(output.allow_outside = true allows others)")
    return folder


_SAFE_NAME = re.compile(r"[A-Za-z0-9._@+\-]*")


def _default_suffix(scale, width, height, cutoff) -> str:
    if scale is not None:
        suffix = f"@{scale:g}x"
    elif width and height:
        suffix = f"@{width}x{height}"
    elif width:
        suffix = f"@w{width}"
    elif height:
        suffix = f"@h{height}"
    else:
        suffix = ""
    return suffix + (f"-c{cutoff:g}" if cutoff is not None else "")


def _resolve_inputs(ck: _Checker, paths: list[str], base: Path, recursive: bool,
                    registry: StageRegistry) -> tuple[Path, ...]:
    suffixes = {s for name in registry.names("source") for s in registry.get("source", name).attributes.get("suffixes", ())}
    key = ("input", "paths")
    found: dict[Path, None] = {}
    for entry in paths:
        pattern = str(Path(entry).expanduser())
        full = pattern if Path(pattern).is_absolute() else str(base / pattern)
        if glob.has_magic(pattern):
            matches = sorted(Path(m) for m in glob.glob(full, recursive=True))
            files = [m for m in matches if m.is_file() and m.suffix.lower() in suffixes]
            for folder in (m for m in matches if m.is_dir()):
                files += _folder_files(folder, recursive, suffixes)
            if not files:
                raise ck.error(key, f"{entry!r} matches no input files ({full})", needle=entry)
        else:
            path = Path(full)
            if path.is_dir():
                files = _folder_files(path, recursive, suffixes)
                if not files:
                    raise ck.error(key, f"folder {entry!r} holds no input files ({path})", needle=entry)
            elif path.is_file():
                if path.suffix.lower() not in suffixes:
                    raise ck.error(key, f"{entry!r}: unsupported input type {path.suffix or '(no suffix)'!r} "
                                        f"(inputs: {', '.join(sorted(suffixes))})", needle=entry)
                files = [path]
            else:
                raise ck.error(key, f"input {entry!r} does not exist ({path})", needle=entry)
        for f in files:
            found.setdefault(f.resolve(), None)
    return tuple(found)


def _folder_files(folder: Path, recursive: bool, suffixes: set[str]) -> list[Path]:
    pattern = "**/*" if recursive else "*"
    return sorted(p for p in folder.glob(pattern) if p.is_file() and p.suffix.lower() in suffixes
                  and not any(part.startswith(".") for part in p.relative_to(folder).parts))


def _check_output_names(ck: _Checker, config: PipelineConfig) -> None:
    """Refuse configs whose outputs would overwrite each other (or land inside an export folder)."""
    by_name: dict[str, Path] = {}
    for path in config.input.files:
        if path.stem in by_name:
            raise ck.error(("input", "paths"), f"two inputs would write the same outputs ({path.stem}.*): "
                                               f"{by_name[path.stem]} and {path}")
        by_name[path.stem] = path
    out = config.output
    # (the table of the entry to blame, label, NAME -> path relative to the output folder, is a folder)
    entries: list[tuple[tuple, str, Callable[[str], str], bool]] = []
    if out.mcdf:
        entries.append((("output",), "output.mcdf", lambda name: f"{name}.mcdf", False))
    entries += [(("output", "render", i), f"render {i + 1}", r.filename, False) for i, r in enumerate(out.renders)]
    entries += [(("output", "export", i), f"export {i + 1}", e.filename, e.is_folder)
                for i, e in enumerate(out.exports)]

    def blame(table: tuple, key: str) -> tuple:
        return ("output", "mcdf") if table == ("output",) else (*table, key)

    seen: dict[str, str] = {}
    for table, label, filename, _ in entries:
        key = blame(table, "suffix")
        name = os.path.normpath(filename("NAME"))
        if name in seen:
            which = "one" if seen[name].split()[0] == label.split()[0] else label
            raise ck.error(key, f"{_pair(seen[name], label)} would both write {Path(name).as_posix()}; "
                                f"give {which} a different suffix")
        seen[name] = label
    # Per item: names are literal (a render dir "a" is inside item a's export folder "a").
    reserved = {os.path.normpath(out.dir / SUMMARY_NAME): SUMMARY_NAME,
                os.path.normpath(out.dir / STAMP_DIR): f"the stamps folder {STAMP_DIR}"}
    written: dict[str, tuple[str, Path, tuple]] = {}
    folders: set[str] = set()
    for path in config.input.files:
        for table, label, filename, folder in entries:
            key = blame(table, "dir")
            target = os.path.normpath(os.path.join(out.dir, filename(path.stem)))
            mine = next((reserved[t] for t in (target, os.path.dirname(target)) if t in reserved), None)
            if mine:
                raise ck.error(key, f"{label} of {path.name} would write {_shown(target, out.dir)}, which is "
                                    f"{mine}; give it a different dir or suffix")
            if target in written:
                other, source, _ = written[target]
                raise ck.error(key, f"{other} of {source.name} and {label} of {path.name} would both write "
                                    f"{_shown(target, out.dir)}")
            written[target] = (label, path, key)
            if folder:
                folders.add(target)
    for target, (label, path, key) in written.items() if folders else ():
        parent = os.path.dirname(target)
        while parent not in folders and os.path.dirname(parent) != parent:
            parent = os.path.dirname(parent)
        if parent in folders:
            other, source, _ = written[parent]
            raise ck.error(key, f"{label} of {path.name} would write {_shown(target, out.dir)} inside the export "
                                f"folder of {other} of {source.name}; give one a different dir or suffix")


def _pair(first: str, second: str) -> str:
    """'renders 1 and 2', 'exports 1 and 3', 'render 1 and export 2'."""
    a, b = first.rsplit(" ", 1), second.rsplit(" ", 1)
    if len(a) == len(b) == 2 and a[0] == b[0]:
        return f"{a[0]}s {a[1]} and {b[1]}"
    return f"{first} and {second}"


def _shown(target: str, out_dir: Path) -> str:
    path = Path(target)
    return path.relative_to(out_dir).as_posix() if path.is_relative_to(out_dir) else path.as_posix()


class _Checker:
    """Type and range checks that raise :class:`ConfigError` naming the key and its line."""

    def __init__(self, source: Path | None, text: str | None):
        self.source, self.text = source, text

    def error(self, key: tuple, message: str, *, needle: str | None = None) -> ConfigError:
        dotted = _dotted(key)
        return ConfigError(message, source=self.source, key=dotted or None, line=self.line_of(key, needle))

    def line_of(self, key: tuple, needle: str | None = None) -> int | None:
        if self.text is None or not key:
            return None
        return _find_line(self.text, key, needle)

    def table(self, data: Mapping, key: tuple, *, required: bool = False, parent: tuple = ()) -> dict:
        value = data.get(key[-1])
        if value is None:
            if required:
                raise self.error(key, f"missing table [{_dotted(key)}]")
            return {}
        if not isinstance(value, dict):
            raise self.error(key, f"must be a table ([{_dotted(key)}]), got {type(value).__name__}")
        return value

    def keys(self, table: Mapping, key: tuple, allowed, *, hint: str = "") -> None:
        for name in table:
            if name not in allowed:
                import difflib

                close = difflib.get_close_matches(name, list(allowed), n=1)
                maybe = f"; did you mean {close[0]!r}?" if close else ""
                raise self.error((*key, name), f"unknown key (allowed: {', '.join(allowed)}){maybe}{hint}")

    def get(self, table: Mapping, key: tuple, default: Any = None, *, required: bool = False) -> Any:
        if key[-1] in table:
            return table[key[-1]]
        if required:
            raise self.error(key, "missing (required)")
        return default

    def number(self, table, key, default, *, integer=False, lo=None, hi=None, lo_open=False):
        if key[-1] not in table:
            return default
        value = table[key[-1]]
        kind = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
            raise self.error(key, f"must be {kind}, got {_toml_repr(value)}")
        if not integer:
            value = float(value)
            if not math.isfinite(value):
                raise self.error(key, f"must be a finite number, got {value}")
        low_bad = lo is not None and (value <= lo if lo_open else value < lo)
        high_bad = hi is not None and value > hi
        if low_bad or high_bad:
            low = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
            high = "" if hi is None else f"<= {hi:g}"
            raise self.error(key, f"must be {' and '.join(p for p in (low, high) if p)}, got {value:g}")
        return value

    def boolean(self, table, key, default: bool) -> bool:
        value = self.get(table, key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {_toml_repr(value)}")
        return value

    def choice(self, table, key, default, choices):
        value = self.get(table, key, default)
        if value not in choices or isinstance(value, bool):
            raise self.error(key, f"must be one of {', '.join(map(str, choices))}, got {_toml_repr(value)}")
        return value

    def colour(self, table, key, default: str):
        value = self.get(table, key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a colour string, got {_toml_repr(value)}")
        try:
            return parse_colour(value)
        except ValueError as exc:
            raise self.error(key, str(exc)) from None

    def stage_name(self, kind: str, name: str, key: tuple, registry: StageRegistry):
        known = registry.names(kind)
        if name not in known:
            raise self.error(key, f"no {kind} stage named {name!r} (available: {', '.join(known) or 'none'}; "
                                  "see 'mcdf plugins list')", needle=name)
        return registry.get(kind, name)

    def stage_params(self, stage, params: dict, key: tuple) -> dict:
        """Check ``params`` against the stage function's keyword parameters and ``check_params``."""
        try:
            signature = inspect.signature(stage.function)
        except (TypeError, ValueError):
            signature = None
        checked = dict(params)
        if signature is not None:
            accepted = list(signature.parameters.values())[1:]  # the first is the image
            named = {p.name: p for p in accepted if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
            takes_any = any(p.kind is p.VAR_KEYWORD for p in accepted)
            for name, value in params.items():
                if name not in named:
                    if takes_any:
                        continue
                    listed = ", ".join(named) or "none"
                    raise self.error((*key, name), f"unknown parameter of {stage.kind} stage {stage.name!r} "
                                                   f"(plugin {stage.plugin}; parameters: {listed})")
                checked[name] = self.param_value(stage, named[name], value, (*key, name))
            for name, p in named.items():
                if p.default is p.empty and name not in params:
                    raise self.error((*key, "name"), f"{stage.kind} stage {stage.name!r} needs parameter {name!r}")
        check = stage.attributes.get("check_params")
        if check is not None:
            try:
                check(**checked)
            except (ValueError, TypeError, McdfError) as exc:
                culprit = next((name for name in checked if re.search(rf"\b{re.escape(name)}\b", str(exc))), None)
                raise self.error((*key, culprit) if culprit else key,
                                 f"{exc} ({stage.kind} stage {stage.name!r}, plugin {stage.plugin})") from None
        return checked

    def param_value(self, stage, parameter, value, key):
        default = parameter.default
        annotation = parameter.annotation if isinstance(parameter.annotation, str) else getattr(
            parameter.annotation, "__name__", "")
        if default is not parameter.empty and default is not None:
            wanted = type(default)
        else:
            wanted = next((t for t in (bool, int, float, str) if re.search(rf"\b{t.__name__}\b", annotation or "")),
                          None)
        if wanted is None or isinstance(value, bool) == (wanted is bool) and isinstance(value, wanted):
            return value
        if wanted is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if wanted in (tuple, list) and isinstance(value, list):
            return wanted(value)
        names = {bool: "true or false", int: "an integer", float: "a number", str: "a string",
                 tuple: "a list", list: "a list"}
        raise self.error(key, f"must be {names.get(wanted, wanted.__name__)}, got {_toml_repr(value)} "
                              f"({stage.kind} stage {stage.name!r}, plugin {stage.plugin})")


def _dotted(key: tuple) -> str:
    out = ""
    for part in key:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _toml_repr(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return str(value)


_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY_LINE = re.compile(r"""^\s*((?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'))*)\s*=""")


def _split_key(text: str) -> list[str]:
    parts = re.findall(r"""[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'""", text)
    return [p[1:-1] if p[:1] in "\"'" else p for p in parts]


def _find_line(text: str, key: tuple, needle: str | None = None) -> int | None:
    """The 1-based line of ``key`` (a path of names and array indices) in TOML ``text``, or its table's."""
    target = [str(k) for k in key]
    table: list[str] = []
    counts: dict[tuple, int] = {}
    best = None
    lines = text.splitlines()
    for number, line in enumerate(lines, 1):
        header = _HEADER.match(line)
        if header:
            names = _split_key(header[2])
            if header[1] == "[[":
                index = counts.get(tuple(names), -1) + 1
                counts[tuple(names)] = index
                names = [*names, str(index)]
            table = names
            if table == target:
                best = best or number
            continue
        found = _KEY_LINE.match(line)
        if found:
            full = table + _split_key(found[1])
            if full == target:
                if needle:
                    for offset, later in enumerate(lines[number - 1:], number):
                        if needle in later:
                            return offset
                        if offset > number and (_HEADER.match(later) or _KEY_LINE.match(later)):
                            break
                return number
            if best is None and full == target[: len(full)] and len(full) < len(target):
                best = number  # an inline table that holds the key
    if best is None and len(key) > 1:
        return _find_line(text, key[:-1])
    return best


def parse_colour(text: str) -> tuple[int, int, int, int] | None:
    """'transparent', a CSS name, '#rgb[a]', '#rrggbb[aa]' or 'r,g,b[,a]' to RGBA (None for transparent)."""
    from PIL import ImageColor

    text = text.strip()
    if text.lower() in ("transparent", "none"):
        return None
    try:
        if "," in text:
            parts = [int(v) for v in text.split(",")]
            if len(parts) not in (3, 4) or not all(0 <= v <= 255 for v in parts):
                raise ValueError
            return tuple(parts + [255] * (4 - len(parts)))
        return tuple(int(v) for v in ImageColor.getcolor(text, "RGBA"))
    except ValueError:
        raise ValueError(f"{text!r} is not a colour (try white, #ff8800, 255,136,0 or transparent)") from None


# --------------------------------------------------------------------------- planning


@dataclass(frozen=True)
class WorkItem:
    """One input to process: small and picklable (a path and names, no pixels)."""

    index: int
    source: str
    name: str
    input_sha256: str
    stamp_key: str


@dataclass
class Plan:
    """What a run will do: every item, split into those to run and those already up to date."""

    config: PipelineConfig
    items: list[WorkItem]
    todo: list[WorkItem]
    skipped: list[WorkItem]
    settings_digest: str
    stamps: dict[str, dict] = field(default_factory=dict)  # name -> stamp of a skipped item


def plan(config: PipelineConfig, *, force: bool = False, registry: StageRegistry | None = None) -> Plan:
    """Hash every input and compare with its stamp: which items need to run.

    An item is up to date when its stamp records the same input hash, settings and mcdf
    version, and every output it lists exists (a file; an export folder for folder formats,
    which appear only complete). ``force`` runs everything.
    """
    if registry is None:
        from mcdf.pluginmanager import default_registry

        registry = default_registry()
    settings = config.item_settings(registry)
    digest = _sha256(json.dumps(settings, sort_keys=True).encode())
    items, todo, skipped, stamps = [], [], [], {}
    for i, path in enumerate(config.input.files):
        try:
            input_hash = _sha256_file(path)
        except OSError as exc:
            input_hash = f"unreadable: {exc}"
        key = _sha256(f"{input_hash}\n{digest}\n{__version__}".encode())
        item = WorkItem(i, str(path), path.stem, input_hash, key)
        items.append(item)
        stamp = None if force else _read_stamp(config.output.dir, item.name)
        if stamp is not None and stamp.get("key") == key and _outputs_exist(config, item.name):
            skipped.append(item)
            stamps[item.name] = stamp
        else:
            todo.append(item)
    return Plan(config, items, todo, skipped, digest, stamps)


def _outputs_exist(config: PipelineConfig, name: str) -> bool:
    folders = config.folder_outputs(name)
    return all((config.output.dir / rel).is_dir() if rel in folders else (config.output.dir / rel).is_file()
               for rel in config.outputs(name))


def stamp_path(out_dir: Path, name: str) -> Path:
    return Path(out_dir) / STAMP_DIR / f"{name}.json"


def remove_stale_temporaries(paths) -> int:
    """Delete the hidden temporaries a killed run left for the targets ``paths``; returns how many.

    :func:`mcdf.atomic.atomic_output` writes ``.NAME.XXXXXXXX.tmp`` (``.NAME.XXXXXXXX.png.tmp``
    for PNGs, ``.NAME.XXXXXXXX.exr.tmp`` for an OpenEXR target ``NAME`` ending ``.exr``: the
    target's own suffix) beside each target, with 8 random characters from
    :func:`tempfile.mkstemp`; a folder export (:func:`mcdf.formats.sidecar.write_folder`) writes
    the folder ``.NAME.XXXXXXXX.tmp`` and, while replacing an export, moves the old one to
    ``.NAME.XXXXXXXX.old``. Only those of exactly these targets are removed, never another
    file; a folder only if it holds nothing but an export's files (``mcdf.json``, ``mcdf_*``),
    and an ``.old`` folder only once its target exists (until then it is the previous export,
    the only one). Each folder is listed once.
    """
    by_folder: dict[Path, set[str]] = {}
    for path in map(Path, paths):
        by_folder.setdefault(path.parent, set()).add(path.name)
    removed = 0
    for folder, names in by_folder.items():
        suffixes = ("", ".png", *sorted({Path(n).suffix for n in names} - {"", ".png"}))
        try:
            entries = [(e.name, e.is_dir(follow_symlinks=False)) for e in os.scandir(folder)
                       if e.name.startswith(".") and e.name.endswith((".tmp", ".old"))]
        except OSError:  # no such folder (yet)
            continue
        for entry, is_dir in entries:
            if entry.endswith(".old") and not is_dir:
                continue
            core = entry[1:-4]
            for suffix in suffixes if not is_dir else ("",):
                stem = core[: len(core) - len(suffix)] if core.endswith(suffix) else ""
                if stem[-9:-8] == "." and _TEMP_RANDOM.fullmatch(stem[-8:]) and stem[:-9] in names:
                    try:
                        if not is_dir:
                            (folder / entry).unlink()
                        elif _export_leftover(folder / entry) and (
                                entry.endswith(".tmp") or (folder / stem[:-9]).is_dir()):
                            shutil.rmtree(folder / entry)
                        else:
                            break
                        removed += 1
                    except OSError:
                        pass
                    break
    return removed


def _export_leftover(folder: Path) -> bool:
    """Does ``folder`` hold only files an export folder holds (``mcdf.json``, ``mcdf_*``), or nothing?"""
    from mcdf.formats.sidecar import SIDECAR_NAME

    try:
        return all(e.is_file(follow_symlinks=False) and (e.name == SIDECAR_NAME or e.name.startswith("mcdf_"))
                   for e in os.scandir(folder))
    except OSError:
        return False


_TEMP_RANDOM = re.compile(r"[a-z0-9_]{8}")


def _read_stamp(out_dir: Path, name: str) -> dict | None:
    try:
        stamp = json.loads(stamp_path(out_dir, name).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return stamp if isinstance(stamp, dict) else None


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# --------------------------------------------------------------------------- one item


class _NamingRegistry:
    """A view of a registry whose stages report any exception with their kind, name and plugin."""

    def __init__(self, registry: StageRegistry):
        self._registry = registry

    def get(self, kind: str, name: str):
        stage = self._registry.get(kind, name)

        @functools.wraps(stage.function)  # keeps the signature, which callers may inspect
        def call(*args, **kwargs):
            try:
                return stage.function(*args, **kwargs)
            except McdfError as exc:
                if kind == "source" or "(plugin " in str(exc):
                    raise
                raise StageError(f"{kind} stage {name!r} (plugin {stage.plugin}): {exc}") from exc
            except Exception as exc:
                raise StageError(f"{kind} stage {name!r} (plugin {stage.plugin}) raised "
                                 f"{type(exc).__name__}: {exc}") from exc

        return dataclasses.replace(stage, function=call)

    def names(self, kind: str) -> list[str]:
        return self._registry.names(kind)

    def all(self):
        return self._registry.all()


def process_item(item: WorkItem, config: PipelineConfig, registry: StageRegistry | None = None) -> dict:
    """Load, encode, write, render, export and measure one item; never raises for the item's own failures.

    Returns the item's entry of the summary: ``status`` ('done' or 'failed'), ``outputs``,
    ``timings_s`` per step, ``warnings``, ``metrics``, and for a failure the ``step`` and
    ``error``. The stamp is removed first and written last, so a crash in between leaves
    the item to be redone. An image that a configured export's texture layout cannot hold
    fails the item before any of its outputs is written.
    """
    import mcdf
    from mcdf import layouts
    from mcdf.pluginmanager import default_registry

    registry = _NamingRegistry(registry or default_registry())
    out = config.output.dir
    result: dict[str, Any] = {"input": item.source, "name": item.name, "status": "failed", "outputs": [],
                              "timings_s": {}, "warnings": [], "metrics": {}}
    step = "load"
    timings = result["timings_s"]
    clock, cpu = time.perf_counter(), time.process_time()

    def lap(name):
        nonlocal clock
        now = time.perf_counter()
        timings[name] = round(timings.get(name, 0.0) + now - clock, 6)
        clock = now

    try:
        stamp = stamp_path(out, item.name)
        stamp.unlink(missing_ok=True)
        rgba = mcdf.load_image(item.source, target_size=config.svg_size, registry=registry,
                               max_pixels=config.input.max_pixels)
        lap("load")
        step = "encode"
        enc, stages = config.encode, config.stages
        image = mcdf.encode(
            rgba, size=enc.size, spread=enc.spread, reach=enc.reach, cutoff=enc.cutoff, sample_bits=enc.bits,
            min_region_area=enc.min_region_area,
            outline_metric=stages.field_metric.name,
            relsdf_base=stages.field_metric.params.get("base", 2.0),
            relsdf_rate=stages.field_metric.params.get("rate", 10.0),
            flatten=stages.flatten.name, flatten_options=stages.flatten.params,
            outline=stages.outline.name, outline_options=stages.outline.params,
            colouring=stages.colouring.name, regions=stages.regions.name, registry=registry,
        )
        name = Path(item.source).name  # not UTF-8: U+FFFD, not lone surrogates, which iNFO cannot hold
        image.info["source"] = name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
        result["warnings"] = list(image.info.get("warnings", []))
        result["image"] = {"size": [image.width, image.height], "colours": len(image.lut),
                           "regions": image.info.get("regions")}
        lap("encode")
        for i, export in enumerate(config.output.exports):  # before writing anything: all the outputs or none
            step = "export"
            reason = layouts.unsupported_reason(image, export.layout) if export.layout in layouts.LAYOUTS else None
            if reason:
                raise McdfError(f"export {i + 1} ({export.format}, layout {export.layout}): {reason}")
        if config.output.mcdf:
            step = "write"
            mcdf.write_mcdf(image, out / f"{item.name}.mcdf")
            result["outputs"].append(f"{item.name}.mcdf")
            lap("write")
        step = "render"
        for render in config.output.renders:
            pixels = mcdf.render(image, width=render.width, height=render.height, scale=render.scale,
                                 cutoff=render.cutoff, background=render.background,
                                 renderer=stages.renderer.name, registry=registry)
            rel = render.filename(item.name)
            _save_png(pixels, out / rel)
            result["outputs"].append(rel)
        if config.output.renders:
            lap("render")
        for export in config.output.exports:
            step = "export"
            rel = export.filename(item.name)
            mcdf.export_image(image, out / rel, format=export.format, layout=export.layout, registry=registry)
            result["outputs"].append(rel)
        if config.output.exports:
            lap("export")
        if config.output.metrics:
            step = "metrics"
            h, w = rgba.shape[:2]
            background = config.output.metrics_background
            test = mcdf.render(image, width=w, height=h, background=background, renderer=stages.renderer.name,
                               registry=registry)[..., :3]
            reference = _over(rgba, background)
            for name in config.output.metrics:
                value = float(registry.get("quality_metric", name)(reference, test))
                result["metrics"][name] = value if math.isfinite(value) else str(value)
            lap("metrics")
        step = "stamp"
        record = {"mcdf": __version__, "key": item.stamp_key, "input": item.source, "input_sha256": item.input_sha256,
                  "outputs": result["outputs"], "metrics": result["metrics"], "warnings": result["warnings"],
                  "image": result["image"], "timings_s": timings,
                  "written": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        atomic_write_bytes(stamp, json.dumps(record, indent=1).encode())
        result["status"] = "done"
    except Exception as exc:  # one item's failure (a bad file, a broken plugin, a bug) must not stop the batch
        result["step"] = step
        message = str(exc) or type(exc).__name__
        if not isinstance(exc, (McdfError, OSError, ValueError)) or isinstance(exc, StageError) and exc.__cause__:
            cause = exc.__cause__ if isinstance(exc, StageError) and exc.__cause__ else exc
            result["traceback"] = "".join(traceback.format_exception(cause, limit=-4)).rstrip()
            if not isinstance(exc, McdfError):
                message = f"{type(exc).__name__}: {message}"
        result["error"] = message if item.source in message else f"{item.source}: {message}"
        if step in STEPS:
            lap(step)
    result["cpu_s"] = round(time.process_time() - cpu, 6)  # this process's CPU time, all its threads
    return result


def _save_png(pixels: np.ndarray, path: Path) -> None:
    from PIL import Image

    with atomic_output(path, suffix=".png") as tmp:
        Image.fromarray(pixels).save(tmp, format="PNG")


def _over(rgba: np.ndarray, background) -> np.ndarray:
    a = rgba[..., 3:4].astype(np.float32) / 255
    bg = np.asarray(background[:3], np.float32)
    return np.clip(rgba[..., :3] * a + bg * (1 - a) + 0.5, 0, 255).astype(np.uint8)


def _worker_init(parent_pid: int | None = None) -> None:
    """Pool and cluster workers: one OpenCV thread each, so N workers use N cores, not N squared.

    Not in the parent process itself (a Dask cluster of threads runs there). Pool workers
    (``parent_pid`` None) also exit when the process that started them dies, killed say,
    instead of waiting for work as orphans for ever.
    """
    import cv2

    if os.getpid() != parent_pid:
        cv2.setNumThreads(1)
    if parent_pid is None:
        _exit_with_parent()


def _exit_with_parent() -> None:
    import multiprocessing
    import multiprocessing.connection
    import threading

    parent = multiprocessing.parent_process()
    if parent is None:  # not a multiprocessing child
        return

    def watch():
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)  # nobody is left to take this worker's results; a re-run redoes its item

    threading.Thread(target=watch, name="mcdf-exit-with-parent", daemon=True).start()


# --------------------------------------------------------------------------- running


def run(config: PipelineConfig | Mapping | str | os.PathLike, *, executor: str | None = None,
        workers: int | None = None, address: str | None = None, progress: bool | None = None,
        force: bool = False, registry: StageRegistry | None = None,
        report: Callable[[str], None] | None = None) -> dict:
    """Run a pipeline; returns the summary (also written to ``OUT/summary.json`` unless switched off).

    Parameters
    ----------
    config : PipelineConfig, mapping or path
        A validated config, config data (paths relative to the working directory) or a
        TOML file.
    executor, workers, address, progress
        Override ``[run]``.
    force : bool
        Run items that are up to date too.
    registry : StageRegistry, optional
        Stages to use (default: the installed plugins); only with ``executor='inprocess'``.
    report : callable, optional
        Called with one line per warning or failure as they happen (the CLI prints them).

    Raises
    ------
    ConfigError
        The config is invalid (nothing has run).
    """
    if not isinstance(config, PipelineConfig):
        config = (parse_config(config, registry=registry) if isinstance(config, Mapping)
                  else load_config(config, registry=registry))
    kind = executor or config.run.executor
    if kind not in EXECUTORS:
        raise ConfigError(f"must be one of {', '.join(EXECUTORS)}, got {kind!r}", key="run.executor",
                          source=config.source)
    if registry is not None and kind != "inprocess":
        raise ValueError("a custom registry cannot be sent to worker processes; use executor='inprocess'")
    workers = config.run.workers if workers is None else workers
    address = address or config.run.address
    show = config.run.progress if progress is None else progress
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    the_plan = plan(config, force=force, registry=registry)
    # A killed run leaves hidden temporaries (never partial outputs): remove those of this batch's targets.
    remove_stale_temporaries([config.output.dir / SUMMARY_NAME] + [
        path for item in the_plan.items
        for path in (stamp_path(config.output.dir, item.name),
                     *(config.output.dir / rel for rel in config.outputs(item.name)))])
    planned_s = time.perf_counter() - t0
    results: dict[int, dict] = {}
    bar = _Progress(len(the_plan.todo), enabled=bool(show))
    say = bar.wrap(report)

    def finished(item: WorkItem, result: dict) -> None:
        results[item.index] = result
        for warning in result.get("warnings", []):
            say(f"mcdf: warning: {item.source}: {warning}")
        if result["status"] == "failed":
            say(f"mcdf: error: {result['error']}")
        bar.advance()

    interrupted = False
    run_t0 = time.perf_counter()
    details: dict[str, Any] = {"kind": kind}
    try:
        with bar:
            if the_plan.todo:
                if kind == "inprocess":
                    details["workers"] = 1
                    for item in the_plan.todo:
                        finished(item, process_item(item, config, registry))
                elif kind == "process":
                    details["workers"] = _run_pool(the_plan.todo, config, workers, finished)
                else:
                    details.update(_run_dask(the_plan.todo, config, address, workers, finished))
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        summary = _summary(the_plan, results, details, started, planned_s, time.perf_counter() - run_t0,
                           time.perf_counter() - t0, interrupted)
        if config.output.summary:
            config.output.dir.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(config.output.dir / SUMMARY_NAME, json.dumps(summary, indent=2).encode())
    return summary


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


#: One thread per worker for the numeric libraries too (OpenBLAS threads spin while idle), unless set.
_WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextmanager
def _worker_environment():
    """Set :data:`_WORKER_ENV` (where unset) while worker processes are spawned; they inherit it."""
    added = {k: v for k, v in _WORKER_ENV.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def _run_pool(todo: list[WorkItem], config: PipelineConfig, workers: int, finished) -> int:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    n = min(workers or _cpu_count(), len(todo))
    # spawn: workers start clean (no inherited threads or locks) and behave the same on every OS.
    pool = ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init)
    try:
        with _worker_environment():  # workers are spawned as the first items are submitted
            futures = {pool.submit(process_item, item, config): item for item in todo}
        for future in as_completed(futures):
            item = futures[future]
            try:
                result = future.result()
            except BrokenProcessPool as exc:
                result = _lost(item, f"worker process died ({exc or 'BrokenProcessPool'})")
            except Exception as exc:  # e.g. the result could not be pickled
                result = _lost(item, f"{type(exc).__name__}: {exc}")
            finished(item, result)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return n


def _run_dask(todo: list[WorkItem], config: PipelineConfig, address: str | None, workers: int, finished) -> dict:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("the dask executor needs the 'distributed' package (pip install 'mcdf[dask]')",
                          key="run.executor", source=config.source) from None
    cluster = None
    if address:
        client = Client(address, set_as_default=False)
    else:
        cluster = LocalCluster(n_workers=workers or _cpu_count(), threads_per_worker=1, processes=True,
                               dashboard_address=None, env={**_WORKER_ENV, **{k: os.environ[k] for k in
                                                                             _WORKER_ENV if k in os.environ}})
        client = Client(cluster, set_as_default=False)
    futures = {}
    try:
        client.run(_worker_init, os.getpid())
        for item in todo:
            future = client.submit(process_item, item, config, key=f"mcdf-{item.name}-{item.stamp_key[:16]}",
                                   pure=False)
            futures[future] = item
        for future in as_completed(list(futures), loop=client.loop):
            item = futures[future]
            try:
                result = future.result()
            except Exception as exc:  # e.g. KilledWorker
                result = _lost(item, f"{type(exc).__name__}: {exc}")
            finished(item, result)
        return {"address": client.scheduler.address, "workers": len(client.nthreads())}
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _lost(item: WorkItem, message: str) -> dict:
    return {"input": item.source, "name": item.name, "status": "failed", "outputs": [], "timings_s": {},
            "warnings": [], "metrics": {}, "step": "executor", "error": f"{item.source}: {message}"}


def _summary(the_plan: Plan, results: dict, executor: dict, started, planned_s, run_s, wall_s, interrupted) -> dict:
    config = the_plan.config
    items = []
    skipped = {item.index for item in the_plan.skipped}
    for item in the_plan.items:
        if item.index in results:
            items.append(results[item.index])
        elif item.index in skipped:
            stamp = the_plan.stamps.get(item.name, {})
            items.append({"input": item.source, "name": item.name, "status": "skipped",
                          "reason": "up to date", "outputs": stamp.get("outputs", config.outputs(item.name)),
                          "metrics": stamp.get("metrics", {}), "warnings": stamp.get("warnings", [])})
        else:
            items.append({"input": item.source, "name": item.name, "status": "not run"})
    done = [r for r in items if r["status"] == "done"]
    failed = [r for r in items if r["status"] == "failed"]
    totals = {step: round(sum(r.get("timings_s", {}).get(step, 0.0) for r in items), 6) for step in STEPS}
    cpu_s = round(sum(r.get("cpu_s", 0.0) for r in items if r["status"] in ("done", "failed")), 3)
    metric_means = {}
    for name in config.output.metrics:
        values = [r["metrics"][name] for r in items if isinstance(r.get("metrics", {}).get(name), float)]
        if values:
            metric_means[name] = sum(values) / len(values)
    return {
        "mcdf": __version__,
        "config": str(config.source.resolve()) if config.source else None,
        "output_dir": str(config.output.dir),
        "started": started.isoformat(timespec="seconds"),
        "wall_s": round(wall_s, 3),
        "plan_s": round(planned_s, 3),
        "run_s": round(run_s, 3),
        "interrupted": interrupted,
        "executor": executor,
        "counts": {"inputs": len(items), "done": len(done), "skipped": len(the_plan.skipped), "failed": len(failed),
                   "not_run": sum(r["status"] == "not run" for r in items)},
        "items_per_s": round(len(done) / run_s, 3) if done and run_s > 0 else None,
        "totals_s": totals,
        "cpu_s": cpu_s,
        "mean_s": {step: round(totals[step] / len(done), 6) for step in STEPS} if done else {},
        "metrics_mean": metric_means,
        "skipped": [item.name for item in the_plan.skipped],
        "failed": [{"input": r["input"], "name": r["name"], "step": r.get("step"), "error": r.get("error")}
                   for r in failed],
        "settings_sha256": the_plan.settings_digest,
        "items": items,
    }


class _Progress:
    """A rich progress bar on stderr (items, items/s, ETA), or nothing."""

    def __init__(self, total: int, *, enabled: bool):
        self.total, self.enabled = total, enabled and total > 0
        self._progress = None

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn,
                                       TimeElapsedColumn, TimeRemainingColumn)
            from rich.text import Text

            class Rate(ProgressColumn):
                def render(self, task):
                    speed = task.finished_speed or task.speed
                    return Text("-- items/s" if speed is None else f"{speed:.1f} items/s")

            self._progress = Progress(
                TextColumn("mcdf"), BarColumn(), MofNCompleteColumn(), Rate(), TimeElapsedColumn(),
                TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True), transient=False)
            self._progress.start()
            self._task = self._progress.add_task("items", total=self.total)
        return self

    def __exit__(self, *exc):
        if self._progress is not None:
            self._progress.stop()
        return False

    def advance(self):
        if self._progress is not None:
            self._progress.advance(self._task)

    def wrap(self, report):
        def say(line: str) -> None:
            if self._progress is not None:
                self._progress.console.print(line, markup=False, highlight=False, soft_wrap=True)
            elif report is not None:
                report(line)
        return say


def _plugin_infos() -> dict:
    """Entry-point name -> PluginInfo (distribution, version) of the installed plugins."""
    from mcdf.pluginmanager import make_plugin_manager

    try:
        return dict(make_plugin_manager().mcdf_plugin_info)
    except McdfError:
        return {}
