"""Line-art benchmark: thick vs thin strokes, DF vs SDF vs RelSDF (paper 3.1, 3.2, 4).

For every black line-art SVG (OpenMoji, 72x72 viewBox, ``stroke-width="2"``, about
14 px at 512) a *thin* variant is derived with every stroke width scaled by 1/4 (about
3.5 px at 512, about one texel of a 128x128 field). Both variants are rasterised at 512
over white, encoded with the DF, SDF and RelSDF outline metrics (128 fields; 256 too for
the thick variant), rendered back at 512 over white at several cutoffs, and compared with
the 512 input raster:

* PSNR, SSIM and FLIP against the input;
* ``ink``: ink area of the render over the input's (ink = darkness summed over pixels);
* ``width``: mean stroke width (ink area / skeleton length) of the render over the
  input's, so a cutoff that keeps relative thickness gives thick and thin the same ratio;
* ``recall``: share of the input's line centres (skeleton pixels) that the render still
  inks, which shows lost lines.

DF stores no thickness, so its "0.5" is a fixed cutoff fitted per (flatten, variant,
field size): the one of a sweep with the best mean PSNR over the images (every
``--fit-stride``-th; the paper, too, uses a fixed DF value that approximates the 0.5 edge).

``--flatten`` picks the flatten stage(s): ``default`` (the library's pipeline as a user
gets it) and, optionally, ``binarise`` (defined here, registered in a private registry),
which cuts the input at 50 % ink; it isolates the field metrics from the flatten stage,
which up to commit 1b9addf dropped most antialiased strokes under about 4 px wide
before any field was computed. The report's "outline recall" shows whether the outline
stage found the thin lines at all.

Run::

    /work/venv/bin/python benchmarks/lines.py [--data DIR] [--limit N] [--out docs/img/lines]

Writes ``results.md``, ``comparison.png`` (flatten=default) and
``comparison_binarise.png`` to ``--out``.

``--thickness METRIC[,METRIC...]`` runs only the relative-thickness check of issue 12 (a few
minutes) and prints it: for the thin and thick variants at ``--thickness-size`` fields
(default 128), the line-centre recall and the ink of the render over the input's divided by
eq. 2's factor ``k = 2^(10 (0.5 - c))`` (1.0: every line scaled exactly as eq. 2 says; SDF and
DF keep no thickness, k = 1) at cutoffs 0.35, 0.5 and 0.65, pooled over the images::

    python benchmarks/lines.py --thickness relsdf3 --limit 12
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

SVG_NS = "http://www.w3.org/2000/svg"
XLINK_NS = "http://www.w3.org/1999/xlink"
SHAPES = {"path", "line", "circle", "ellipse", "polyline", "polygon", "rect"}
ROOT = Path(__file__).resolve().parent.parent
DEFAULT_DATA = ROOT.parent / "shared" / "data" / "openmoji" / "black"

METRICS = ("df", "sdf", "relsdf")
#: Flatten stages: the library's ("default") and this benchmark's 50 % threshold ("binarise").
FLATTENS = ("default", "binarise")
#: (variant, field size) encoded per flatten stage.
CONFIGS = {
    "default": (("thick", 128), ("thick", 256), ("thin", 128), ("thin", 256)),
    "binarise": (("thick", 128), ("thin", 128)),
}
#: Cutoffs rendered for every metric; "fit" is DF's fitted stand-in for 0.5. 0.515 is the
#: paper's "thinner" SDF cutoff (Table 2), 0.65 its RelSDF one.
CUTOFFS = {
    "df": ("0.35", "fit", "0.65"),
    "sdf": ("0.35", "0.5", "0.515", "0.65"),
    "relsdf": ("0.35", "0.5", "0.65"),
}
#: Cutoffs at which FLIP (0.37 s a call) is computed unless --flip-all.
FLIP_AT = ("fit", "0.5")
#: DF cutoffs swept to find the fixed value that best stands in for the 0.5 edge.
DF_SWEEP = tuple(round(0.55 + 0.025 * i, 3) for i in range(18))  # 0.55 .. 0.975
WHITE = (255, 255, 255, 255)


# --------------------------------------------------------------------------- SVG


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _parse_style(style: str) -> list[tuple[str, str]]:
    items = []
    for decl in style.split(";"):
        if ":" in decl:
            key, value = decl.split(":", 1)
            items.append((key.strip(), value.strip()))
    return items


_LENGTH = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*([a-zA-Z%]*)\s*$")


def _scale_length(value: str, factor: float) -> str:
    """``"2"`` -> ``"0.5"``; keeps a unit (``"2px"`` -> ``"0.5px"``); leaves ``inherit`` etc."""
    m = _LENGTH.match(value)
    if not m:
        return value
    return f"{float(m.group(1)) * factor:.10g}{m.group(2)}"


def thin_svg(text: str, factor: float = 0.25) -> str:
    """Scale every stroke width in an SVG document by ``factor``.

    Handles ``stroke-width`` attributes and ``stroke-width`` in inline ``style`` on any
    element (so widths set on a ``<g>`` and inherited are scaled once). A stroked shape
    (``stroke`` not ``none``, set on it or inherited) with no stroke width on it or an
    ancestor gets ``stroke-width = factor`` (the SVG default width is 1). Filled shapes
    are left alone: a black *fill* stays as thick as it was. ``<style>`` sheets and
    ``<use>`` references are not followed (the OpenMoji files have none).
    """
    ET.register_namespace("", SVG_NS)
    ET.register_namespace("xlink", XLINK_NS)
    root = ET.fromstring(text)

    def walk(elem, stroked: bool, has_width: bool):
        own_stroke = elem.get("stroke")
        own_width = elem.get("stroke-width") is not None
        if own_width:
            elem.set("stroke-width", _scale_length(elem.get("stroke-width"), factor))
        style = elem.get("style")
        if style is not None:
            items = _parse_style(style)
            new = []
            for key, value in items:
                if key == "stroke-width":
                    value = _scale_length(value, factor)
                    own_width = True
                elif key == "stroke":
                    own_stroke = value
                new.append(f"{key}:{value}")
            elem.set("style", ";".join(new))
        if own_stroke is not None:
            stroked = own_stroke.strip().lower() not in ("none", "transparent")
        has_width = has_width or own_width
        if _local(elem.tag) in SHAPES and stroked and not has_width:
            elem.set("stroke-width", f"{factor:.10g}")
        for child in elem:
            walk(child, stroked, has_width)

    walk(root, False, False)
    return ET.tostring(root, encoding="unicode")


def filled_shapes(text: str) -> int:
    """Number of closed shapes painted with a fill (not ``fill="none"``); such ink does not thin."""
    root = ET.fromstring(text)
    count = 0

    def walk(elem, fill: str):
        nonlocal count
        fill = elem.get("fill", fill)
        for key, value in _parse_style(elem.get("style", "")):
            if key == "fill":
                fill = value
        if _local(elem.tag) in SHAPES - {"line", "polyline"} and fill.strip().lower() != "none":
            count += 1
        for child in elem:
            walk(child, fill)

    walk(root, "black")
    return count


# ----------------------------------------------------------------------- measures


def over_white(rgba: np.ndarray) -> np.ndarray:
    """Composite straight-alpha RGBA over white: (H, W, 3) uint8."""
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    return np.clip(rgba[..., :3].astype(np.float32) * a + 255.0 * (1.0 - a) + 0.5, 0, 255).astype(np.uint8)


def grey(rgb: np.ndarray) -> np.ndarray:
    return rgb.astype(np.float32).mean(axis=2)


def skeleton(mask: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.ximgproc.thinning(mask.astype(np.uint8) * 255, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN) > 0


def skeleton_length(sk: np.ndarray) -> float:
    """Chain length of a one-pixel skeleton: 1 per 4-neighbour pair, sqrt 2 per bare diagonal."""
    h = np.count_nonzero(sk[:, :-1] & sk[:, 1:])
    v = np.count_nonzero(sk[:-1, :] & sk[1:, :])
    a, b, c, d = sk[:-1, :-1], sk[:-1, 1:], sk[1:, :-1], sk[1:, 1:]
    diag = np.count_nonzero(a & d & ~b & ~c) + np.count_nonzero(b & c & ~a & ~d)
    # A lone pixel (a dot, or a fragment of a broken line) counts as length 1.
    padded = np.pad(sk, 1)
    neighbours = sum(np.roll(np.roll(padded, dy, 0), dx, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1)
                     if dy or dx)[1:-1, 1:-1]
    lone = np.count_nonzero(sk & (neighbours == 0))
    return float(h + v + math.sqrt(2.0) * diag + lone)


def line_stats(rgb: np.ndarray) -> dict:
    """Ink area (darkness summed, in pixels), dark mask, skeleton and mean stroke width."""
    g = grey(rgb)
    ink = float(((255.0 - g) / 255.0).sum())
    mask = g < 128.0
    sk = skeleton(mask) if mask.any() else mask
    length = skeleton_length(sk)
    return {"ink": ink, "mask": mask, "skeleton": sk, "length": length,
            "width": ink / length if length > 0 else float("nan")}


def compare(reference: np.ndarray, ref_stats: dict, test: np.ndarray, *, ssim_too: bool = True,
            flip_too: bool = False) -> dict:
    """Metrics of one render against the input raster (and its line statistics)."""
    from mcdf.plugins.quality_metrics import flip, psnr, ssim

    row = {"psnr": psnr(reference, test)}
    if not ssim_too:  # DF sweep: PSNR only
        return row
    st = line_stats(test)
    hits = int(np.count_nonzero(st["mask"][ref_stats["skeleton"]]))
    centres = int(np.count_nonzero(ref_stats["skeleton"]))
    row.update(
        # Raw sums, so that means over images can be taken as ratios of sums (robust when a
        # render is almost empty); the per-image ratios are kept too.
        ink_px=st["ink"], len_px=st["length"], ref_ink_px=ref_stats["ink"], ref_len_px=ref_stats["length"],
        hits=hits, centres=centres,
        ink=st["ink"] / ref_stats["ink"],
        width=st["width"] / ref_stats["width"],
        recall=hits / max(centres, 1),
        ssim=ssim(reference, test),
    )
    if flip_too:
        row["flip"] = flip(reference, test)
    return row


# ------------------------------------------------------------------------ stages


def binarise_flatten(rgba: np.ndarray, *, threshold: float = 128.0, **_):
    """Flatten black-on-white line art at the 50 % ink level: black where grey < threshold.

    The library's default flatten built its palette from *flat* pixels only (3x3
    neighbourhood within 10 levels) up to commit 1b9addf; an antialiased stroke under
    about 4 px wide has hardly any, so most of it joined the white background and never
    reached the outline stage. This stage keeps every stroke at its half-coverage edge
    whatever the flatten does, which isolates the behaviour of the field metrics. Only
    meant for opaque black-on-white line art.
    """
    from mcdf.stages import FlatImage

    labels = (grey(over_white(rgba)) < threshold).astype(np.int32)
    palette = np.array([[255, 255, 255, 255], [0, 0, 0, 255]], np.uint8)
    return FlatImage(labels=labels, palette=palette)


_REGISTRY = None


def registry():
    """The installed stages plus this benchmark's ``binarise`` flatten (built once per process)."""
    global _REGISTRY
    if _REGISTRY is None:
        from mcdf.pluginmanager import build_registry, make_plugin_manager

        _REGISTRY = build_registry(make_plugin_manager())
        _REGISTRY.register_from("benchmarks/lines.py")(
            "flatten", "binarise", binarise_flatten, description="Black where grey < 128 (line art only)")
    return _REGISTRY


