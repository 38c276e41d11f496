"""Describing a ``.mcdf`` file: facts, channel statistics, problems, and a contact sheet."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from mcdf import layouts
from mcdf.formats.mcdf_container import minor_version
from mcdf.model import McdfImage

#: False colours of region IDs 1-4 in the ID map (paper, Fig. 5).
ID_COLOURS = np.array([[0, 0, 0], [230, 60, 60], [60, 170, 75], [60, 100, 230], [240, 200, 40]], np.uint8)


def _stats(samples: np.ndarray) -> dict:
    top = float(np.iinfo(samples.dtype).max)
    return {
        "sample_type": f"u{samples.dtype.itemsize * 8}",
        "min": round(float(samples.min()) / top, 4),
        "max": round(float(samples.max()) / top, 4),
        "mean": round(float(samples.mean()) / top, 4),
    }


def region_id_map(image: McdfImage) -> np.ndarray:
    """(H, W) uint8: the region ID (1-4) whose field is largest at each texel."""
    return (np.argmax(image.region_fields, axis=0) + 1).astype(np.uint8)


def problems(image: McdfImage) -> list[str]:
    """Validation problems: inconsistencies a renderer would show as wrong colours."""
    found = []
    try:
        image.validate()
    except ValueError as exc:
        return [str(exc)]
    found.extend(info_warnings(image.info))
    for k in range(4):
        if image.region_fields[k].max() == 0 and np.any(image.region_indices[k]):
            found.append(f"region ID {k + 1} has no field but non-zero indices")
    return found


def info_warnings(info: dict) -> list[str]:
    """The encoder's warnings in ``info["warnings"]`` as lines of text.

    ``iNFO`` is free JSON that any writer fills: a ``"warnings"`` that is not a list of
    strings (``1``, ``null``, an object) is reported as one problem line instead of breaking
    ``inspect``; entries that are not strings are shown as JSON.
    """
    import json

    value = info.get("warnings", []) if isinstance(info, dict) else []
    if isinstance(value, str):
        return [value]
    if not isinstance(value, list):
        shown = json.dumps(value, ensure_ascii=False)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        return [f'iNFO "warnings" is not a list of messages (it is {shown})']
    return [w if isinstance(w, str) else json.dumps(w, ensure_ascii=False) for w in value]


def info_fit(info: dict) -> dict | None:
    """``info["fit"]`` (the encoder's fit score, :func:`mcdf.fit.fit_score`) when it is well formed, else None."""
    fit = info.get("fit") if isinstance(info, dict) else None
    if not isinstance(fit, dict):
        return None
    ok = all(isinstance(fit.get(k), (int, float)) and not isinstance(fit.get(k), bool) for k in ("psnr", "off"))
    return fit if ok else None


def describe(image: McdfImage, *, file_bytes: int | None = None, path: str | None = None) -> dict:
    """A JSON-serialisable description of ``image`` (what ``mcdf inspect`` prints)."""
    p = image.params
    channels = []
    if image.outline is not None:
        channels.append({"name": f"outline ({p.outline_metric})", **_stats(image.outline)})
    for k in range(4):
        channels.append({"name": f"region field {k + 1}", **_stats(image.region_fields[k])})
    for k in range(4):
        used = np.unique(image.region_indices[k])
        channels.append({"name": f"region index {k + 1}", "sample_type": "u8", "lut_entries": used.tolist()})
    if image.outline_indices is not None:
        channels.append({"name": "outline index (oIDX)", "sample_type": "u8",
                         "lut_entries": image.outline_colours().tolist()})
    if image.corners is not None:
        chunk = "sCRN" if p.outline_metric == "relsdf3" else "cRNR"  # as the writer stores them (spec 8.9)
        for k in range(len(image.corners)):
            channels.append({"name": f"corner {k + 1} ({chunk})", **_stats(image.corners[k])})
    ids = region_id_map(image)
    sw, sh = image.source_size
    return {
        "file": path,
        "version": f"1.{minor_version(image)}",
        "file_bytes": file_bytes,
        "memory_bytes": image.nbytes(),
        "source_raster_bytes": 4 * sw * sh if sw and sh else None,
        "layouts": describe_layouts(image),
        "width": image.width,
        "height": image.height,
        "source_size": list(image.source_size),
        "parameters": p.to_dict(),
        "channels": channels,
        "lut": ["#" + "".join(f"{c:02x}" for c in entry) for entry in image.lut.tolist()],
        "region_id_coverage": {str(k): round(float(np.mean(ids == k)), 4) for k in range(1, 5)},
        "frames": [f.to_dict() for f in image.frames],
        "frame_padding": image.frame_padding,
        "info": image.info,
        "fit": info_fit(image.info),
        "problems": problems(image),
    }


def describe_layouts(image: McdfImage) -> list[dict]:
    """Each texture layout (spec #layouts): its textures and GPU bytes, or why the file does not fit it."""
    field_bits = 8 * image.region_fields.dtype.itemsize
    described = []
    for name in layouts.LAYOUTS:
        reason = layouts.unsupported_reason(image, name)
        shape = {"has_outline": image.outline is not None, "field_bits": field_bits,
                 "has_corners": image.corners is not None, "outline_indices": image.outline_indices is not None}
        specs = layouts.texture_specs(name, **shape)
        size = layouts.layout_bytes(name, image.width, image.height, len(image.lut), **shape)
        corners = None  # where the layout keeps the corner channels (spec #layouts)
        if image.corners is not None:
            held = [s.name for s in specs if "K1" in s.channels]
            corners = (f"in {held[0]}" if held else
                       f"none: rounded (the exports add mcdf_corners, {2 * image.width * image.height} bytes more)")
        described.append({
            "name": name,
            "code": layouts.LAYOUT_CODES[name],
            "fits": reason is None,
            "reason": reason,
            "gpu_bytes": size if reason is None else None,
            "corners": corners,
            "textures": [{"sampler": s.name, "format": s.format, "filter": s.filter, "channels": list(s.channels)}
                         for s in specs],
        })
    return described


#: What inspect adds to a metric's PARM name: which RelSDF it is (spec #chunk-parm).
_METRIC_NAMES = {"relsdf": " (RelSDF, paper, metric 3)", "relsdf2": " (RelSDF 2, metric 4)",
                 "relsdf3": " (RelSDF 3, metric 5)"}


def format_description(d: dict) -> str:
    """Human-readable text of :func:`describe`'s result."""
    p = d["parameters"]
    lines = [
        f"{d['file'] or '<image>'}: mcdf {d['version']}, {d['width']}x{d['height']} texels from a "
        f"{d['source_size'][0]}x{d['source_size'][1]} source",
        f"  size: {d['file_bytes']} bytes on disk, {d['memory_bytes']} bytes uncompressed in memory",
        f"  outline: {p['outline_metric']}{_METRIC_NAMES.get(p['outline_metric'], '')} (b={p['relsdf_base']:g}, "
        f"r={p['relsdf_rate']:g}, "
        f"spread {p['outline_spread']:g} texels), cutoff {p['cutoff']:g}, colour {p['outline_colour']}",
        f"  regions: spread {p['region_spread']:g} texels; ID coverage "
        + ", ".join(f"{k}: {v:.1%}" for k, v in d["region_id_coverage"].items()),
        f"  LUT ({len(d['lut'])}): " + " ".join(d["lut"]),
        "  channels:",
    ]
    for c in d["channels"]:
        if "lut_entries" in c:
            lines.append(f"    {c['name']:<22} u8   LUT entries {c['lut_entries']}")
        else:
            lines.append(
                f"    {c['name']:<22} {c['sample_type']:<4} min {c['min']:.3f}  max {c['max']:.3f}  mean {c['mean']:.3f}"
            )
    raster = d["source_raster_bytes"]
    texels = d["width"] * d["height"]
    lines.append("  texture layouts (GPU memory, uncompressed, no mipmaps"
                 + (f"; the source as an RGBA8 raster: {raster} bytes):" if raster else "):"))
    for layout in d["layouts"]:
        textures = ", ".join(f"{t['sampler']} {t['format']}" for t in layout["textures"])
        if layout["fits"]:
            ratio = f", {layout['gpu_bytes'] / raster:.0%} of the raster" if raster else ""
            corners = f"; corner channels {layout['corners']}" if layout.get("corners") else ""
            lines.append(f"    {layout['name']:<9} {layout['gpu_bytes']:>9} bytes "
                         f"({layout['gpu_bytes'] / texels:.1f} per texel{ratio}): {textures}{corners}")
        else:
            lines.append(f"    {layout['name']:<9} does not fit: {layout['reason']}")
    frames = d.get("frames") or []
    if frames:
        used = sum(f["width"] * f["height"] for f in frames)
        lines.append(f"  frames ({len(frames)}, padding {d['frame_padding']} texels; the sheet is "
                     f"{texels / used:.2f}x their {used} texels):")
        shown = frames if len(frames) <= 24 else frames[:20]
        for f in shown:
            lines.append(f"    {f['name']:<22} {f['width']}x{f['height']} at ({f['x']}, {f['y']}), source "
                         f"{f['source_width']}x{f['source_height']}, cutoff {f['cutoff']:.4g}")
        if len(shown) < len(frames):
            lines.append(f"    ... and {len(frames) - len(shown)} more (--json lists all)")
    fit = d.get("fit")
    if fit:
        at = fit.get("size")
        where = f" at {at[0]}x{at[1]}" if isinstance(at, list) and len(at) == 2 else ""
        lines.append(f"  fit: {fit['psnr']:.2f} dB PSNR against the input{where}, {100 * fit['off']:.1f} % of "
                     f"the pixels off by more than 8 levels")
    if d["problems"]:
        lines.append("  problems:")
        lines.extend(f"    - {msg}" for msg in d["problems"])
    else:
        lines.append("  problems: none")
    return "\n".join(lines)


def contact_sheet(image: McdfImage, *, tile: int = 192, render: np.ndarray | None = None) -> np.ndarray:
    """Every channel as a labelled tile, the region-ID false-colour map and the LUT.

    Returns an (H, W, 3) uint8 sheet: row 1 the outline, region-ID map, LUT and render;
    row 2 the four region fields; row 3 the four index channels shown in LUT colours.
    """

    def grey(samples):
        top = float(np.iinfo(samples.dtype).max)
        g = (samples.astype(np.float32) / top * 255 + 0.5).astype(np.uint8)
        return np.dstack([g, g, g])

    def fit(rgb):
        return np.array(Image.fromarray(rgb).resize((tile, tile), Image.NEAREST))

    lut_rgb = _over_grey(image.lut)
    blank = np.full((image.height, image.width, 3), 40, np.uint8)
    swatch = np.repeat(lut_rgb[None], 8, axis=0)
    tiles = [
        ("outline" if image.outline is not None else "outline (none)", grey(image.outline) if image.outline is not None else blank),
        ("region IDs", ID_COLOURS[region_id_map(image)]),
        (f"LUT ({len(image.lut)})", swatch),
        ("render", render[..., :3] if render is not None else blank),
    ]
    tiles += [(f"field {k + 1}", grey(image.region_fields[k])) for k in range(4)]
    tiles += [(f"index {k + 1}", lut_rgb[image.region_indices[k]]) for k in range(4)]
    label_h = 16
    sheet = Image.new("RGB", (4 * tile, 3 * (tile + label_h)), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    for i, (label, rgb) in enumerate(tiles):
        x, y = (i % 4) * tile, (i // 4) * (tile + label_h)
        sheet.paste(Image.fromarray(fit(rgb)), (x, y + label_h))
        draw.text((x + 4, y + 2), label, fill=(235, 235, 235))
    return np.array(sheet)


def _over_grey(lut: np.ndarray) -> np.ndarray:
    """LUT colours composited over mid grey, so transparent entries are visible."""
    a = lut[:, 3:4].astype(np.float32) / 255
    return (lut[:, :3] * a + 128 * (1 - a)).astype(np.uint8)
