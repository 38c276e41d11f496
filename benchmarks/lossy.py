"""Lossy sources: q50 JPEGs and lossy WebPs of the bundled OpenMoji against their PNGs.

Each SVG is rasterised at 512 and saved as a PNG (with alpha), a PNG and a q50 JPEG over white
(a JPEG has no alpha), and a lossy WebP (``--webp-quality``, alpha kept); each file is encoded
as ``mcdf encode`` does (``mcdf.encode_file``, 256 fields), rendered at 1024 over white and
compared with the SVG rasterised at 1024 over white. The JPEG is judged against the white
PNG, the WebP against the transparent one: colours, regions and PSNR, and the difference.

    python benchmarks/lossy.py [--data examples/openmoji] [--jpeg-quality 50] [--webp-quality 60]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
WHITE = (255, 255, 255, 255)


def over_white(rgba: np.ndarray) -> np.ndarray:
    a = rgba[..., 3:4].astype(np.float32) / 255
    return (rgba[..., :3].astype(np.float32) * a + 255 * (1 - a) + 0.5).astype(np.uint8)


def evaluate(svg: Path, folder: Path, jpeg_quality: int, webp_quality: int, **settings) -> dict:
    import mcdf
    from mcdf.plugins.quality_metrics import psnr

    truth = over_white(mcdf.load_image(svg, input_size=1024))
    rgba = mcdf.load_image(svg, input_size=512)
    white = over_white(rgba)
    files = {"png": folder / f"{svg.stem}.png", "png white": folder / f"{svg.stem}-white.png",
             "jpeg": folder / f"{svg.stem}.jpg", "webp": folder / f"{svg.stem}.webp"}
    Image.fromarray(rgba).save(files["png"])
    Image.fromarray(white).save(files["png white"])
    Image.fromarray(white).save(files["jpeg"], quality=jpeg_quality)
    Image.fromarray(rgba).save(files["webp"], quality=webp_quality, method=4)
    row = {"image": svg.stem}
    for name, path in files.items():
        t0 = time.perf_counter()
        image = mcdf.encode_file(path, **settings)
        seconds = time.perf_counter() - t0
        test = mcdf.render(image, width=1024, background=WHITE)[..., :3]
        row[name] = {"colours": len(image.lut), "regions": image.info["regions"], "psnr": psnr(truth, test),
                     "seconds": seconds, "warnings": image.info.get("warnings", [])}
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT / "examples" / "openmoji")
    parser.add_argument("--limit", type=int, default=0)
    parser.add_argument("--jpeg-quality", type=int, default=50)
    parser.add_argument("--webp-quality", type=int, default=60)
    parser.add_argument("--merge-threshold", type=float, default=None, help="as mcdf encode's (default: automatic)")
    parser.add_argument("--warnings", action="store_true", help="print the encoder's warnings")
    args = parser.parse_args(argv)
    svgs = sorted(args.data.glob("*.svg"))[: args.limit or None]
    settings = {} if args.merge_threshold is None else {"merge_threshold": args.merge_threshold}
    with tempfile.TemporaryDirectory() as folder:
        rows = [evaluate(svg, Path(folder), args.jpeg_quality, args.webp_quality, **settings) for svg in svgs]
    print(f"256 fields from 512 rasters, rendered at 1024 over white, PSNR (dB) against the SVG at 1024; "
          f"JPEG q{args.jpeg_quality} against the PNG over white, WebP q{args.webp_quality} against the PNG\n")
    print("| image | PNG white: colours, regions, dB | JPEG | dB vs PNG | PNG: colours, regions, dB | WebP | dB vs PNG |")
    print("|---|---|---|---|---|---|---|")

    def cell(r):
        return f"{r['colours']}, {r['regions']}, {r['psnr']:.2f}"

    for row in rows:
        print(f"| {row['image']} | {cell(row['png white'])} | {cell(row['jpeg'])} | "
              f"{row['jpeg']['psnr'] - row['png white']['psnr']:+.2f} | {cell(row['png'])} | {cell(row['webp'])} | "
              f"{row['webp']['psnr'] - row['png']['psnr']:+.2f} |")
        if args.warnings:
            for name in ("jpeg", "webp"):
                for w in row[name]["warnings"]:
                    print(f"    {name}: {w}")
    for name, reference in (("jpeg", "png white"), ("webp", "png")):
        gaps = [r[name]["psnr"] - r[reference]["psnr"] for r in rows]
        same = sum(r[name]["colours"] == r[reference]["colours"] for r in rows)
        slower = statistics.fmean(r[name]["seconds"] / r[reference]["seconds"] for r in rows)
        print(f"{name}: dB vs PNG worst {min(gaps):+.2f}, mean {statistics.fmean(gaps):+.2f}; PNG's colour count on "
              f"{same}/{len(rows)}; encode time {slower:.2f}x the PNG's")
    return 0


if __name__ == "__main__":
    sys.exit(main())