# ------------------------------------------------------------------------ workers


def _init_worker():
    from mcdf.threads import pin_threads

    pin_threads(1)


def load_variant(svg_path: Path, variant: str, tmpdir: Path) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise one variant at 512 over white: (opaque RGBA encoder input, RGB reference)."""
    import mcdf

    path = svg_path
    if variant == "thin":
        path = Path(tmpdir) / svg_path.name
        if not path.exists():
            path.write_text(thin_svg(svg_path.read_text(encoding="utf-8")), encoding="utf-8")
    rgb = over_white(mcdf.load_image(path, input_size=512))
    rgba = np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)])
    return rgba, rgb


def encode(rgba: np.ndarray, size: int, metric: str, flatten: str):
    import mcdf

    return mcdf.encode(rgba, size=size, outline_metric=metric, flatten=flatten, registry=registry())


def render(img, cutoff: float) -> np.ndarray:
    import mcdf

    return mcdf.render(img, width=512, height=512, cutoff=cutoff, background=WHITE, registry=registry())[..., :3]


def sweep_df(args) -> dict:
    """Pass 1 for one (SVG, flatten): PSNR of DF renders over :data:`DF_SWEEP` per config."""
    svg_path, flatten, tmpdir = args
    out = {"file": svg_path.name, "flatten": flatten, "rows": [], "error": None}
    try:
        for variant, size in CONFIGS[flatten]:
            rgba, rgb = load_variant(svg_path, variant, tmpdir)
            img = encode(rgba, size, "df", flatten)
            for c in DF_SWEEP:
                row = compare(rgb, None, render(img, c), ssim_too=False)
                out["rows"].append({"variant": variant, "size": size, "cutoff": c, **row})
    except Exception as exc:  # noqa: BLE001 - reported per file
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out


def measure(args) -> dict:
    """Pass 2 for one (SVG, flatten): every (config, metric, cutoff) row."""
    svg_path, flatten, tmpdir, df_fit, flip_all = args
    out = {"file": svg_path.name, "flatten": flatten, "rows": [], "warnings": [], "error": None,
           "input_width": {}, "outline_recall": {}}
    try:
        out["filled"] = filled_shapes(svg_path.read_text(encoding="utf-8"))
        for variant, size in CONFIGS[flatten]:
            rgba, rgb = load_variant(svg_path, variant, tmpdir)
            ref = line_stats(rgb)
            out["input_width"][variant] = ref["width"]
            for metric in METRICS:
                img = encode(rgba, size, metric, flatten)
                out["warnings"] += [f"{flatten}/{variant}/{size}/{metric}: {w}" for w in img.info["warnings"]]
                for label in CUTOFFS[metric]:
                    c = df_fit[(flatten, variant, size)] if label == "fit" else float(label)
                    row = compare(rgb, ref, render(img, c), flip_too=flip_all or label in FLIP_AT)
                    out["rows"].append({"variant": variant, "size": size, "metric": metric,
                                        "label": label, "cutoff": c, **row})
            # Share of the input's line centres that the outline stage found at all.
            flat = registry().get("flatten", flatten)(rgba)
            mask = registry().get("outline", "dark")(flat).mask
            out["outline_recall"][variant] = float(mask[ref["skeleton"]].mean())
    except Exception as exc:  # noqa: BLE001 - reported per file
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out


#: Cutoffs of the relative-thickness check (``--thickness``).
THICKNESS_CUTOFFS = (0.35, 0.5, 0.65)


def eq2_factor(metric: str, cutoff: float) -> float:
    """Eq. 2's line-width factor ``k`` at a cutoff (b = 2, r = 10); 1 for metrics that keep no thickness."""
    return 1.0 if metric in ("sdf", "df") else 2.0 ** (10.0 * (0.5 - cutoff))


