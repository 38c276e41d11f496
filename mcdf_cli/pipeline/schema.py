"""The validated form of a pipeline config: one frozen dataclass per TOML table."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from mcdf.errors import McdfError
from mcdf.options import ENCODE
from mcdf.stages import StageRegistry

#: Executors ``[run] executor`` may name.
EXECUTORS = ("process", "inprocess", "dask")
#: Folder (inside the output folder) holding one stamp per item.
STAMP_DIR = ".mcdf-stamps"
SUMMARY_NAME = "summary.json"
#: The pipeline steps timed per item, in order.
STEPS = ("load", "encode", "write", "render", "export", "metrics")


class ConfigError(McdfError, ValueError):
    """A pipeline config is invalid: one or more errors, each one line ``FILE:LINE: KEY: problem``.

    ``errors`` lists them all (``[self]`` for a single one); ``message``, ``source``, ``key``
    and ``line`` are the first's. ``str()`` is the errors' lines, one per line: a single
    error is one line.
    """

    def __init__(self, message: str, *, source: Path | str | None = None, key: str | None = None,
                 line: int | None = None):
        self.message, self.source, self.key, self.line = message, source, key, line
        where = str(source) if source is not None else "config"
        if line is not None:
            where += f":{line}"
        self.errors: list[ConfigError] = [self]
        super().__init__(f"{where}: {key}: {message}" if key else f"{where}: {message}")

    @classmethod
    def of(cls, errors: list[ConfigError]) -> ConfigError:
        """One error holding ``errors`` (each may hold several itself), in that order."""
        flat = [e for error in errors for e in error.errors]
        if len(flat) == 1:
            return flat[0]
        first = flat[0]
        combined = cls(first.message, source=first.source, key=first.key, line=first.line)
        combined.errors = flat
        combined.args = ("\n".join(e.args[0] for e in flat),)
        return combined

    @property
    def lines(self) -> list[str]:
        """One line per error."""
        return [e.args[0] for e in self.errors]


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

    ``paths`` as written (files, globs, folders); ``files`` the resolved, absolute input files;
    ``frames`` per file the items it makes, ``(frame, name)``: ``((None, STEM),)`` for a still
    image, one per frame (``STEM-k``) for an animated GIF, APNG or WebP (empty: still images).
    """

    paths: tuple[str, ...]
    files: tuple[Path, ...] = ()
    recursive: bool = False
    frames: tuple[tuple[tuple[int | None, str], ...], ...] = ()

    def items(self) -> list[tuple[Path, int | None, str]]:
        """Every item, ``(file, frame or None, name)``, in input order."""
        from mcdf.pipeline.config import item_name

        if not self.frames:
            return [(path, None, item_name(path)) for path in self.files]
        return [(path, frame, name) for path, made in zip(self.files, self.frames) for frame, name in made]


@dataclass(frozen=True)
class EncodeConfig:
    """``[encode]``: the settings of :data:`mcdf.options.ENCODE` that belong to no single stage.

    Each field has the setting's name, default and range (``merge_threshold`` and
    ``line_colours`` are parameters of ``[stages.flatten]`` and ``[stages.outline]``).
    """

    size: int = ENCODE.size.default
    input_size: int | None = None  # None: twice size
    outline_metric: str = ENCODE.outline_metric.default
    cutoff: float | None = None  # None: calibrated per image
    spread: float = ENCODE.spread.default
    reach: float = ENCODE.reach.default
    relsdf_base: float = ENCODE.relsdf_base.default
    relsdf_rate: float = ENCODE.relsdf_rate.default
    bits: int = ENCODE.bits.default
    min_region_area: int = ENCODE.min_region_area.default
    corners: str | None = ENCODE.corners.default  # a corners stage's name; None: no corner channels
    max_pixels: int = ENCODE.max_pixels.default
    strict: bool = ENCODE.strict.default
    key_colour: str | None = ENCODE.key_colour.default


#: The ``[encode]`` keys: every encode setting that is not a stage's parameter.
ENCODE_KEYS = tuple(f.name for f in dataclasses.fields(EncodeConfig))


