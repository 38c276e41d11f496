"""Artefact benchmark (issue 13 item 3): what a player sees, over black and over white, at 2x-16x.

Protocol (../shared/data/README.md): each colour SVG rasterised at 512 is the input, encoded
at 256; renders at Z x the fields (Z = 2, 4: the whole image; 8, 16: detail windows) are
composited over black and over white and compared with the SVG rasterised at that size
(windows: the SVG's viewBox cut to the window, rendered at the window's size, so the truth
costs what the window does). Per image, zoom and background:

- specks per megapixel: pixels farther than 3 px from every true edge (an edge pixel: one
  whose premultiplied RGBA differs by more than 4 levels from a 4-neighbour's in the truth),
  off by more than 24 levels in some channel, per million pixels rendered;
- edge band: mean absolute error (levels, RGB) over pixels within 3 px of a true edge;
- PSNR, SSIM, FLIP of the whole render or window (plugins/quality_metrics.py; FLIP, seconds a
  megapixel, on the first --flip-images images only);
- specks, edge band and PSNR of the 512 input raster magnified bilinearly (the baseline a
  user has; at 2x it is the truth itself).

Printed: the median and the worst image per zoom and background, mcdf and raster.

    python benchmarks/artefacts.py [--data DIR]... [--limit N] [--images 1F409,...] [--zooms 2,4,8,16]
                                  [--jobs 2] [--per-image] [--json OUT.json] [--crops DIR]
                                  [--flip-images 12] [--bits 8|16] [--from-json OUT.json]
                                  [--input-supersample N] [--truth-supersample N]

Defaults: examples/openmoji and ../shared/data/openmoji/color (an image in both is run once).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from mcdf.threads import pin_threads

ROOT = Path(__file__).resolve().parent.parent
BACKGROUNDS = {"black": (0, 0, 0), "white": (255, 255, 255)}
FIELD_SIZE, INPUT_SIZE = 256, 512
SPECK_LEVELS, EDGE_LEVELS, BAND_PX = 24, 4, 3
WINDOW, WINDOWS = 512, 3  # at 8x and 16x: this many windows of this side, the most detailed


def composite(rgba: np.ndarray, bg) -> np.ndarray:
    a = rgba[..., 3:4].astype(np.float32) / 255
    return (rgba[..., :3].astype(np.float32) * a + np.float32(bg) * (1 - a) + 0.5).astype(np.uint8)


def edge_distance(truth: np.ndarray) -> np.ndarray:
    """Distance (px) of every pixel to the nearest true edge pixel of an RGBA truth."""
    a = truth[..., 3:4].astype(np.int32)
    pm = (truth.astype(np.int32) * np.concatenate([a, a, a, np.full_like(a, 255)], axis=2) + 127) // 255
    edge = np.zeros(truth.shape[:2], bool)
    dx = np.abs(np.diff(pm, axis=1)).max(axis=2) > EDGE_LEVELS
    dy = np.abs(np.diff(pm, axis=0)).max(axis=2) > EDGE_LEVELS
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:] |= dy
    edge[:-1] |= dy
    return cv2.distanceTransform((~edge).view(np.uint8), cv2.DIST_L2, 5)


def svg_window(svg: Path, size: int, box, supersample: int | None = None) -> np.ndarray:
    """The SVG rasterised at ``size`` (longest side), pixels ``box = (x, y, side)`` (the viewBox cut down)."""
    import re

    from mcdf.plugins.sources import load_svg

    data = svg.read_bytes()
    m = re.search(rb'viewBox="([^"]+)"', data)
    vx, vy, vw, vh = (float(v) for v in m.group(1).replace(b",", b" ").split())
    x, y, side = box
    unit = max(vw, vh) / size
    cut = "%.12g %.12g %.12g %.12g" % (vx + x * unit, vy + y * unit, side * unit, side * unit)
    data = data[: m.start(1)] + cut.encode() + data[m.end(1):]
    return load_svg(svg, target_size=side, data=data, supersample=supersample)


def raster_window(source_rgb: np.ndarray, size: int, box) -> np.ndarray:
    """The input raster magnified bilinearly to ``size`` (pixel centres, clamp to edge), pixels ``box``."""
    x, y, side = box
    s = source_rgb.shape[0] / size
    cols = ((np.arange(x, x + side) + 0.5) * s - 0.5).astype(np.float32)
    rows = ((np.arange(y, y + side) + 0.5) * s - 0.5).astype(np.float32)
    mx, my = np.meshgrid(cols, rows)
    out = cv2.remap(source_rgb.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def scores(truth: np.ndarray, test: np.ndarray, dist: np.ndarray, window: bool = False, with_flip: bool = True,
           with_ssim: bool = True) -> dict:
    from mcdf.plugins.quality_metrics import flip, psnr, ssim

    err = np.abs(truth.astype(np.int16) - test.astype(np.int16))
    interior, band = dist > BAND_PX, dist <= BAND_PX
    if window:  # an edge just outside a window is not seen: its 3-px frame is never interior
        interior[:BAND_PX], interior[-BAND_PX:], interior[:, :BAND_PX], interior[:, -BAND_PX:] = False, False, False, False
    specks = int((err.max(axis=2)[interior] > SPECK_LEVELS).sum())
    with np.errstate(divide="ignore"):  # PSNR of identical images: inf
        row = {"specks": specks * 1e6 / dist.size, "band": float(err[band].mean()) if band.any() else 0.0,
               "psnr": psnr(truth, test)}
    if with_ssim:
        row["ssim"] = ssim(truth, test)
    if with_flip:
        row["flip"] = flip(truth, test)
    return row


def evaluate(svg: Path, zooms=(2, 4, 8, 16), crops: Path | None = None, with_flip: bool = True,
             encode_options=None, input_supersample: int | None = None,
             truth_supersample: int | None = None) -> dict:
    """One image's numbers. ``input_supersample`` / ``truth_supersample``: how many times the size the
    input / the truth is drawn before it is area-reduced (``load_svg(supersample=)``; None: its default)."""
    import mcdf
    from mcdf.evaluation.metrics import render_region
    from mcdf.evaluation.protocol import detail_windows
    from mcdf.plugins.sources import load_svg

    def drawn(size, supersample):
        if supersample is None:
            return mcdf.load_image(svg, input_size=size)
        return load_svg(svg, target_size=size, supersample=supersample)

    source = drawn(INPUT_SIZE, input_supersample)
    image = mcdf.encode(source, size=FIELD_SIZE, fit=False, **(encode_options or {}))
    row = {"image": svg.stem, "results": {}}
    reference = mcdf.load_image(svg, input_size=4 * FIELD_SIZE)  # chooses the windows at 8x and 16x
    for zoom in zooms:
        size = zoom * FIELD_SIZE
        if zoom <= 4:
            if size == reference.shape[0] and truth_supersample is None:
                truth_rgba = reference
            else:
                truth_rgba = drawn(size, truth_supersample)
            boxes, windows = [(0, 0, size)], [truth_rgba]
        else:
            ratio = size // reference.shape[0]
            boxes = [(x * ratio, y * ratio, WINDOW) for x, y, _ in
                     detail_windows(composite(reference, (255, 255, 255)), WINDOW // ratio, WINDOWS)]
            # (a window of another side than 512 or 1024 comes out of resvg at a slightly other scale)
            windows = [svg_window(svg, size, box, truth_supersample) for box in boxes]
        for bg_name, bg in BACKGROUNDS.items():
            acc: dict[str, list] = {"mcdf": [], "raster": []}
            for box, truth_rgba in zip(boxes, windows):
                x, y, side = box
                dist = edge_distance(truth_rgba)
                truth = composite(truth_rgba, bg)
                ours = render_region(image, size, size, (x, y, side, side), background=(*bg, 255))[..., :3]
                raster = raster_window(composite(source, bg), size, box)
                acc["mcdf"].append(scores(truth, ours, dist, zoom > 4, with_flip))
                acc["raster"].append(scores(truth, raster, dist, zoom > 4, False, False))  # slow: mcdf only
                if crops is not None and zoom == 8 and bg_name == "black" and box == boxes[0]:
                    crops.mkdir(parents=True, exist_ok=True)
                    cv2.imwrite(str(crops / f"{svg.stem}-8x-black.png"),
                                np.concatenate([truth, ours], axis=1)[..., ::-1])
            for method, values in acc.items():
                row["results"][f"{method} {zoom}x {bg_name}"] = {
                    k: (sum(v[k] for v in values) / len(values)) for k in values[0]}
    return row


def summarise(rows: list[dict]) -> str:
    keys = list(rows[0]["results"])
    lines = ["| zoom, background | method | specks/MP median | worst | edge band (levels) median | worst "
             "| PSNR mean (finite) | SSIM mean | FLIP mean (images) |", "|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(keys, key=lambda k: (int(k.split()[1][:-1]), k.split()[2], k.split()[0] != "mcdf")):
        method, zoom, bg = key.split()
        v = [r["results"][key] for r in rows]
        med = {k: statistics.median(x[k] for x in v) for k in ("specks", "band")}
        # PSNR: over the images that differ at all (an all-black icon over black is exact: inf)
        mean = {k: statistics.fmean([x[k] for x in v if np.isfinite(x[k])] or [float("inf")]) if k in v[0]
                else float("nan") for k in ("psnr", "ssim")}
        flips = [x["flip"] for x in v if "flip" in x]
        flip = f"{statistics.fmean(flips):.4f} ({len(flips)})" if flips else "-"
        worst_s = max(x["specks"] for x in v)
        worst_b = max(x["band"] for x in v)
        lines.append(f"| {zoom} {bg} | {method} | {med['specks']:.1f} | {worst_s:.1f} | {med['band']:.2f} | "
                     f"{worst_b:.2f} | {mean['psnr']:.2f} | {mean['ssim']:.4f} | {flip} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, action="append",
                        help="folders of SVGs (default: examples/openmoji and ../shared/data/openmoji/color)")
    parser.add_argument("--limit", type=int, default=0, help="only the first N images")
    parser.add_argument("--images", default="", help="comma-separated stems to run (default all)")
    parser.add_argument("--zooms", default="2,4,8,16")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--per-image", action="store_true")
    parser.add_argument("--json", type=Path, help="write every image's numbers here")
    parser.add_argument("--flip-images", type=int, default=12,
                        help="FLIP (slow: seconds per megapixel) on the first N images only, -1 all")
    parser.add_argument("--crops", type=Path, help="write each image's first 8x window over black (truth | mcdf)")
    parser.add_argument("--bits", type=int, default=8, choices=(8, 16), help="field sample precision to encode with")
    parser.add_argument("--from-json", type=Path, help="print the summary of an earlier --json run and stop")
    parser.add_argument("--input-supersample", type=int,
                        help="draw the 512 input at N times its size and area-reduce it (default: the loader's)")
    parser.add_argument("--truth-supersample", type=int,
                        help="the same for the truth at every zoom (default: the loader's)")
    args = parser.parse_args(argv)
    if args.from_json:
        print(summarise(json.loads(args.from_json.read_text())))
        return 0
    os.environ.setdefault("MCDF_MAX_MEMORY", str(4 << 30))  # the SVG rasterised at 1024-2048
    folders = args.data or [ROOT / "examples" / "openmoji", ROOT.parent / "shared" / "data" / "openmoji" / "color"]
    seen, svgs = set(), []
    for folder in folders:
        for svg in sorted(folder.glob("*.svg")):
            if svg.stem not in seen:
                seen.add(svg.stem)
                svgs.append(svg)
    if args.images:
        wanted = set(args.images.split(","))
        svgs = [s for s in svgs if s.stem in wanted]
    svgs = svgs[: args.limit or None]
    if not svgs:
        print("no SVG files", file=sys.stderr)
        return 2
    zooms = tuple(int(z) for z in args.zooms.split(","))
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs, initializer=pin_threads) as pool:
        flips = [args.flip_images < 0 or i < args.flip_images for i in range(len(svgs))]
        rows = list(pool.map(evaluate, svgs, [zooms] * len(svgs), [args.crops] * len(svgs), flips,
                             [{"bits": args.bits}] * len(svgs), [args.input_supersample] * len(svgs),
                             [args.truth_supersample] * len(svgs)))
    wall = time.perf_counter() - start
    if args.per_image:
        for r in rows:
            cells = "  ".join(f"{k.replace('mcdf ', '')}: {v['specks']:.0f}/{v['band']:.1f}"
                              for k, v in r["results"].items() if k.startswith("mcdf"))
            print(f"{r['image']:<8} {cells}")
    print(f"\n{len(rows)} images, fields {FIELD_SIZE} from a {INPUT_SIZE} input; zooms {zooms} "
          f"(8x, 16x: {WINDOWS} windows of {WINDOW}) ({wall:.0f} s)\n")
    print(summarise(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