def thickness_sums(args) -> dict:
    """One (SVG, variant, metric): ink, input ink, centre hits and centres per cutoff (sums, to pool)."""
    svg_path, variant, metric, size, tmpdir = args
    rgba, rgb = load_variant(svg_path, variant, tmpdir)
    ref = line_stats(rgb)
    img = encode(rgba, size, metric, "default")
    sums = {}
    for c in THICKNESS_CUTOFFS:
        row = compare(rgb, ref, render(img, c))
        sums[c] = (row["ink_px"], row["ref_ink_px"], row["hits"], row["centres"])
    return {"file": svg_path.name, "variant": variant, "metric": metric, "sums": sums}


def thickness_report(svgs: list[Path], metrics: list[str], size: int, jobs: int) -> str:
    """The ``--thickness`` table: recall and ink / k per variant, metric and cutoff, pooled over ``svgs``."""
    with tempfile.TemporaryDirectory(prefix="mcdf-lines-") as tmp, \
            ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker) as pool:
        tmp = Path(tmp)
        for s in svgs:
            (tmp / s.name).write_text(thin_svg(s.read_text(encoding="utf-8")), encoding="utf-8")
        tasks = [(s, v, m, size, tmp) for v in ("thin", "thick") for m in metrics for s in svgs]
        results = list(pool.map(thickness_sums, tasks))
    rows = []
    for variant in ("thin", "thick"):
        for metric in metrics:
            mine = [r["sums"] for r in results if r["variant"] == variant and r["metric"] == metric]
            row = [variant, metric]
            for c in THICKNESS_CUTOFFS:
                ink, ref, hits, centres = (sum(m[c][i] for m in mine) for i in range(4))
                row += [hits / max(centres, 1), ink / ref / eq2_factor(metric, c)]
            rows.append(row + [len(mine)])
    header = ["variant", "metric"] + [f"{name} {c}" for c in THICKNESS_CUTOFFS for name in ("recall", "ink/k")]
    return md_table(header + ["n"], rows)