@dataclass(frozen=True)
class StagesConfig:
    """``[stages.KIND]``: which stage of each kind runs, and its parameters.

    The outline channel's metric is ``encode.outline_metric`` (with ``relsdf_base`` and
    ``relsdf_rate``); ``[stages.field_metric]`` is its deprecated spelling.
    """

    flatten: StageConfig = StageConfig("flatten", "default")
    outline: StageConfig = StageConfig("outline", "dark")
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
class AtlasConfig:
    """One ``[[output.atlas]]``: every item's fields packed into one sprite sheet, ``OUT/NAME.mcdf``.

    ``padding`` None means the spread rounded up (:func:`mcdf.atlas.make_atlas`); ``export``
    names an exporter that also writes the sheet's textures (``OUT/NAME`` or ``OUT/NAME.exr``),
    in ``layout`` (None: the exporter's default).
    """

    name: str = "atlas"
    padding: int | None = None
    max_size: int = 4096
    export: str | None = None
    layout: str | None = None
    extension: str = ""

    def filenames(self) -> list[str]:
        """What this sheet writes, relative to the output folder."""
        files = [f"{self.name}.mcdf"]
        return files + [f"{self.name}{self.extension}"] if self.export else files


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``: where results go and which ones."""

    dir: Path
    mcdf: bool = True
    summary: bool = True
    renders: tuple[RenderConfig, ...] = ()
    exports: tuple[ExportConfig, ...] = ()
    atlases: tuple[AtlasConfig, ...] = ()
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
    #: One line per deprecated key the config used (``FILE:LINE: KEY: deprecated; ...``).
    warnings: tuple[str, ...] = ()

    @property
    def input_size(self) -> int:
        """The longest side inputs are worked at: ``encode.input_size``, else twice ``encode.size``."""
        return self.encode.input_size or 2 * self.encode.size

    svg_size = input_size  # deprecated name (input.svg_size), for callers of the Python API

    def outputs(self, name: str) -> list[str]:
        """Files (and export folders) one item writes, relative to the output folder (the stamp aside)."""
        files = [f"{name}.mcdf"] if self.output.mcdf else []
        return (files + [r.filename(name) for r in self.output.renders]
                + [e.filename(name) for e in self.output.exports])

    def folder_outputs(self, name: str) -> set[str]:
        """The entries of :meth:`outputs` that are folders (exports of folder formats)."""
        return {e.filename(name) for e in self.output.exports if e.is_folder}

    def output_parts(self, name: str) -> list[tuple[str, str]]:
        """``(label, path)`` of each output of :meth:`outputs`: ``mcdf``, ``render 1``, ``export 1`` ..."""
        parts = [("mcdf", f"{name}.mcdf")] if self.output.mcdf else []
        parts += [(f"render {i + 1}", r.filename(name)) for i, r in enumerate(self.output.renders)]
        return parts + [(f"export {i + 1}", e.filename(name)) for i, e in enumerate(self.output.exports)]

    def part_settings(self, registry: StageRegistry | None = None) -> dict[str, dict]:
        """What shapes each part of an item's outputs, as plain JSON data (stamped per output).

        ``encode``: the encoded image (the encode settings and stages); then one entry per
        label of :meth:`output_parts` (a render: its table and the renderer; an export: its
        table and the exporter), and ``metrics`` when there are metrics. An output's stamp
        hashes its own entry with ``encode``'s: changing a render's width re-renders only.
        """
        settings = self.item_settings(registry)
        stages = dict(settings["stages"])
        renderer = stages.pop("renderer")
        output = settings["output"]
        parts: dict[str, dict] = {"encode": {"encode": settings["encode"], "stages": stages}}
        if self.output.mcdf:
            parts["mcdf"] = {}
        for i, render in enumerate(output["renders"]):
            parts[f"render {i + 1}"] = {"render": render, "renderer": renderer}
        for i, export in enumerate(output.get("exports", [])):
            parts[f"export {i + 1}"] = {"export": export}
        if self.output.metrics:
            parts["metrics"] = {"metrics": output["metrics"], "background": output["metrics_background"],
                                "renderer": renderer}
        return parts

    def item_settings(self, registry: StageRegistry | None = None) -> dict:
        """Everything that shapes an item's outputs, as plain JSON data (hashed into each stamp)."""
        from mcdf.pluginmanager import plugin_infos

        infos = plugin_infos()

        def provenance(kind: str, name: str) -> dict:
            if registry is None:
                return {}
            plugin = registry.get(kind, name).plugin
            info = infos.get(plugin)
            return {"plugin": plugin, "distribution": info and info.distribution, "version": info and info.version}

        stages = {}
        for stage in self.stages.all():
            stages[stage.kind] = {"name": stage.name, "params": stage.params, **provenance(stage.kind, stage.name)}
        if self.encode.outline_metric != "none":
            stages["field_metric"] = {"name": self.encode.outline_metric,
                                      **provenance("field_metric", self.encode.outline_metric)}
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
            "encode": {**dataclasses.asdict(self.encode), "input_size": self.input_size},
            "stages": stages,
            "output": output,
        }
