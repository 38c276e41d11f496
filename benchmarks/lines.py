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

DF stores no thickness, so its "0.5" is a fixed cutoff fitted per (variant, field size):
the one of a sweep with the best mean PSNR over all images (the paper, too, uses a fixed
DF value that approximates the 0.5 edge).

Run::

    /work/venv/bin/python benchmarks/lines.py [--data DIR] [--limit N] [--out docs/img/lines]

Writes ``results.md`` and ``comparison.png`` to ``--out``.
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
DEFAULT_DATA = Path("/work/shared/data/openmoji/black")

METRICS = ("df", "sdf", "relsdf")
CONFIGS = (("thick", 128), ("thick", 256), ("thin", 128))  # (variant, field size)
#: Cutoffs rendered for every metric; "fit" is DF's fitted stand-in for 0.5.
CUTOFFS = {
    "df": ("0.35", "fit", "0.65", "0.75"),
    "sdf": ("0.35", "0.5", "0.515", "0.65"),
    "relsdf": ("0.35", "0.5", "0.65"),
}
#: DF cutoffs swept to find the fixed value that best stands in for the 0.5 edge.
DF_SWEEP = tuple(round(0.5 + 0.025 * i, 3) for i in range(20))  # 0.5 .. 0.975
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
    return float(h + v + math.sqrt(2.0) * diag)


def line_stats(rgb: np.ndarray) -> dict:
    """Ink area (darkness summed, in pixels), dark mask, skeleton and mean stroke width."""
    g = grey(rgb)
    ink = float(((255.0 - g) / 255.0).sum())
    mask = g < 128.0
    sk = skeleton(mask) if mask.any() else mask
    length = skeleton_length(sk)
    return {"ink": ink, "mask": mask, "skeleton": sk, "width": ink / length if length > 0 else float("nan")}


def compare(reference: np.ndarray, ref_stats: dict, test: np.ndarray, *, full: bool = True) -> dict:
    from mcdf.plugins.quality_metrics import flip, psnr, ssim

    st = line_stats(test)
    row = {
        "psnr": psnr(reference, test),
        "ink": st["ink"] / ref_stats["ink"],
        "width": st["width"] / ref_stats["width"],
        "recall": float(st["mask"][ref_stats["skeleton"]].mean()),
    }
    if full:
        row["ssim"] = ssim(reference, test)
        row["flip"] = flip(reference, test)
    return row


# ------------------------------------------------------------------------ workers


def _init_worker():
    import cv2

    cv2.setNumThreads(1)