# ------------------------------------------------------------------------ reports


def _mean(values) -> float:
    values = [v for v in values if v is not None and v == v]  # drop missing and NaN
    return float(np.mean(values)) if values else float("nan")


def pooled(rows: list[dict]) -> dict:
    """Ink, width and recall ratios render / input pooled over images (ratios of sums)."""
    if not rows:
        return {"ink": float("nan"), "width": float("nan"), "recall": float("nan")}
    ink = sum(r["ink_px"] for r in rows)
    length = sum(r["len_px"] for r in rows)
    ref_ink = sum(r["ref_ink_px"] for r in rows)
    ref_len = sum(r["ref_len_px"] for r in rows)
    width = (ink / length) / (ref_ink / ref_len) if length > 0 and ref_len > 0 else float("nan")
    return {"ink": ink / ref_ink, "width": width,
            "recall": sum(r["hits"] for r in rows) / max(sum(r["centres"] for r in rows), 1)}


def md_table(header: list[str], rows: list[list]) -> str:
    def cell(v):
        if isinstance(v, float):
            return "–" if v != v else f"{v:.3f}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def fit_df(sweep: list[dict]) -> dict:
    """Per (flatten, variant, size): the swept DF cutoff with the best mean PSNR."""
    fit = {}
    for flatten in FLATTENS:
        for variant, size in CONFIGS[flatten]:
            scores = {c: _mean(row["psnr"] for r in sweep if r["flatten"] == flatten for row in r["rows"]
                               if row["variant"] == variant and row["size"] == size and row["cutoff"] == c)
                      for c in DF_SWEEP}
            scores = {c: v for c, v in scores.items() if v == v}
            if scores:
                fit[(flatten, variant, size)] = max(scores, key=lambda c: scores[c])
    return fit


