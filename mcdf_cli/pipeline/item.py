"""One work item: load, encode, write, render, export and measure an input."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from mcdf import __version__
from mcdf.atomic import atomic_write_bytes
from mcdf.colours import composite_over
from mcdf.errors import McdfError, StageError
from mcdf.images import save_image
from mcdf.pipeline import parts
from mcdf.pipeline.planning import WorkItem, check_stamp_folder, stamp_key, stamp_path
from mcdf.pipeline.schema import STEPS, PipelineConfig
from mcdf.stages import StageRegistry, takes_keyword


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


#: Largest input file an item reads (the raster limit; an SVG stage refuses more than its own).
MAX_INPUT_BYTES = 256 << 20


def load_input(item: WorkItem, config: PipelineConfig, registry) -> tuple:
    """Read the item's input once, hash those bytes and decode them: ``(rgba, sha256)``.

    The plan hashed the file earlier; a file swapped since must not be decoded as the new
    content and stamped with the old hash (the next run would call a stale output up to
    date). The stamp records the hash of exactly the bytes decoded. A source stage that takes
    no ``data`` (a plugin's) reads the file itself: the file is hashed again afterwards, and
    an item whose input changed while it was read fails.
    """
    import hashlib

    import mcdf
    from mcdf.errors import InputImageError
    from mcdf.fileio import FileTooLarge, NotRegularFile, read_regular

    path = Path(item.source)
    try:
        data = read_regular(path, MAX_INPUT_BYTES)
    except FileNotFoundError:
        raise InputImageError(f"{path}: no such file") from None
    except (NotRegularFile, FileTooLarge) as exc:
        raise InputImageError(f"{path}: {exc.strerror}") from None
    except OSError as exc:
        raise InputImageError(f"{path}: cannot read ({exc.strerror or exc})") from None
    digest = hashlib.sha256(data).hexdigest()
    suffix = path.suffix.lower()
    stage = next((registry.get("source", name) for name in registry.names("source")
                  if suffix in registry.get("source", name).attributes.get("suffixes", ())), None)
    takes_data = stage is not None and takes_keyword(stage, "data")
    frame = {"frame": item.frame} if item.frame is not None else {}
    if takes_data:
        rgba = stage(path, target_size=config.input_size, max_pixels=config.encode.max_pixels, data=data, **frame)
        if not (isinstance(rgba, np.ndarray) and rgba.ndim == 3 and rgba.shape[2] == 4 and rgba.dtype == np.uint8):
            raise StageError(f"source stage {stage.name!r} (plugin {stage.plugin}) did not return an (H, W, 4) "
                             f"uint8 image")
        return rgba, digest
    rgba = mcdf.load_image(path, input_size=config.input_size, registry=registry, max_pixels=config.encode.max_pixels,
                           **frame)
    try:
        after = hashlib.sha256(read_regular(path, MAX_INPUT_BYTES)).hexdigest()
    except OSError:
        after = None
    if after != digest:
        raise McdfError(f"{path}: changed while it was read; run again")
    return rgba, digest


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
        check_stamp_folder(out, config.source)  # again: the folder may have been swapped for a link since the plan
        stamp = stamp_path(out, item.name)
        stamp.unlink(missing_ok=True)
        rgba, input_sha256 = load_input(item, config, registry)
        key = stamp_key(input_sha256, item.settings_sha256) if item.settings_sha256 else item.stamp_key
        part_keys = parts.part_keys(input_sha256, item.part_digests)
        lap("load")
        step = "encode"
        enc, stages = config.encode, config.stages
        reused = parts.reuse_encoded(item, out, input_sha256)  # stamps per output: see mcdf.pipeline.parts
        fresh = set(item.fresh) if reused else set()  # outputs up to date, kept as they are
        encoded = (item.encoded, reused[1]) if reused else None  # (path, sha256) of the kept .mcdf
        image = reused[0] if reused else mcdf.encode(
            rgba, size=enc.size, spread=enc.spread, reach=enc.reach, cutoff=enc.cutoff, bits=enc.bits,
            min_region_area=enc.min_region_area,
            outline_metric=enc.outline_metric, relsdf_base=enc.relsdf_base, relsdf_rate=enc.relsdf_rate,
            flatten=stages.flatten.name, flatten_options=stages.flatten.params,
            outline=stages.outline.name, outline_options=stages.outline.params,
            colouring=stages.colouring.name, regions=stages.regions.name, strict=enc.strict,
            key_colour=enc.key_colour, corners=enc.corners, registry=registry,
        )
        name = Path(item.source).name  # not UTF-8: U+FFFD, not lone surrogates, which iNFO cannot hold
        image.info["source"] = name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
        if item.frame is not None:
            image.info["frame"] = item.frame
        result["warnings"] = list(image.info.get("warnings", []))
        result["image"] = {"size": [image.width, image.height], "colours": len(image.lut),
                           "regions": image.info.get("regions"), "fit": image.info.get("fit")}
        lap("encode")
        for i, export in enumerate(config.output.exports):  # before writing anything: all the outputs or none
            step = "export"
            reason = layouts.unsupported_reason(image, export.layout) if export.layout in layouts.LAYOUTS else None
            if reason:
                raise McdfError(f"export {i + 1} ({export.format}, layout {export.layout}): {reason}")
        if config.output.mcdf:
            step = "write"
            if "mcdf" not in fresh:
                encoded = (f"{item.name}.mcdf", parts.write_encoded(image, out / f"{item.name}.mcdf"))
                (out / parts.cache_path(item.name)).unlink(missing_ok=True)
            result["outputs"].append(f"{item.name}.mcdf")
            lap("write")
        elif encoded is None or encoded[0] != parts.cache_path(item.name):  # kept for a later run's renders
            step = "write"
            encoded = (parts.cache_path(item.name), parts.write_encoded(image, out / parts.cache_path(item.name)))
            lap("write")
        step = "render"
        for i, render in enumerate(config.output.renders):
            if f"render {i + 1}" in fresh:
                result["outputs"].append(render.filename(item.name))
                continue
            pixels = mcdf.render(image, width=render.width, height=render.height, scale=render.scale,
                                 cutoff=render.cutoff, background=render.background,
                                 renderer=stages.renderer.name, registry=registry)
            rel = render.filename(item.name)
            save_image(pixels, out / rel)
            result["outputs"].append(rel)
        if config.output.renders:
            lap("render")
        for i, export in enumerate(config.output.exports):
            step = "export"
            rel = export.filename(item.name)
            if f"export {i + 1}" in fresh:
                result["outputs"].append(rel)
                continue
            mcdf.export_image(image, out / rel, format=export.format, layout=export.layout, registry=registry)
            result["outputs"].append(rel)
        if config.output.exports:
            lap("export")
        if config.output.metrics and "metrics" in fresh:
            result["metrics"] = dict(parts.previous_stamp(item).get("metrics", {}))
        elif config.output.metrics:
            step = "metrics"
            h, w = rgba.shape[:2]
            background = config.output.metrics_background
            test = mcdf.render(image, width=w, height=h, background=background, renderer=stages.renderer.name,
                               registry=registry)[..., :3]
            reference = composite_over(rgba, background)
            for name in config.output.metrics:
                value = float(registry.get("quality_metric", name)(reference, test))
                result["metrics"][name] = value if math.isfinite(value) else str(value)
            lap("metrics")
        step = "stamp"
        record = {"mcdf": __version__, "key": key, "input": item.source, "input_sha256": input_sha256,
                  "outputs": result["outputs"], "metrics": result["metrics"], "warnings": result["warnings"],
                  "image": result["image"], "timings_s": timings, "encoded": encoded[0],
                  "encoded_sha256": encoded[1], "parts": part_keys,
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
