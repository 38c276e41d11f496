"""Texture layouts: GPU bytes and quality of each layout at 128, 256 and 512, against rasters.

Protocol (../shared/data/README.md): rasterise each colour SVG at 512 (the user's input),
encode at N = 128, 256, 512, render at 1024 over white from the textures of each layout
(spec section 9.7), compare with the SVG rasterised at 1024. Baselines at each N: the 512
source raster, and a raster holding as many bytes as the packed layout (8 bytes a texel),
both magnified bilinearly. The 16-bit file in the separate layout shows what 8-bit fields cost.

    python benchmarks/layouts.py [--data ../shared/data/openmoji/color] [--limit N] [--jobs 2]
        [--sizes 128,256,512] [--gl]

``--gl`` also renders every layout with the GLSL shader (RGBA8 textures uploaded as they are,
as an engine does) and reports the largest difference from the CPU render of the same file.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from quality import WHITE, magnify, over_white  # noqa: E402  (the colour benchmark's protocol)

from mcdf.threads import pin_threads  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
LAYOUTS = ("separate", "paper", "packed")


def evaluate(svg: Path, sizes: tuple[int, ...], use_gl: bool, input_size: int = 512, view: int = 1024) -> dict:
    import mcdf
    from mcdf import layouts
    from mcdf.plugins.quality_metrics import flip, psnr, ssim

    def scores(test):
        return {"psnr": psnr(truth, test), "ssim": ssim(truth, test), "flip": flip(truth, test)}

    truth = over_white(mcdf.load_image(svg, input_size=view))
    source = mcdf.load_image(svg, input_size=input_size)
    row = {"image": svg.stem, "raster": scores(magnify(over_white(source), view)), "sizes": {}}
    for n in sizes:
        image = mcdf.encode(source, size=n)
        entry = {"lut": len(image.lut), "max_region_index": int(image.region_indices.max()), "layouts": {}}
        reference = mcdf.render(image, width=view, background=WHITE)
        for name in LAYOUTS:
            reason = layouts.unsupported_reason(image, name)
            result = {"bytes": layouts.layout_bytes(name, image.width, image.height, len(image.lut),
                                                    has_outline=image.outline is not None),
                      "fits": reason is None}
            if reason is None:
                pixels = mcdf.render(image, width=view, background=WHITE, layout=name)
                result["max_diff_vs_file"] = int(np.abs(pixels.astype(int) - reference).max())
                result.update(scores(pixels[..., :3]))
                if use_gl:
                    from mcdf.plugins.render_gl import render_gl

                    gl = render_gl(image, width=view, height=view, background=WHITE, layout=name, texture_bits=8)
                    result["gl8_max_diff_vs_cpu"] = int(np.abs(gl.astype(int) - reference).max())
                    result["gl8"] = scores(gl[..., :3])
            entry["layouts"][name] = result
        wide = mcdf.encode(source, size=n, bits=16)
        entry["separate u16"] = {"bytes": layouts.layout_bytes("separate", wide.width, wide.height, len(wide.lut),
                                                               has_outline=wide.outline is not None, field_bits=16),
                                 **scores(mcdf.render(wide, width=view, background=WHITE)[..., :3])}
        side = round((8 * image.width * image.height / 4) ** 0.5)  # the packed layout's bytes as RGBA8
        small = cv2.resize(source, (side, side), interpolation=cv2.INTER_AREA)
        entry["raster equal to packed"] = {"side": side, "bytes": 4 * side * side,
                                           **scores(magnify(over_white(small), view))}
        row["sizes"][n] = entry
    return row


def mean(rows, pick, key):
    values = [v for v in (pick(r) for r in rows) if v is not None]
    return statistics.fmean(v[key] for v in values) if values else float("nan")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "openmoji" / "color")
    parser.add_argument("--limit", type=int, default=0, help="only the first N images")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--sizes", default="128,256,512")
    parser.add_argument("--gl", action="store_true", help="also render each layout with the GLSL shader (RGBA8)")
    args = parser.parse_args(argv)
    sizes = tuple(int(s) for s in args.sizes.split(","))
    svgs = sorted(args.data.glob("*.svg"))[: args.limit or None]
    if not svgs:
        print(f"no SVG files in {args.data}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs, initializer=pin_threads) as pool:
        rows = list(pool.map(evaluate, svgs, [sizes] * len(svgs), [args.gl] * len(svgs)))
    wall = time.perf_counter() - start
    count = len(rows)
    raster_bytes = 4 * 512 * 512
    print(f"\n{count} images; input 512 raster ({raster_bytes} bytes as RGBA8); render 1024 over white "
          f"vs SVG at 1024 ({wall:.0f} s, {args.jobs} jobs)\n")
    print("| fields | layout | GPU bytes (mean) | vs 512 raster | images that fit | PSNR (dB) ↑ | SSIM ↑ | FLIP ↓ | "
          "max diff vs file |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in sizes:
        for name in LAYOUTS:
            cells = [r["sizes"][n]["layouts"][name] for r in rows]
            fitting = [c for c in cells if c["fits"]]
            size = statistics.fmean(c["bytes"] for c in cells)
            diff = max((c["max_diff_vs_file"] for c in fitting), default=None)
            print(f"| {n} | {name} | {size:,.0f} | {size / raster_bytes:.0%} | {len(fitting)}/{count} | "
                  f"{mean(fitting, lambda c: c, 'psnr'):.2f} | {mean(fitting, lambda c: c, 'ssim'):.4f} | "
                  f"{mean(fitting, lambda c: c, 'flip'):.4f} | {diff} |")
        wide = [r["sizes"][n]["separate u16"] for r in rows]
        print(f"| {n} | separate, u16 file | {statistics.fmean(w['bytes'] for w in wide):,.0f} | "
              f"{statistics.fmean(w['bytes'] for w in wide) / raster_bytes:.0%} | {count}/{count} | "
              f"{mean(wide, lambda c: c, 'psnr'):.2f} | {mean(wide, lambda c: c, 'ssim'):.4f} | "
              f"{mean(wide, lambda c: c, 'flip'):.4f} | |")
        equal = [r["sizes"][n]["raster equal to packed"] for r in rows]
        print(f"| {n} | raster {equal[0]['side']}² (packed's bytes) | {equal[0]['bytes']:,} | "
              f"{equal[0]['bytes'] / raster_bytes:.0%} | | {mean(equal, lambda c: c, 'psnr'):.2f} | "
              f"{mean(equal, lambda c: c, 'ssim'):.4f} | {mean(equal, lambda c: c, 'flip'):.4f} | |")
    print(f"| | raster 512 (the input) | {raster_bytes:,} | 100% | | {mean(rows, lambda r: r['raster'], 'psnr'):.2f} | "
          f"{mean(rows, lambda r: r['raster'], 'ssim'):.4f} | {mean(rows, lambda r: r['raster'], 'flip'):.4f} | |")

    n0 = sizes[0]
    luts = [r["sizes"][n0]["lut"] for r in rows]
    misfits = [r["image"] for r in rows if not r["sizes"][n0]["layouts"]["packed"]["fits"]]
    print(f"\nCLUT entries at {n0}: min {min(luts)}, median {statistics.median(luts)}, max {max(luts)}; "
          f"packed does not fit {len(misfits)} images {misfits if misfits else ''}")
    if args.gl:
        for n in sizes:
            worst = {name: max((r["sizes"][n]["layouts"][name].get("gl8_max_diff_vs_cpu", 0) for r in rows))
                     for name in LAYOUTS}
            quality = {name: mean([r["sizes"][n]["layouts"][name].get("gl8") for r in rows], lambda c: c, "psnr")
                       for name in LAYOUTS}
            print(f"GL, RGBA8 textures, fields {n}: largest difference from the CPU render "
                  + ", ".join(f"{k} {v}" for k, v in worst.items())
                  + "; PSNR " + ", ".join(f"{k} {v:.2f}" for k, v in quality.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