def summarise(results: list[dict], sweep: list[dict], df_fit: dict, flattens) -> str:
    """The Markdown report of both passes."""
    parts = []
    ok = [r for r in results if not r["error"]]

    # Inputs and outline extraction.
    rows = []
    for flatten in flattens:
        for variant in ("thick", "thin"):
            if not any(v == variant for v, _ in CONFIGS[flatten]):
                continue
            rs = [r for r in ok if r["flatten"] == flatten and variant in r["input_width"]]
            rows.append([flatten, variant, _mean(r["input_width"][variant] for r in rs),
                         _mean(r["outline_recall"][variant] for r in rs), len(rs)])
    parts.append("## Inputs and outline extraction\n\n"
                 "input width: mean stroke width of the 512 input raster (ink area / skeleton length, px). "
                 "outline recall: share of the input's line-centre pixels inside the outline mask the encoder "
                 "found (before any field is computed).\n\n"
                 + md_table(["flatten", "variant", "input width px", "outline recall", "n"], rows))

    # DF sweep.
    acc = defaultdict(list)
    for r in sweep:
        for row in r["rows"]:
            acc[(r["flatten"], row["variant"], row["size"], row["cutoff"])].append(row["psnr"])
    header = ["DF cutoff"] + [f"{f} {v} {s}" for f in flattens for v, s in CONFIGS[f]]
    rows = []
    for c in DF_SWEEP:
        row = [f"{c:.3f}"]
        for f in flattens:
            for v, s in CONFIGS[f]:
                m = _mean(acc[(f, v, s, c)])
                row.append(f"**{m:.3f}**" if df_fit.get((f, v, s)) == c else m)
        rows.append(row)
    parts.append("## DF cutoff fit: mean PSNR per swept DF cutoff (best in bold, used as DF's 0.5)\n\n"
                 + md_table(header, rows))

    # Main tables.
    acc = defaultdict(list)
    for r in ok:
        for row in r["rows"]:
            acc[(r["flatten"], row["variant"], row["size"], row["metric"], row["label"])].append(row)
    for flatten in flattens:
        rows = []
        for variant, size in CONFIGS[flatten]:
            for metric in METRICS:
                for label in CUTOFFS[metric]:
                    vals = acc[(flatten, variant, size, metric, label)]
                    m = {k: _mean(v.get(k) for v in vals) for k in ("psnr", "ssim", "flip")} | pooled(vals)
                    shown = f"{df_fit[(flatten, variant, size)]:.3f} (fit)" if label == "fit" else label
                    rows.append([variant, size, metric, shown, m["psnr"], m["ssim"], m["flip"],
                                 m["ink"], m["width"], m["recall"], len(vals)])
        parts.append(
            f"## Means per (variant, field size, metric, cutoff), flatten = {flatten}\n\n"
            "PSNR, SSIM, FLIP: means over images. ink, width, recall: render / input pooled over images "
            "(ink = darkness summed over pixels; mean stroke width = ink / skeleton length; recall = share of "
            "the input's line-centre pixels the render still inks, grey < 128). "
            "FLIP (lower is better) only at the 0.5 / DF-fit cutoff unless --flip-all.\n\n"
            + md_table(["variant", "field", "metric", "cutoff", "PSNR", "SSIM", "FLIP", "ink", "width", "recall", "n"],
                       rows))

    # Relative thickness at 128: thick vs thin side by side.
    def thickness_table(flatten: str, files: set | None) -> str:
        acc = defaultdict(list)
        for r in ok:
            if r["flatten"] != flatten or (files is not None and r["file"] not in files):
                continue
            for row in r["rows"]:
                if row["size"] == 128:
                    acc[(row["variant"], row["metric"], row["label"])].append(row)
        rows = []
        for metric in METRICS:
            for label in CUTOFFS[metric]:
                pt, pn = pooled(acc[("thick", metric, label)]), pooled(acc[("thin", metric, label)])
                wt, wn = pt["width"], pn["width"]
                rows.append([metric, label, wt, wn, wn / wt if wt else float("nan"),
                             pt["ink"], pn["ink"], pt["recall"], pn["recall"], len(acc[("thin", metric, label)])])
        return md_table(["metric", "cutoff", "width thick", "width thin", "thin/thick",
                         "ink thick", "ink thin", "recall thick", "recall thin", "n"], rows)

    stroke_only = {r["file"] for r in ok if r.get("filled") == 0}
    for flatten in flattens:
        parts.append(f"## Relative thickness, 128 fields, flatten = {flatten}, all images\n\n"
                     "width = mean stroke width render / input (thin/thick = 1: every line scaled by the same "
                     "factor; the width of surviving line pieces only, so read it with recall); ink = ink area "
                     "render / input; recall as above; all pooled over images.\n\n"
                     + thickness_table(flatten, None))
        parts.append(f"## Relative thickness, 128 fields, flatten = {flatten}, stroke-only images "
                     f"({len(stroke_only)} with no filled shapes, so every line of the thin variant is thin)\n\n"
                     + thickness_table(flatten, stroke_only))
    return "\n\n".join(parts)


