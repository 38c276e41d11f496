"""Colour quality benchmark: RelSDF + RegSDF against raster baselines, with vector ground truth.

Protocol (../shared/data/README.md): rasterise each colour SVG at 512 (the user's input),
encode at 256, render at 1024 over white, and compare with the SVG rasterised directly
at 1024 over white. Baselines: the 512 raster, and a raster of the same byte budget as
the paper's three RGBA8 256x256 textures (443x443 RGBA), both magnified bilinearly.

    python benchmarks/quality.py [--data ../shared/data/openmoji/color] [--limit N] [--jobs 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from mcdf.threads import pin_threads

ROOT = Path(__file__).resolve().parent.parent
WHITE = (255, 255, 255, 255)


def over_white(rgba: np.ndarray) -> np.ndarray:
    a = rgba[..., 3:4].astype(np.float32) / 255
    return (rgba[..., :3].astype(np.float32) * a + 255 * (1 - a) + 0.5).astype(np.uint8)


def magnify(rgb: np.ndarray, size: int) -> np.ndarray:
    """Bilinear magnification as a GPU samples a texture (pixel centres, clamp to edge)."""
    return cv2.resize(rgb.astype(np.float32), (size, size), interpolation=cv2.INTER_LINEAR).round().astype(np.uint8)


def evaluate(svg: Path, field_size: int = 256, input_size: int = 512, view: int = 1024, **encode_options) -> dict:
    import mcdf
    from mcdf.plugins.quality_metrics import flip, psnr, ssim

    truth = over_white(mcdf.load_image(svg, input_size=view))
    source = mcdf.load_image(svg, input_size=input_size)
    budget = round((3 * 4 * field_size * field_size / 4) ** 0.5)  # paper layout: 3 RGBA8 textures
    small = cv2.resize(source, (budget, budget), interpolation=cv2.INTER_AREA)
    t0 = time.perf_counter()
    image = mcdf.encode(source, size=field_size, **encode_options)
    t1 = time.perf_counter()
    ours = mcdf.render(image, width=view, background=WHITE)[..., :3]
    t2 = time.perf_counter()
    candidates = {
        "mcdf": ours,
        f"raster {input_size}": magnify(over_white(source), view),
        f"raster {budget} (equal bytes)": magnify(over_white(small), view),
    }
    row = {"image": svg.stem, "encode_s": t1 - t0, "render_s": t2 - t1, "warnings": image.info.get("warnings", [])}
    for name, test in candidates.items():
        row[name] = {"psnr": psnr(truth, test), "ssim": ssim(truth, test), "flip": flip(truth, test)}
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "openmoji" / "color")
    parser.add_argument("--limit", type=int, default=0, help="only the first N images")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--field-size", type=int, default=256)
    parser.add_argument("--per-image", action="store_true", help="print every image's numbers")
    args = parser.parse_args(argv)
    svgs = sorted(args.data.glob("*.svg"))[: args.limit or None]
    if not svgs:
        print(f"no SVG files in {args.data}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs, initializer=pin_threads) as pool:
        rows = list(pool.map(evaluate, svgs, [args.field_size] * len(svgs)))
    wall = time.perf_counter() - start

    methods = [k for k in rows[0] if isinstance(rows[0][k], dict)]
    if args.per_image:
        for row in rows:
            cells = "  ".join(f"{row[m]['psnr']:6.2f} {row[m]['ssim']:.4f} {row[m]['flip']:.4f}" for m in methods)
            print(f"{row['image']:<8} {cells}")
    print(f"\n{len(rows)} images, fields {args.field_size}, render 1024 over white, vs SVG at 1024 ({wall:.0f} s)\n")
    print("| method | PSNR (dB) ↑ | SSIM ↑ | FLIP ↓ |")
    print("|---|---|---|---|")
    for m in methods:
        mean = {k: statistics.fmean(r[m][k] for r in rows) for k in ("psnr", "ssim", "flip")}
        print(f"| {m} | {mean['psnr']:.2f} | {mean['ssim']:.4f} | {mean['flip']:.4f} |")
    wins = {k: sum((r['mcdf'][k] > r[methods[1]][k]) == (k != 'flip') for r in rows) for k in ("psnr", "ssim", "flip")}
    print(f"\nmcdf better than {methods[1]} on: PSNR {wins['psnr']}/{len(rows)}, SSIM {wins['ssim']}/{len(rows)}, "
          f"FLIP {wins['flip']}/{len(rows)} images")
    warned = [r["image"] for r in rows if r["warnings"]]
    print(f"colouring fallback used on {len(warned)} images {warned if warned else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
