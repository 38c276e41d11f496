"""Lossy sources: q50 JPEGs and lossy WebPs of OpenMoji against their PNGs, per image.

Each SVG is rasterised at 512 and saved as a PNG (with alpha), a PNG and a JPEG over white
(a JPEG has no alpha; ``--jpeg-quality``, 4:2:0 chroma unless ``--jpeg-444``), and a lossy WebP
(``--webp-quality``, alpha kept); each file is encoded as ``mcdf encode`` does
(``mcdf.encode_file``, 256 fields), rendered at 1024 over white and compared with the SVG
rasterised at 1024 over white. The JPEG is judged against the white PNG, the WebP against the
transparent one. ``--matte`` composites the opaque pair (PNG and JPEG) over another colour
instead (a dark background: ``--matte 24,24,32``) and renders and judges it over that colour;
with ``--black`` the files with alpha (PNG and WebP) are rendered and judged over black. Per
image: colours, regions and PSNR of each, and the lossy file's dB against its PNG; then per
format the mean and worst (named) loss, on how many images it is within 1 dB,
gives the PNG's colour count and at most twice its regions, and the encode time (CPU,
``time.process_time``) against the PNG's in the same run.

    python benchmarks/lossy.py [--data examples/openmoji] [--every N] [--images 1F31C,1F4DA] [--jpeg-quality 50]
                               [--jpeg-444] [--webp-quality 60] [--black] [--matte R,G,B]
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
#: A render identical to the truth (a flat disc over black) scores this, not infinity.
MAX_PSNR = 100.0


def over_white(rgba: np.ndarray, background=255) -> np.ndarray:
    """``rgba`` composited over ``background`` (a level, or an RGB triple; white by default)."""
    a = rgba[..., 3:4].astype(np.float32) / 255
    matte = np.asarray(background, np.float32)
    return (rgba[..., :3].astype(np.float32) * a + matte * (1 - a) + 0.5).astype(np.uint8)


def evaluate(svg: Path, folder: Path, jpeg_quality: int, webp_quality: int, jpeg_444: bool = False,
             warm_up: bool = False, black: bool = False, matte=WHITE[:3], **settings) -> dict:
    import mcdf
    from mcdf.plugins.quality_metrics import psnr

    large = mcdf.load_image(svg, input_size=1024)
    truth = over_white(large, matte)  # the opaque pair (the JPEG has no alpha) is judged over its matte
    truth_alpha = over_white(large, 0) if black else over_white(large)  # the files with alpha over this
    rgba = mcdf.load_image(svg, input_size=512)
    white = over_white(rgba, matte)
    files = {"png": folder / f"{svg.stem}.png", "png white": folder / f"{svg.stem}-white.png",
             "jpeg": folder / f"{svg.stem}.jpg", "webp": folder / f"{svg.stem}.webp"}
    Image.fromarray(rgba).save(files["png"])
    Image.fromarray(white).save(files["png white"])
    Image.fromarray(white).save(files["jpeg"], quality=jpeg_quality, subsampling=0 if jpeg_444 else 2)
    Image.fromarray(rgba).save(files["webp"], quality=webp_quality, method=4)
    row = {"image": svg.stem}
    if warm_up:  # the first encode of a process also pays for imports and the plugin registry
        mcdf.encode_file(files["jpeg"], **settings)
        mcdf.encode_file(files["png"], **settings)
    for name, path in files.items():
        t0 = time.process_time()
        image = mcdf.encode_file(path, **settings)
        seconds = time.process_time() - t0
        with_alpha = black and name in ("png", "webp")
        alpha = name in ("png", "webp")
        background = (0, 0, 0, 255) if with_alpha else WHITE if alpha else (*matte, 255)
        test = mcdf.render(image, width=1024, background=background)[..., :3]
        row[name] = {"colours": len(image.lut), "regions": image.info["regions"],
                     "psnr": min(psnr(truth_alpha if alpha else truth, test), MAX_PSNR),
                     "seconds": seconds, "warnings": image.info.get("warnings", [])}
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT / "examples" / "openmoji", help="a folder of SVGs")
    parser.add_argument("--limit", type=int, default=0)
    parser.add_argument("--every", type=int, default=1, help="every Nth SVG of the folder (a spread subset)")
    parser.add_argument("--images", default="",
                        help="comma-separated SVG names (without .svg, or a prefix of one: 1F31C) to measure only these")
    parser.add_argument("--jpeg-quality", type=int, default=50)
    parser.add_argument("--jpeg-444", action="store_true", help="JPEG without chroma subsampling (default 4:2:0)")
    parser.add_argument("--webp-quality", type=int, default=60)
    parser.add_argument("--merge-threshold", type=float, default=None, help="as mcdf encode's (default: automatic)")
    parser.add_argument("--warnings", action="store_true", help="print the encoder's warnings")
    parser.add_argument("--black", action="store_true", help="render and judge the PNG and the WebP over black")
    parser.add_argument("--matte", default="255,255,255",
                        help="R,G,B the opaque pair (PNG and JPEG) is composited over and judged over (default white)")
    args = parser.parse_args(argv)
    svgs = sorted(args.data.glob("*.svg"))
    if args.images:
        wanted = [name.strip() for name in args.images.split(",") if name.strip()]
        svgs = [svg for svg in svgs if any(svg.stem.startswith(name) for name in wanted)]
    svgs = svgs[:: max(args.every, 1)][: args.limit or None]
    if not svgs:
        parser.error(f"no SVGs in {args.data}")
    settings = {} if args.merge_threshold is None else {"merge_threshold": args.merge_threshold}
    try:
        matte = tuple(int(c) for c in args.matte.split(","))
        if len(matte) != 3 or not all(0 <= c <= 255 for c in matte):
            raise ValueError
    except ValueError:
        parser.error(f"--matte needs R,G,B levels 0-255, got {args.matte!r}")
    with tempfile.TemporaryDirectory() as folder:
        rows = [evaluate(svg, Path(folder), args.jpeg_quality, args.webp_quality, args.jpeg_444, warm_up=i == 0,
                         black=args.black, matte=matte, **settings) for i, svg in enumerate(svgs)]
    chroma = "4:4:4" if args.jpeg_444 else "4:2:0"
    over = "white" if matte == WHITE[:3] else f"({args.matte})"
    print(f"256 fields from 512 rasters, rendered at 1024 over white, PSNR (dB) against the SVG at 1024; "
          f"JPEG q{args.jpeg_quality} ({chroma}) against the PNG over {over}, WebP q{args.webp_quality} against "
          f"the PNG{' (those two over black)' if args.black else ''}\n")
    print(f"| image | PNG {over}: colours, regions, dB | JPEG | dB vs PNG | PNG: colours, regions, dB | WebP | dB vs PNG |")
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
    print()
    for name, reference in (("jpeg", "png white"), ("webp", "png")):
        gaps = [r[name]["psnr"] - r[reference]["psnr"] for r in rows]
        worst = min(range(len(rows)), key=gaps.__getitem__)
        same = sum(r[name]["colours"] == r[reference]["colours"] for r in rows)
        regions = sum(r[name]["regions"] <= 2 * r[reference]["regions"] for r in rows)
        within = sum(g >= -1.0 for g in gaps)
        slower = sum(r[name]["seconds"] for r in rows) / sum(r[reference]["seconds"] for r in rows)
        print(f"{name}: dB vs PNG mean {statistics.fmean(gaps):+.2f}, median {statistics.median(gaps):+.2f}, "
              f"worst {gaps[worst]:+.2f} ({rows[worst]['image']}); within 1 dB on {within}/{len(rows)}; "
              f"PNG's colour count on {same}/{len(rows)}; at most 2x its regions on {regions}/{len(rows)}; "
              f"encode time {slower:.2f}x the PNG's (CPU, all images)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
