"""Large raster inputs: a 4096x4096 PNG of an OpenMoji encoded at 256 against the 512 path.

Each emoji is rasterised at 4096 and at 512 (PNGs); ``mcdf.encode_file`` encodes both at
``--size`` in child processes (one at a time, one OpenCV thread), which report the time
(decoding included; the best of ``--repeats`` encodes, as the machine may be shared) and their peak
resident memory; renders at 1024 over white are
compared with the SVG rasterised at 1024. ``--input-size`` rows add explicit working sizes.

``--svg-sizes 1 1.5 2 3`` instead measures the SVG rasterisation size: each SVG encoded by
``mcdf.encode_file`` with ``input_size`` that many times ``--size`` (rasterisation included,
in this process, one OpenCV thread, best of ``--repeats``), PSNR at 1024 over white, and the
quality per second against the first multiplier's.

    python benchmarks/large_inputs.py [--data ../shared/data/openmoji/color] [--images 2]
                                      [--size 256] [--input-size 768 ...]
    python benchmarks/large_inputs.py --svg-sizes 1 1.5 2 3 --images 12 [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
WHITE = (255, 255, 255, 255)


def child(png: str, size: int, input_size: int | None, out: str, repeats: int = 1) -> None:
    """Encode ``png`` (best time of ``repeats``) and render it at 1024 over white to ``out`` (.npy); print time and peak memory."""
    import cv2

    import mcdf

    cv2.setNumThreads(1)
    mcdf.encode(np.zeros((8, 8, 4), np.uint8), size=4)  # imports and plugin loading, not timed
    seconds = None
    for _ in range(max(1, repeats)):  # the best of several: the machine may be shared
        start = time.perf_counter()
        image = mcdf.encode_file(png, size=size, input_size=input_size)
        seconds = min(seconds or np.inf, time.perf_counter() - start)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    np.save(out, mcdf.render(image, width=1024, background=WHITE)[..., :3])
    print(json.dumps({"seconds": seconds, "peak_bytes": peak, "regions": image.info["regions"]}))


def run_child(png: Path, size: int, input_size: int | None, out: Path, repeats: int = 1) -> dict:
    command = [sys.executable, __file__, "--child", str(png), str(size), str(input_size or 0), str(out), str(repeats)]
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "openmoji" / "color")
    parser.add_argument("--images", type=int, default=2)
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--input-size", type=int, nargs="*", default=[])
    parser.add_argument("--svg-sizes", type=float, nargs="*", default=[],
                        help="measure SVG rasterisation at these multiples of --size instead")
    parser.add_argument("--repeats", type=int, default=3, help="encodes timed per case (the best is kept)")
    args = parser.parse_args(argv)
    if args.svg_sizes:
        svg_sizes(args)
        return

    from PIL import Image

    import mcdf
    from mcdf.plugins.quality_metrics import psnr

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from quality import over_white

    svgs = sorted(args.data.glob("*.svg"))[: args.images] or sorted((ROOT / "examples" / "openmoji").glob("*.svg"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for svg in svgs:
            truth = over_white(mcdf.load_image(svg, input_size=1024))
            os.environ["MCDF_MAX_MEMORY"] = "8G"  # only to rasterise the 4096 test input here
            Image.fromarray(mcdf.load_image(svg, input_size=4096)).save(tmp / "big.png")
            del os.environ["MCDF_MAX_MEMORY"]
            Image.fromarray(mcdf.load_image(svg, input_size=512)).save(tmp / "small.png")
            cases = [("512 PNG", "small.png", None), ("4096 PNG", "big.png", None),
                     *((f"4096 PNG, --input-size {n}", "big.png", n) for n in args.input_size)]
            for label, name, input_size in cases:
                measured = run_child(tmp / name, args.size, input_size, tmp / "render.npy", args.repeats)
                measured["psnr"] = psnr(truth, np.load(tmp / "render.npy"))
                rows.append({"image": svg.stem, "case": label, **measured})
                print(f"{svg.stem:10} {label:28} {measured['seconds']:6.2f} s  "
                      f"{measured['peak_bytes'] / 2**20:6.0f} MiB  {measured['psnr']:6.2f} dB  "
                      f"{measured['regions']} regions", flush=True)
    print()
    base = {r["image"]: r for r in rows if r["case"] == "512 PNG"}
    for case in dict.fromkeys(r["case"] for r in rows if r["case"] != "512 PNG"):
        chosen = [r for r in rows if r["case"] == case]
        ratio = statistics.median(r["seconds"] / base[r["image"]]["seconds"] for r in chosen)
        gain = statistics.median(r["psnr"] - base[r["image"]]["psnr"] for r in chosen)
        peak = max(r["peak_bytes"] for r in chosen) / 2**20
        print(f"{case}: median {ratio:.2f}x the 512 path's time, {gain:+.2f} dB, peak {peak:.0f} MiB")


def svg_sizes(args) -> None:
    """Quality per second of SVG rasterisation sizes (``--svg-sizes``): a table per image and the means."""
    import cv2

    import mcdf
    from mcdf.plugins.quality_metrics import psnr

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from quality import over_white

    cv2.setNumThreads(1)
    mcdf.encode(np.zeros((8, 8, 4), np.uint8), size=4)  # imports and plugin loading, not timed
    svgs = sorted(args.data.glob("*.svg"))
    svgs = svgs[:: max(1, len(svgs) // args.images)][: args.images]  # spread over the set
    sizes = [round(m * args.size) for m in args.svg_sizes]
    rows = []
    for svg in svgs:
        truth = over_white(mcdf.load_image(svg, input_size=1024))
        row = {"image": svg.stem}
        for n in sizes:
            best = None
            for _ in range(max(1, args.repeats)):
                start = time.perf_counter()
                image = mcdf.encode_file(svg, size=args.size, input_size=n)
                seconds = time.perf_counter() - start
                best = seconds if best is None else min(best, seconds)
            row[n] = {"seconds": best, "psnr": psnr(truth, mcdf.render(image, width=1024, background=WHITE)[..., :3])}
        rows.append(row)
        print(f"{svg.stem:10} " + "  ".join(f"{n}: {row[n]['seconds']:5.2f} s {row[n]['psnr']:6.2f} dB" for n in sizes),
              flush=True)
    print(f"\n{len(rows)} SVGs, {args.size} fields, PSNR at 1024 over white; each size against {sizes[0]} "
          f"(x{args.svg_sizes[0]:g})\n")
    print("| input size | x --size | mean encode s | mean dB | dB vs first | time vs first | dB gained per extra s |")
    print("|---|---|---|---|---|---|---|")
    first = sizes[0]
    for m, n in zip(args.svg_sizes, sizes):
        t = statistics.fmean(r[n]["seconds"] for r in rows)
        db = statistics.fmean(r[n]["psnr"] for r in rows)
        gain = statistics.fmean(r[n]["psnr"] - r[first]["psnr"] for r in rows)
        ratio = statistics.median(r[n]["seconds"] / r[first]["seconds"] for r in rows)
        extra = t - statistics.fmean(r[first]["seconds"] for r in rows)
        per_second = f"{gain / extra:+.2f}" if extra > 1e-3 else "-"
        print(f"| {n} | {m:g} | {t:.2f} | {db:.2f} | {gain:+.2f} | {ratio:.2f}x | {per_second} |")


if __name__ == "__main__":
    if len(sys.argv) == 7 and sys.argv[1] == "--child":
        child(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]) or None, sys.argv[5], int(sys.argv[6]))
    else:
        main()
