"""Reading and checking a pipeline config: TOML in, a :class:`~mcdf.pipeline.schema.PipelineConfig` out."""

from __future__ import annotations

import dataclasses
import glob
import os
import re
import tomllib
from pathlib import Path
from typing import Callable, Mapping

from mcdf.errors import McdfError
from mcdf.options import ENCODE
from mcdf.fileio import NotRegularFile, read_regular
from mcdf.pipeline.checker import Checker, dotted, toml_repr
from mcdf.pipeline.schema import (AtlasConfig, ENCODE_KEYS, EXECUTORS, STAMP_DIR, SUMMARY_NAME, ConfigError, EncodeConfig,
                                  ExportConfig,
                                  InputConfig, OutputConfig, PipelineConfig, RenderConfig, RunConfig, StageConfig,
                                  StagesConfig)
from mcdf.stages import StageRegistry


def item_name(path) -> str:
    """The name an input's outputs are called by: its stem, or its whole name when the stem is only dots.

    ``...png`` has the stem ``..`` and ``..png`` the stem ``.``: an export folder ``OUT/..``
    would be the output folder's parent. Such inputs are named ``...png`` and ``..png``.
    """
    path = Path(path)
    return path.stem if path.stem.strip(".") else path.name


#: Largest config file read (a config is a page of keys; this is room for long input lists).
MAX_CONFIG_BYTES = 16 << 20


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
        text = read_regular(path, MAX_CONFIG_BYTES).decode("utf-8")
    except FileNotFoundError:
        raise ConfigError("no such file", source=path) from None
    except NotRegularFile as exc:
        raise ConfigError(f"cannot read: {exc.strerror}", source=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", source=path) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"at line (\d+)", str(exc))
        raise ConfigError(f"invalid TOML: {exc}", source=path, line=int(found[1]) if found else None) from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise ConfigError("invalid TOML: arrays or inline tables nested too deeply", source=path) from None
    try:
        return parse_config(data, base_dir=path.resolve().parent, source=path, text=text, registry=registry)
    except RecursionError:  # a deep value tomllib did parse (its limit is the interpreter's)
        raise ConfigError("values nested too deeply", source=path) from None


def parse_config(data: Mapping, *, base_dir: str | os.PathLike = ".", source: str | os.PathLike | None = None,
                 text: str | None = None, registry: StageRegistry | None = None) -> PipelineConfig:
    """Validate config data (as :mod:`tomllib` returns it) into a :class:`PipelineConfig`.

    ``text``, the TOML source, lets errors give line numbers. ``registry`` (default: the
    installed plugins) is what stage names and parameters are checked against.

    Tables and keys (all optional but ``input.paths`` and ``output.dir``)::

        [input]   paths, recursive = false
        [encode]  size = 256, input_size = 2 * size, outline_metric = "relsdf" (or sdf, df, none),
                  cutoff = calibrated, spread = 4.0, reach = 2.0, relsdf_base = 2.0,
                  relsdf_rate = 10.0, bits = 8, min_region_area = 4, max_pixels = 64 Mi
                  (the settings of mcdf.options.ENCODE, by the names the API and the CLI use)
        [stages.flatten]      name = "default", and the stage's own parameters (merge_threshold)
        [stages.outline]      name = "dark", and the stage's own parameters (line_colours)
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

    Deprecated for one release, each with a warning in :attr:`PipelineConfig.warnings`:
    ``[input] svg_size`` and ``max_pixels`` (now ``encode.input_size``, ``encode.max_pixels``),
    ``[stages.field_metric] name``, ``base``, ``rate`` (now ``encode.outline_metric``,
    ``relsdf_base``, ``relsdf_rate``).
    """
    if registry is None:
        from mcdf.pluginmanager import default_registry

        registry = default_registry()
    ck = Checker(Path(source) if source is not None else None, text)
    base = Path(base_dir).resolve()
    if not isinstance(data, Mapping):
        raise ck.error((), "the config must be a table")
    # Every independent part is checked and every error collected: all are reported at once.
    ck.keys(data, (), ("input", "encode", "stages", "output", "run"))
    encode, stages, run_config = EncodeConfig(), StagesConfig(), RunConfig()
    with ck.collect():
        encode = _parse_encode(ck, data, registry)
    paths = files = out_dir = None
    recursive = False
    with ck.collect():
        paths, recursive, files = _parse_input(ck, data, base, registry)
    with ck.collect():
        stages = _parse_stages(ck, ck.table(data, ("stages",)), registry)
    with ck.collect():
        out_dir = _parse_output_dir(ck, data, base)
    output = None
    with ck.collect():
        output = _parse_output(ck, ck.table(data, ("output",)), out_dir or base, registry)
    with ck.collect():
        run_config = _parse_run(ck, ck.table(data, ("run",)))
    inputs = None
    if files is not None and out_dir is not None:
        # Outputs are never inputs (a folder or glob that holds the output folder would take in its renders).
        kept = tuple(f for f in files if not f.is_relative_to(out_dir))
        if kept:
            inputs = InputConfig(tuple(paths), kept, recursive, tuple(_frames(path, registry) for path in kept))
        elif files:  # (none at all: each entry's error is recorded)
            ck.record(ck.error(("input", "paths"), f"every input lies inside the output folder {out_dir}"))
    if inputs is not None and output is not None and out_dir is not None:
        config = PipelineConfig(inputs, dataclasses.replace(output, dir=out_dir), encode, stages, run_config,
                                Path(source) if source else None, base, tuple(ck.warnings))
        if not ck.errors:  # a cross-check: on values replaced by defaults it would find clashes of its own
            with ck.collect():
                _check_output_names(ck, config)
    ck.raise_errors()
    return config


def _parse_input(ck: Checker, data: Mapping, base: Path, registry: StageRegistry):
    table = ck.table(data, ("input",), required=True)
    ck.keys(table, ("input",), ("paths", "recursive"), hidden=[old[1] for old in DEPRECATED if old[0] == "input"])
    paths = ck.get(table, ("input", "paths"), required=True)
    if isinstance(paths, str):
        paths = [paths]
    if not isinstance(paths, list) or not paths or not all(isinstance(p, str) and p for p in paths):
        raise ck.error(("input", "paths"), "must be a non-empty list of paths, globs or folders (strings)")
    recursive = ck.boolean(table, ("input", "recursive"), False)
    return paths, recursive, _resolve_inputs(ck, paths, base, recursive, registry)


def _parse_output_dir(ck: Checker, data: Mapping, base: Path) -> Path:
    table = ck.table(data, ("output",), required=True)
    out_dir = ck.get(table, ("output", "dir"), required=True)
    if not isinstance(out_dir, str) or not out_dir:
        raise ck.error(("output", "dir"), "must be a folder path (a string)")
    out_dir = (base / Path(out_dir).expanduser()).resolve()
    if out_dir.exists() and not out_dir.is_dir():
        raise ck.error(("output", "dir"), f"{out_dir} exists and is not a folder")
    return out_dir


def _parse_output(ck: Checker, table: dict, out_dir: Path, registry: StageRegistry) -> OutputConfig:
    """``[output]`` but its ``dir`` (``out_dir``, which the render and export dirs are checked against)."""
    ck.keys(table, ("output",), ("dir", "mcdf", "summary", "render", "export", "atlas", "metrics",
                                 "metrics_background", "allow_outside"))
    allow_outside = ck.boolean(table, ("output", "allow_outside"), False)
    renders = exports = ()
    before = len(ck.errors)
    with ck.collect():
        renders = _parse_renders(ck, table, out_dir, allow_outside)
    with ck.collect():
        exports = _parse_exports(ck, table, out_dir, allow_outside, registry)
    atlases = ()
    with ck.collect():
        atlases = _parse_atlases(ck, table, registry)
    outputs_ok = len(ck.errors) == before
    metrics = ck.get(table, ("output", "metrics"), [])
    if isinstance(metrics, str):
        metrics = [metrics]
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        ck.record(ck.error(("output", "metrics"), "must be a list of quality metric names"))
        metrics = []
    for name in metrics:
        with ck.collect():
            ck.stage_name("quality_metric", name, ("output", "metrics"), registry)
    background = ck.colour(table, ("output", "metrics_background"), "white")
    if background is None:
        ck.record(ck.error(("output", "metrics_background"), "metrics need an opaque background, not transparent"))
        background = (255, 255, 255, 255)
    output = OutputConfig(
        dir=out_dir,
        mcdf=ck.boolean(table, ("output", "mcdf"), True),
        summary=ck.boolean(table, ("output", "summary"), True),
        renders=renders,
        exports=exports,
        atlases=atlases,
        metrics=tuple(dict.fromkeys(metrics)),
        metrics_background=background,
    )
    if outputs_ok and not (output.mcdf or output.renders or output.exports or output.atlases or output.metrics):
        raise ck.error(("output", "mcdf"), "nothing to write: mcdf = false and no renders, exports, atlases or "
                                           "metrics")
    return output


def _parse_run(ck: Checker, table: dict) -> RunConfig:
    ck.keys(table, ("run",), ("executor", "workers", "address", "progress"))
    executor = ck.choice(table, ("run", "executor"), "process", EXECUTORS)
    address = ck.get(table, ("run", "address"), None)
    if address is not None and (not isinstance(address, str) or not address):
        ck.record(ck.error(("run", "address"), "must be a scheduler address such as 'tcp://host:8786'"))
        address = None
    if address is not None and executor != "dask":
        ck.record(ck.error(("run", "address"), 'only the dask executor takes an address (executor = "dask")'))
    progress = ck.get(table, ("run", "progress"), "auto")
    if progress not in ("auto", True, False):
        ck.record(ck.error(("run", "progress"), f'must be "auto", true or false, got {progress!r}'))
        progress = "auto"
    return RunConfig(
        executor=executor,
        workers=ck.number(table, ("run", "workers"), 0, integer=True, lo=0, hi=4096),
        address=address,
        progress=None if progress == "auto" else progress,
    )


#: Deprecated keys (for one release) and the ``[encode]`` setting each is the old name of.
DEPRECATED = {
    ("input", "svg_size"): "input_size",
    ("input", "max_pixels"): "max_pixels",
    ("stages", "field_metric", "name"): "outline_metric",
    ("stages", "field_metric", "base"): "relsdf_base",
    ("stages", "field_metric", "rate"): "relsdf_rate",
}


def _parse_encode(ck: Checker, data: Mapping, registry: StageRegistry) -> EncodeConfig:
    """``[encode]``: every :data:`~mcdf.options.ENCODE` setting that is no stage's parameter, by its name.

    The deprecated spellings (:data:`DEPRECATED`, and a setting's own ``aliases`` in
    ``[encode]``) still work, each with a warning; giving one and the current name is an error.
    """
    table = ck.table(data, ("encode",))
    aliases = {alias: name for name in ENCODE_KEYS for alias in ENCODE[name].aliases}
    staged = [s for s in ENCODE if s.stage]
    ck.keys(table, ("encode",), ENCODE_KEYS, hidden=tuple(aliases),
            hint="".join(f"; {s.name} is a parameter of [stages.{s.stage}]" for s in staged if s.name in table))
    old_tables = {("input",): data.get("input"), ("stages", "field_metric"): None}
    stages = data.get("stages")
    if isinstance(stages, Mapping):
        section = ck.table(stages, ("stages", "field_metric"), parent=("stages",))
        ck.keys(section, ("stages", "field_metric"), ("name", "base", "rate"))
        old_tables[("stages", "field_metric")] = section
    old_keys = {name: [] for name in ENCODE_KEYS}
    for alias, name in aliases.items():
        if alias in table:
            old_keys[name].append((("encode", alias), table))
    for key, name in DEPRECATED.items():
        where = old_tables.get(key[:-1])
        if isinstance(where, Mapping) and key[-1] in where:
            old_keys[name].append((key, where))
    values = {}
    for name in ENCODE_KEYS:
        with ck.collect():
            values[name] = _encode_value(ck, name, table, old_keys[name], registry)
    return EncodeConfig(**values)


def _encode_value(ck: Checker, name: str, table: dict, old_keys: list, registry: StageRegistry):
    setting, key = ENCODE[name], ("encode", name)
    found = [(key, table)] if name in table else []
    found += old_keys
    if len(found) > 1:
        given = " and ".join(dotted(k) for k, _ in found)
        raise ck.error(found[-1][0], f"{given} are the same setting; give only encode.{name} "
                                     f"({dotted(found[-1][0])} is its deprecated name)")
    if found and found[0][0] != key:
        key, where = found[0]
        ck.warn(key, f"deprecated; use encode.{name}")
    else:
        where = table
    value = ck.setting(where, key, setting, EncodeConfig.__dataclass_fields__[name].default)
    if name == "outline_metric" and value != "none":
        ck.stage_name("field_metric", value, key, registry)
    if name == "corners" and value not in (None, "none"):
        ck.stage_name("corners", value, key, registry)
    return value


def _parse_stages(ck: Checker, table: dict, registry: StageRegistry) -> StagesConfig:
    defaults = StagesConfig()
    ck.keys(table, ("stages",), [f.name for f in dataclasses.fields(StagesConfig)], hidden=("field_metric",),
            hint=" (quality metrics are output.metrics)")
    chosen = {}
    for default in defaults.all():
        with ck.collect():
            chosen[default.kind] = _parse_stage(ck, table, default, registry)
    return StagesConfig(**chosen)


def _parse_stage(ck: Checker, table: dict, default: StageConfig, registry: StageRegistry) -> StageConfig:
    kind = default.kind
    key = ("stages", kind)
    section = ck.table(table, key, parent=("stages",))
    name = ck.get(section, (*key, "name"), default.name)
    if not isinstance(name, str) or not name:
        raise ck.error((*key, "name"), f"must be the name of a {kind} stage (a string)")
    params = {k: v for k, v in section.items() if k != "name"}
    stage = ck.stage_name(kind, name, (*key, "name"), registry)
    if kind in ("flatten", "outline"):
        params = ck.stage_params(stage, params, key)
    elif params:
        extra = next(iter(params))
        hint = f"; did you mean encode.{extra}?" if extra in ENCODE_KEYS else ""
        raise ck.error((*key, extra), f"unknown key: {kind} stages take no parameters from the config "
                                      f"(only name){hint}")
    return StageConfig(kind, name, params)


def _output_tables(ck: Checker, table: dict, name: str) -> list[tuple[tuple, dict]]:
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


def _parse_renders(ck: Checker, table: dict, out_dir: Path, allow_outside: bool) -> tuple[RenderConfig, ...]:
    renders = []
    for key, entry in _output_tables(ck, table, "render"):
        with ck.collect():  # each one on its own: its errors do not hide the others'
            ck.keys(entry, key, ("scale", "width", "height", "cutoff", "background", "suffix", "dir"))
            scale = ck.number(entry, (*key, "scale"), None, lo=0, lo_open=True, hi=64)
            width = ck.number(entry, (*key, "width"), None, integer=True, lo=1, hi=32768)
            height = ck.number(entry, (*key, "height"), None, integer=True, lo=1, hi=32768)
            if scale is not None and (width or height):
                ck.record(ck.error((*key, "scale"), "give scale or width/height, not both"))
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


def _parse_exports(ck: Checker, table: dict, out_dir: Path, allow_outside: bool,
                   registry: StageRegistry) -> tuple[ExportConfig, ...]:
    from mcdf.export import KIND, check_layout_option

    exports = []
    for key, entry in _output_tables(ck, table, "export"):
        with ck.collect():  # each one on its own: its errors do not hide the others'
            ck.keys(entry, key, ("format", "layout", "dir", "suffix"))
            fmt = ck.get(entry, (*key, "format"), required=True)
            if not isinstance(fmt, str) or not fmt:
                raise ck.error((*key, "format"),
                               f"must be the name of an {KIND} stage (a string), got {toml_repr(fmt)}")
            stage = ck.stage_name(KIND, fmt, (*key, "format"), registry)
            layout = ck.get(entry, (*key, "layout"), None)
            if layout is not None and not isinstance(layout, str):
                raise ck.error((*key, "layout"),
                               f"must be a texture layout name (a string), got {toml_repr(layout)}")
            try:
                check_layout_option(stage, layout)
            except McdfError as exc:
                raise ck.error((*key, "layout"), f"{exc} (plugin {stage.plugin})") from None
            if layout is None:
                layout = stage.attributes.get("default_layout")
            suffix = ck.get(entry, (*key, "suffix"), "")
            if not isinstance(suffix, str) or not _SAFE_NAME.fullmatch(suffix):
                raise ck.error((*key, "suffix"),
                               f"must be a string of letters, digits and ._@+-, got {toml_repr(suffix)}")
            folder = _output_folder(ck, entry, key, out_dir, allow_outside)
            extension = stage.attributes.get("suffix") or ""
            exports.append(ExportConfig(fmt, layout, suffix, folder, str(extension)))
    return tuple(exports)


def _parse_atlases(ck: Checker, table: dict, registry: StageRegistry) -> tuple[AtlasConfig, ...]:
    from mcdf.export import KIND, check_layout_option

    atlases = []
    for key, entry in _output_tables(ck, table, "atlas"):
        with ck.collect():
            ck.keys(entry, key, ("name", "padding", "max_size", "export", "layout"))
            name = ck.get(entry, (*key, "name"), "atlas")
            if not isinstance(name, str) or not name or name in (".", "..") or not _SAFE_NAME.fullmatch(name):
                raise ck.error((*key, "name"), f"must be a file name of letters, digits and ._@+-, got "
                                               f"{toml_repr(name)}")
            padding = ck.number(entry, (*key, "padding"), None, integer=True, lo=0, hi=256)
            max_size = ck.number(entry, (*key, "max_size"), 4096, integer=True, lo=16, hi=16384)
            fmt = ck.get(entry, (*key, "export"), None)
            layout = ck.get(entry, (*key, "layout"), None)
            extension = ""
            if fmt is not None:
                if not isinstance(fmt, str) or not fmt:
                    raise ck.error((*key, "export"), f"must be the name of an {KIND} stage, got {toml_repr(fmt)}")
                stage = ck.stage_name(KIND, fmt, (*key, "export"), registry)
                try:
                    check_layout_option(stage, layout)
                except McdfError as exc:
                    raise ck.error((*key, "layout"), f"{exc} (plugin {stage.plugin})") from None
                layout = layout if layout is not None else stage.attributes.get("default_layout")
                extension = str(stage.attributes.get("suffix") or "")
            elif layout is not None:
                raise ck.error((*key, "layout"), "a layout needs an export format (export = \"png-set\", ...)")
            atlases.append(AtlasConfig(name, padding, max_size, fmt, layout, extension))
    names = [a.name for a in atlases]
    if len(set(names)) < len(names):
        raise ck.error(("output", "atlas"), f"two atlases are named {next(n for n in names if names.count(n) > 1)!r}")
    return tuple(atlases)


def _output_folder(ck: Checker, entry: dict, key: tuple, out_dir: Path, allow_outside: bool) -> str:
    """The ``dir`` of a render or an export: inside the output folder unless ``output.allow_outside``."""
    folder = ck.get(entry, (*key, "dir"), ".")
    if not isinstance(folder, str) or not folder:
        raise ck.error((*key, "dir"), f"must be a folder path (a string), got {toml_repr(folder)}")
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


def _resolve_inputs(ck: Checker, paths: list[str], base: Path, recursive: bool,
                    registry: StageRegistry) -> tuple[Path, ...]:
    suffixes = {s for name in registry.names("source") for s in registry.get("source", name).attributes.get("suffixes", ())}
    key = ("input", "paths")
    found: dict[Path, None] = {}
    for entry in paths:
        with ck.collect():  # each one on its own: its errors do not hide the others'
            pattern = str(Path(entry).expanduser())
            full = pattern if Path(pattern).is_absolute() else str(base / pattern)
            if glob.has_magic(pattern):
                matches = sorted(_glob(full))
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
    """Input files in ``folder`` (and, ``recursive``, below it, never through a linked folder)."""
    found = []
    for path in _walk(folder) if recursive else _entries(folder):
        if path.suffix.lower() in suffixes and _is_regular(path) and not any(
                part.startswith(".") for part in path.relative_to(folder).parts):
            found.append(path)
    return sorted(found)


#: Most directory entries a glob or a recursive folder visits: a bound on time, whatever the tree.
MAX_WALK_ENTRIES = 1_000_000


def _entries(folder: Path) -> list[Path]:
    try:
        with os.scandir(folder) as it:
            return [Path(e.path) for e in it]
    except OSError:
        return []


def _walk(folder: Path):
    """Every entry below ``folder``, depth first; links to folders are listed, not entered.

    ``**`` globs (``glob.glob(recursive=True)``) and ``Path.glob`` follow links to folders,
    so a link to ``.`` or ``..`` made them loop until the path grew too long: for ever, with
    a few such links. Here each folder is entered once, through its real path.
    """
    seen: set[tuple[int, int]] = set()
    stack = [folder]
    visited = 0
    while stack:
        current = stack.pop()
        try:
            info = os.stat(current)
        except OSError:
            continue
        if (info.st_dev, info.st_ino) in seen:
            continue
        seen.add((info.st_dev, info.st_ino))
        try:
            with os.scandir(current) as it:
                entries = sorted(it, key=lambda e: e.name)
        except OSError:
            continue
        for entry in entries:
            visited += 1
            if visited > MAX_WALK_ENTRIES:
                return
            path = Path(entry.path)
            yield path
            try:
                if entry.is_dir(follow_symlinks=False):
                    stack.append(path)
            except OSError:
                pass


def _glob(pattern: str) -> list[Path]:
    """``glob.glob(pattern, recursive=True)`` without following links to folders under ``**``.

    The part of the pattern before its first wildcard is a folder taken as written; after it,
    each component matches with :func:`fnmatch.fnmatchcase` as :mod:`glob` does (hidden names
    only by a pattern that starts with a dot), ``**`` any number of folders.
    """
    import fnmatch

    parts = Path(pattern).parts
    first = next(i for i, part in enumerate(parts) if glob.has_magic(part))
    root, rest = Path(*parts[:first]) if first else Path("."), parts[first:]

    def match(name: str, part: str) -> bool:
        if name.startswith(".") and not part.startswith("."):
            return False
        return fnmatch.fnmatchcase(name, part)

    found: list[Path] = []
    states = [(root, 0)]
    seen_states: set[tuple[str, int]] = set()
    budget = [MAX_WALK_ENTRIES]
    while states:
        folder, i = states.pop()
        if (str(folder), i) in seen_states:
            continue
        seen_states.add((str(folder), i))
        part = rest[i]
        last = i == len(rest) - 1
        if part == "**":
            if last:  # "a/**" lists everything below a, as glob does
                found.extend(p for p in _walk(folder) if not any(n.startswith(".") for n in p.relative_to(folder).parts))
                continue
            states.append((folder, i + 1))  # ** matches no folder at all
            for path in _walk(folder):
                budget[0] -= 1
                if budget[0] < 0:
                    break
                if path.is_dir() and not path.is_symlink() and not any(
                        n.startswith(".") for n in path.relative_to(folder).parts):
                    states.append((path, i + 1))
            continue
        if not glob.has_magic(part):
            candidate = folder / part
            if last:
                if os.path.lexists(candidate):
                    found.append(candidate)
            elif candidate.is_dir():
                states.append((candidate, i + 1))
            continue
        for path in _entries(folder):
            budget[0] -= 1
            if budget[0] < 0:
                break
            if match(path.name, part):
                if last:
                    found.append(path)
                elif path.is_dir():  # a link named by a plain wildcard is followed, as glob does
                    states.append((path, i + 1))
    return list(dict.fromkeys(found))


def _is_regular(path: Path) -> bool:
    try:
        return path.is_file()
    except OSError:
        return False


def _frames(path: Path, registry: StageRegistry) -> tuple[tuple[int | None, str], ...]:
    """The items ``path`` makes (see :attr:`InputConfig.frames`); an unreadable file is one item, which reports it."""
    from mcdf.api import input_frames

    try:
        made = input_frames(path, registry=registry)
    except McdfError:
        made = [(None, path.stem)]
    name = item_name(path)
    return tuple((frame, name if frame is None else f"{name}-{frame}") for frame, _ in made)


def _check_output_names(ck: Checker, config: PipelineConfig) -> None:
    """Refuse configs whose outputs would overwrite each other (or land inside an export folder)."""
    by_name: dict[str, Path] = {}
    for path, _, name in config.input.items():
        if name in by_name:
            raise ck.error(("input", "paths"), f"two inputs would write the same outputs ({name}.*): "
                                               f"{by_name[name]} and {path}")
        by_name[name] = path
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
    for path, _, name in config.input.items():
        for table, label, filename, folder in entries:
            key = blame(table, "dir")
            target = os.path.normpath(os.path.join(out.dir, filename(name)))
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
    for i, atlas in enumerate(out.atlases):
        for rel in atlas.filenames():
            target = os.path.normpath(os.path.join(out.dir, rel))
            if target in reserved or target in written:
                what = reserved.get(target) or f"{written[target][0]} of {written[target][1].name}"
                raise ck.error(("output", "atlas", i, "name"), f"atlas {atlas.name!r} would write "
                                                               f"{_shown(target, out.dir)}, as {what} does; "
                                                               "give it another name")
            written[target] = (f"atlas {atlas.name!r}", Path(rel), ("output", "atlas", i, "name"))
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