def load_variant(svg_path: Path, variant: str, tmpdir: Path) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise one variant at 512: (RGBA over white as the encoder input, RGB reference)."""
    import mcdf

    path = svg_path
    if variant == "thin":
        path = tmpdir / svg_path.name
        path.write_text(thin_svg(svg_path.read_text(encoding="utf-8")), encoding="utf-8")
    rgb = over_white(mcdf.load_image(path, target_size=512))
    rgba = np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)])
    return rgba, rgb


def _render(img, cutoff: float) -> np.ndarray:
    import mcdf

    return mcdf.render(img, width=512, height=512, cutoff=cutoff, background=WHITE)[..., :3]


def sweep_df(args) -> dict:
    """Pass 1 for one SVG: PSNR / ink of DF renders over :data:`DF_SWEEP` per config."""
    svg_path, tmpdir = args
    import mcdf

    out = {"file": svg_path.name, "rows": [], "error": None}
    try:
        for variant, size in CONFIGS:
            rgba, rgb = load_variant(svg_path, variant, Path(tmpdir))
            ref = line_stats(rgb)
            img = mcdf.encode(rgba, size=size, outline_metric="df")
            for c in DF_SWEEP:
                row = compare(rgb, ref, _render(img, c), full=False)
                out["rows"].append({"variant": variant, "size": size, "cutoff": c, **row})
    except Exception as exc:  # noqa: BLE001 - reported per file
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out


def measure(args) -> dict:
    """Pass 2 for one SVG: every (config, metric, cutoff) row."""
    svg_path, tmpdir, df_fit = args
    import mcdf

    out = {"file": svg_path.name, "rows": [], "warnings": [], "error": None}
    try:
        text = svg_path.read_text(encoding="utf-8")
        out["filled"] = filled_shapes(text)
        for variant, size in CONFIGS:
            rgba, rgb = load_variant(svg_path, variant, Path(tmpdir))
            ref = line_stats(rgb)
            out.setdefault("input_width", {})[variant] = ref["width"]
            for metric in METRICS:
                img = mcdf.encode(rgba, size=size, outline_metric=metric)
                out["warnings"] += [f"{variant}/{size}/{metric}: {w}" for w in img.info["warnings"]]
                for label in CUTOFFS[metric]:
                    c = df_fit[(variant, size)] if label == "fit" else float(label)
                    row = compare(rgb, ref, _render(img, c))
                    out["rows"].append({"variant": variant, "size": size, "metric": metric,
                                        "label": label, "cutoff": c, **row})
    except Exception as exc:  # noqa: BLE001 - reported per file
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out


# ------------------------------------------------------------------------ reports


def _mean(values) -> float:
    values = [v for v in values if v == v]  # drop NaN
    return float(np.mean(values)) if values else float("nan")


def md_table(header: list[str], rows: list[list]) -> str:
    def cell(v):
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def summarise(results: list[dict], sweep: list[dict], df_fit: dict) -> tuple[str, dict]:
    """Markdown report; also returns the main means keyed by (variant, size, metric, label)."""
    parts = []

    # DF sweep.
    acc = defaultdict(list)
    for r in sweep:
        for row in r["rows"]:
            acc[(row["variant"], row["size"], row["cutoff"])].append(row)
    rows = []
    for variant, size in CONFIGS:
        for c in DF_SWEEP:
            vals = acc[(variant, size, c)]
            mark = " *" if df_fit[(variant, size)] == c else ""
            rows.append([f"{variant}", size, f"{c:.3f}{mark}", _mean(v["psnr"] for v in vals),
                         _mean(v["ink"] for v in vals), _mean(v["width"] for v in vals)])
    parts.append("## DF cutoff fit (best mean PSNR = *)\n\n" + md_table(
        ["variant", "field", "DF cutoff", "PSNR", "ink", "width"], rows))

    # Main table.
    acc = defaultdict(list)
    for r in results:
        for row in r["rows"]:
            acc[(row["variant"], row["size"], row["metric"], row["label"])].append(row)
    means = {}
    rows = []
    for variant, size in CONFIGS:
        for metric in METRICS:
            for label in CUTOFFS[metric]:
                vals = acc[(variant, size, metric, label)]
                m = {k: _mean(v[k] for v in vals) for k in ("psnr", "ssim", "flip", "ink", "width", "recall")}
                means[(variant, size, metric, label)] = m
                shown = f"{df_fit[(variant, size)]:.3f} (fit)" if label == "fit" else label
                rows.append([variant, size, metric, shown, m["psnr"], m["ssim"], m["flip"],
                             m["ink"], m["width"], m["recall"], len(vals)])
    parts.append(
        "## Means per (variant, field size, metric, cutoff)\n\n"
        "ink, width: render / input (ink area; mean stroke width = ink area / skeleton length). "
        "recall: share of input line-centre pixels the render still inks. FLIP: lower is better.\n\n"
        + md_table(["variant", "field", "metric", "cutoff", "PSNR", "SSIM", "FLIP", "ink", "width", "recall", "n"],
                   rows))

    # Relative thickness at 128: thick vs thin side by side.
    def thickness_table(files: set | None) -> str:
        acc = defaultdict(list)
        for r in results:
            if files is not None and r["file"] not in files:
                continue
            for row in r["rows"]:
                if row["size"] == 128:
                    acc[(row["variant"], row["metric"], row["label"])].append(row)
        rows = []
        for metric in METRICS:
            for label in CUTOFFS[metric]:
                thick = acc[("thick", metric, label)]
                thin = acc[("thin", metric, label)]
                wt, wn = _mean(v["width"] for v in thick), _mean(v["width"] for v in thin)
                shown = "fit" if label == "fit" else label
                rows.append([metric, shown, wt, wn, wn / wt if wt else float("nan"),
                             _mean(v["ink"] for v in thick), _mean(v["ink"] for v in thin),
                             _mean(v["recall"] for v in thick), _mean(v["recall"] for v in thin)])
        return md_table(["metric", "cutoff", "width thick", "width thin", "thin/thick",
                         "ink thick", "ink thin", "recall thick", "recall thin"], rows)

    parts.append("## Relative thickness, 128 fields, all images\n\n"
                 "width = mean stroke width render / input; equal thick and thin ratios (thin/thick = 1) "
                 "mean every line is scaled by the same factor.\n\n" + thickness_table(None))
    stroke_only = {r["file"] for r in results if r.get("filled") == 0 and not r["error"]}
    parts.append(f"## Relative thickness, 128 fields, stroke-only images ({len(stroke_only)}: no filled shapes, "
                 "so every line of the thin variant is thin)\n\n" + thickness_table(stroke_only))

    widths = {v: _mean(r.get("input_width", {}).get(v, float("nan")) for r in results) for v in ("thick", "thin")}
    parts.insert(0, f"Input mean stroke width at 512 px (ink area / skeleton length): "
                    f"thick {widths['thick']:.2f} px, thin {widths['thin']:.2f} px.")
    return "\n\n".join(parts), means


# ------------------------------------------------------------------------ picture


def comparison_picture(svgs: list[Path], tmpdir: Path, df_fit: dict, out: Path, tile: int = 512) -> None:
    """input | DF | SDF | RelSDF for a few thin-variant emoji at 128 fields, rows at 0.5 and 0.65."""
    import mcdf
    from PIL import Image, ImageDraw

    label_h = 14
    rows = []
    for svg in svgs:
        rgba, rgb = load_variant(svg, "thin", tmpdir)
        imgs = {m: mcdf.encode(rgba, size=128, outline_metric=m) for m in METRICS}
        for cut in (0.5, 0.65):
            tiles = [(rgb, f"{svg.stem} thin input 512")]
            for m in METRICS:
                c = df_fit[("thin", 128)] if (m == "df" and cut == 0.5) else cut
                tiles.append((_render(imgs[m], c), f"{m.upper() if m != 'relsdf' else 'RelSDF'} 128 cutoff {c:.3f}"))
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
            draw.text((x + 4, y + 1), text, fill=(200, 0, 0))
            draw.rectangle([x, y + label_h, x + tile - 1, y + label_h + tile - 1], outline=(180, 180, 180))
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out)


# ---------------------------------------------------------------------------- main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder of black line-art SVGs")
    ap.add_argument("--limit", type=int, default=None, help="use only the first N SVGs (sorted)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs/img/lines", help="folder for results.md and comparison.png")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    ap.add_argument("--picture", nargs="*", default=["1F335", "1F604", "1F6DE"],
                    help="stems of the SVGs shown in comparison.png")
    args = ap.parse_args(argv)

    svgs = sorted(args.data.glob("*.svg"))[: args.limit]
    if not svgs:
        print(f"no SVGs in {args.data}", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mcdf-lines-") as tmp, \
            ProcessPoolExecutor(max_workers=args.jobs, initializer=_init_worker) as pool:
        sweep = list(pool.map(sweep_df, [(s, tmp) for s in svgs]))
        df_fit = {}
        for variant, size in CONFIGS:
            scores = {c: _mean(row["psnr"] for r in sweep for row in r["rows"]
                               if row["variant"] == variant and row["size"] == size and row["cutoff"] == c)
                      for c in DF_SWEEP}
            df_fit[(variant, size)] = max(scores, key=lambda c: scores[c])
        t1 = time.perf_counter()
        results = list(pool.map(measure, [(s, tmp, df_fit) for s in svgs]))
        t2 = time.perf_counter()
        by_stem = {s.stem: s for s in svgs}
        chosen = [by_stem[s] for s in args.picture if s in by_stem] or svgs[:3]
        comparison_picture(chosen, Path(tmp), df_fit, args.out / "comparison.png")
    t3 = time.perf_counter()

    report, _ = summarise(results, sweep, df_fit)
    errors = [f"{r['file']}: {r['error']}" for r in sweep + results if r["error"]]
    warnings = [f"{r['file']}: {w}" for r in results for w in r.get("warnings", [])]
    filled = {r["file"]: r["filled"] for r in results if r.get("filled")}
    notes = [
        f"{len(svgs)} SVGs from `{args.data}`, {args.jobs} worker processes; "
        f"wall time {t3 - t0:.1f} s (DF sweep {t1 - t0:.1f} s, measures {t2 - t1:.1f} s, picture {t3 - t2:.1f} s).",
        "DF fitted cutoffs: " + ", ".join(f"{v} {s}: {df_fit[(v, s)]:.3f}" for v, s in CONFIGS) + ".",
        f"Files with filled shapes (kept thick in the thin variant): {len(filled)} "
        + (f"({', '.join(f'{k} {v}' for k, v in sorted(filled.items()))})" if filled else "") + ".",
        f"Errors: {len(errors)}" + ("".join(f"\n- {e}" for e in errors) if errors else "") + ".",
        f"Encoder warnings: {len(warnings)}" + ("".join(f"\n- {w}" for w in warnings[:20]) if warnings else "") + ".",
    ]
    text = ("# Line-art benchmark: thick vs thin strokes\n\n"
            "`" + " ".join(["benchmarks/lines.py"] + (argv if argv is not None else sys.argv[1:])) + "`\n\n"
            + "\n\n".join(notes) + "\n\n" + report + "\n\n![comparison](comparison.png)\n")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.md").write_text(text, encoding="utf-8")
    print(text)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
