"""Large raster inputs: a 4096x4096 PNG of an OpenMoji encoded at 256 against the 512 path.

Each emoji is rasterised at 4096 and at 512 (PNGs); ``mcdf.encode_file`` encodes both at
``--size`` in child processes (one at a time, one OpenCV thread), which report the time
(decoding included) and their peak resident memory; renders at 1024 over white are
compared with the SVG rasterised at 1024. ``--input-size`` rows add explicit working sizes.

    python benchmarks/large_inputs.py [--data ../shared/data/openmoji/color] [--images 2]
                                      [--size 256] [--input-size 768 ...]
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


def child(png: str, size: int, input_size: int | None, out: str) -> None:
    """Encode ``png`` and render it at 1024 over white to ``out`` (.npy); print time and peak memory."""
    import cv2

    import mcdf

    cv2.setNumThreads(1)
    mcdf.encode(np.zeros((8, 8, 4), np.uint8), size=4)  # imports and plugin loading, not timed
    start = time.perf_counter()
    image = mcdf.encode_file(png, size=size, input_size=input_size)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    np.save(out, mcdf.render(image, width=1024, background=WHITE)[..., :3])
    print(json.dumps({"seconds": seconds, "peak_bytes": peak, "regions": image.info["regions"]}))


def run_child(png: Path, size: int, input_size: int | None, out: Path) -> dict:
    command = [sys.executable, __file__, "--child", str(png), str(size), str(input_size or 0), str(out)]
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "openmoji" / "color")
    parser.add_argument("--images", type=int, default=2)
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--input-size", type=int, nargs="*", default=[])
    args = parser.parse_args(argv)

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
                measured = run_child(tmp / name, args.size, input_size, tmp / "render.npy")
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


if __name__ == "__main__":
    if len(sys.argv) == 6 and sys.argv[1] == "--child":
        child(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]) or None, sys.argv[5])
    else:
        main()
