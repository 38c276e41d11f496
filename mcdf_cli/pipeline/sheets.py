"""``[[output.atlas]]``: after the items, every item's fields packed into one sprite sheet.

A sheet is built from the encoded images the items keep (``NAME.mcdf``, or the copy in the
stamps folder when ``output.mcdf`` is off), so it costs no encoding; it is rebuilt on every
run, from every item that has an encoded image (a failed item is left out and named in the
sheet's entry of the summary).
"""

from __future__ import annotations

import time
from pathlib import Path

from mcdf.pipeline.parts import cache_path
from mcdf.pipeline.schema import AtlasConfig, PipelineConfig


def kept_image_path(config: PipelineConfig, name: str) -> Path:
    """Where item ``name``'s encoded image is kept."""
    out = config.output.dir
    return out / (f"{name}.mcdf" if config.output.mcdf else cache_path(name))


def build_sheet(config: PipelineConfig, atlas: AtlasConfig, items: list[dict], registry=None) -> dict:
    """Pack the items that have an encoded image into ``atlas``; returns its summary entry (never raises).

    ``items`` are the summary's items, in input order. The entry holds ``status`` ('done' or
    'failed'), ``outputs``, ``frames``, ``left_out`` (items without an image) and ``error``.
    """
    import mcdf
    from mcdf.atlas import make_atlas, sheet_stats

    t0 = time.perf_counter()
    entry: dict = {"name": atlas.name, "status": "failed", "outputs": [], "frames": 0, "left_out": []}
    images = []
    try:
        for item in items:
            path = kept_image_path(config, item["name"])
            if item.get("status") in ("done", "skipped") and path.is_file():
                images.append((item["name"], mcdf.read_mcdf(path)))
            else:
                entry["left_out"].append(item["name"])
        sheet = make_atlas(images, padding=atlas.padding, max_size=atlas.max_size)
        mcdf.write_mcdf(sheet, config.output.dir / f"{atlas.name}.mcdf")
        entry["outputs"].append(f"{atlas.name}.mcdf")
        if atlas.export:
            target = f"{atlas.name}{atlas.extension}"
            mcdf.export_image(sheet, config.output.dir / target, format=atlas.export, layout=atlas.layout,
                              registry=registry)
            entry["outputs"].append(target)
        entry.update(status="done", frames=len(sheet.frames), size=[sheet.width, sheet.height],
                     stats=sheet_stats(sheet))
    except Exception as exc:  # a sheet that cannot be made must not lose the items' own outputs
        entry["error"] = f"atlas {atlas.name!r}: {exc}"
    entry["wall_s"] = round(time.perf_counter() - t0, 6)
    return entry