# ------------------------------------------------------------------------ picture


def comparison_picture(svgs: list[Path], tmpdir: Path, df_fit: dict, flatten: str, out: Path,
                       tile: int = 512) -> None:
    """input | DF | SDF | RelSDF for a few thin-variant emoji at 128 fields, rows at 0.5 and 0.65."""
    from PIL import Image, ImageDraw, ImageFont

    try:  # Pillow's default font, at a size readable when the sheet is shown scaled down
        font = ImageFont.load_default(size=22)
    except TypeError:  # Pillow < 10.1: the fixed-size bitmap default
        font = ImageFont.load_default()
    label_h = 30
    rows = []
    for svg in svgs:
        rgba, rgb = load_variant(svg, "thin", tmpdir)
        imgs = {m: encode(rgba, 128, m, flatten) for m in METRICS}
        for cut in (0.5, 0.65):
            tiles = [(rgb, f"{svg.stem} thin, input (flatten={flatten})")]
            for m in METRICS:
                c = df_fit[(flatten, "thin", 128)] if (m == "df" and cut == 0.5) else cut
                name = {"df": "DF", "sdf": "SDF", "relsdf": "RelSDF"}[m]
                fit = " (DF fit)" if (m == "df" and cut == 0.5) else ""
                tiles.append((render(imgs[m], c), f"{name} 128x128, cutoff {c:.3f}{fit}"))
            rows.append(tiles)
    cols = len(rows[0])
    sheet = Image.new("RGB", (cols * tile, len(rows) * (tile + label_h)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for i, tiles in enumerate(rows):
        for j, (pix, text) in enumerate(tiles):
            x, y = j * tile, i * (tile + label_h)
            im = Image.fromarray(pix)
            if im.width != tile:
                im = im.resize((tile, tile), Image.LANCZOS)
            sheet.paste(im, (x, y + label_h))
            draw.text((x + 6, y + 3), text, fill=(200, 0, 0), font=font)
            draw.rectangle([x, y + label_h, x + tile - 1, y + label_h + tile - 1], outline=(160, 160, 160))
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, optimize=True)


# ---------------------------------------------------------------------------- main


def library_fingerprint() -> str:
    """Short hash of the installed mcdf sources (others may edit them while this runs)."""
    import hashlib

    import mcdf
    import mcdf.formats
    import mcdf.plugins

    digest = hashlib.sha256()
    for package in (mcdf, mcdf.plugins, mcdf.formats):
        for path in sorted(Path(package.__file__).parent.glob("*.py")):
            digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:12]



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder of black line-art SVGs")
    ap.add_argument("--limit", type=int, default=None, help="use only the first N SVGs (sorted)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs/img/lines", help="folder for results.md and pictures")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    ap.add_argument("--flatten", nargs="+", choices=FLATTENS, default=["default"],
                    help="flatten stages to run (default: default; 'default binarise' runs both, twice as long)")
    ap.add_argument("--fit-stride", type=int, default=2,
                    help="fit DF's cutoff on every N-th SVG only (default 2; 1 = all)")
    ap.add_argument("--flip-all", action="store_true", help="FLIP at every cutoff (slow), not only at 0.5 / DF fit")
    ap.add_argument("--picture", nargs="*", default=["1F335", "1F604", "1F6DE"],
                    help="stems of the SVGs shown in the comparison pictures")
    ap.add_argument("--thickness", metavar="METRICS", default=None,
                    help="only the relative-thickness check (issue 12) for these comma-separated outline metrics")
    ap.add_argument("--thickness-size", type=int, default=128, help="field size of --thickness (default 128)")
    args = ap.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv

    svgs = sorted(args.data.glob("*.svg"))[: args.limit]
    if not svgs:
        print(f"no SVGs in {args.data}", file=sys.stderr)
        return 1
    if args.thickness is not None:
        from mcdf.options import ENCODE_OUTLINE_METRICS

        metrics = [m.strip() for m in args.thickness.split(",") if m.strip()]
        bad = [m for m in metrics if m not in ENCODE_OUTLINE_METRICS]
        if bad or not metrics:
            print(f"--thickness: unknown outline metric(s) {', '.join(bad) or '(none)'}; "
                  f"choose from {', '.join(ENCODE_OUTLINE_METRICS)}", file=sys.stderr)
            return 2
        t0 = time.perf_counter()
        table = thickness_report(svgs, metrics, args.thickness_size, args.jobs)
        print(f"`python {' '.join(['benchmarks/lines.py'] + list(argv))}`: {len(svgs)} SVGs from `{args.data}`, "
              f"{args.thickness_size} fields, renders at 512 over white; mcdf sources {library_fingerprint()}; "
              f"{time.perf_counter() - t0:.0f} s\n\nrecall: share of the input's line centres inked; ink/k: ink of "
              "the render over the input's, over eq. 2's k (1.0 exact; the thin variant is every stroke x 0.25)\n")
        print(table)
        return 0
    flattens = [f for f in FLATTENS if f in args.flatten]
    fingerprint = library_fingerprint()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mcdf-lines-") as tmp, \
            ProcessPoolExecutor(max_workers=args.jobs, initializer=_init_worker) as pool:
        tmp = Path(tmp)
        for s in svgs:  # thin variants, written once before the workers read them
            (tmp / s.name).write_text(thin_svg(s.read_text(encoding="utf-8")), encoding="utf-8")
        jobs = [(s, f) for f in flattens for s in svgs]
        fit_svgs = svgs[:: max(1, args.fit_stride)]
        sweep = list(pool.map(sweep_df, [(s, f, tmp) for f in flattens for s in fit_svgs]))
        df_fit = fit_df(sweep)
        t1 = time.perf_counter()
        results = list(pool.map(measure, [(s, f, tmp, df_fit, args.flip_all) for s, f in jobs]))
        t2 = time.perf_counter()
        by_stem = {s.stem: s for s in svgs}
        chosen = [by_stem[s] for s in args.picture if s in by_stem] or svgs[:3]
        pictures = []
        for f in flattens:
            if ("thin" in [v for v, _ in CONFIGS[f]]) and (f, "thin", 128) in df_fit:
                name = "comparison.png" if f == "default" else f"comparison_{f}.png"
                comparison_picture(chosen, tmp, df_fit, f, args.out / name)
                pictures.append((f, name))
    t3 = time.perf_counter()

    report = summarise(results, sweep, df_fit, flattens)
    errors = [f"{r['flatten']} {r['file']}: {r['error']}" for r in sweep + results if r["error"]]
    warnings = [f"{r['file']}: {w}" for r in results for w in r.get("warnings", [])]
    filled = {r["file"]: r["filled"] for r in results if r.get("filled") and r["flatten"] == flattens[0]}
    changed = library_fingerprint() != fingerprint
    notes = [
        f"mcdf sources fingerprint {fingerprint}"
        + (" -- CHANGED during the run: the numbers may mix library versions; run again." if changed
           else " (unchanged during the run)."),
        f"{len(svgs)} SVGs from `{args.data}`; flatten stages: {', '.join(flattens)}; {args.jobs} worker processes; "
        f"wall time {t3 - t0:.1f} s (DF sweep {t1 - t0:.1f} s, measures {t2 - t1:.1f} s, pictures {t3 - t2:.1f} s).",
        "Thin variant: every stroke width x 0.25 (`thin_svg`). Inputs rasterised at 512 and composited over white; "
        "renders at 512 over white.",
        f"DF fitted cutoffs (best mean PSNR of the sweep over {len(fit_svgs)} SVGs, every {max(1, args.fit_stride)}"
        "-th; DF's stand-in for 0.5): "
        + ", ".join(f"{f} {v} {s}: {c:.3f}" for (f, v, s), c in df_fit.items()) + ".",
        f"Files with filled black shapes (not thinned in the thin variant): {len(filled)}"
        + (f" ({', '.join(f'{k[:-4]}: {v}' for k, v in sorted(filled.items()))})" if filled else "") + ".",
        f"Errors: {len(errors)}" + ("".join(f"\n- {e}" for e in errors) if errors else "") + ".",
        f"Encoder warnings: {len(warnings)}" + ("".join(f"\n- {w}" for w in warnings[:20]) if warnings else "") + ".",
    ]
    text = ("# Line-art benchmark: thick vs thin strokes, DF / SDF / RelSDF\n\n"
            "`python " + " ".join(["benchmarks/lines.py"] + list(argv)) + "`\n\n"
            + "\n\n".join(notes) + "\n\n" + report + "\n\n"
            + "\n\n".join(f"![thin variant, flatten={f}]({name})" for f, name in pictures) + "\n")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.md").write_text(text, encoding="utf-8")
    print(text)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
