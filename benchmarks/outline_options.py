"""Outline representations compared on the colour protocol (benchmarks/quality.py's evaluate).

Options: ``relsdf2`` (RelSDF 2, (f/w)^2 with eq. 2 after bicubic sampling), ``relsdf``
(the default, the paper's logarithmic RelSDF, bilinear), ``sdf``; ``METRIC:16`` for 16-bit
outline samples. Fields at each ``--sizes``, rendered at 1024 over white, against the SVG at 1024.

    python benchmarks/outline_options.py [--limit 12] [--sizes 128,256] [--options relsdf2,relsdf,sdf]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import quality  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "openmoji" / "color")
    parser.add_argument("--limit", type=int, default=12)
    parser.add_argument("--sizes", default="128,256")
    parser.add_argument("--options", default="relsdf2,relsdf,sdf")
    args = parser.parse_args(argv)
    svgs = sorted(args.data.glob("*.svg"))[: args.limit or None]
    print("| fields | option | PSNR | SSIM | FLIP | n |\n|---|---|---|---|---|---|")
    for size in map(int, args.sizes.split(",")):
        for option in args.options.split(","):
            metric, _, bits = option.partition(":")
            t0 = time.perf_counter()
            rows = [quality.evaluate(s, size, outline_metric=metric, bits=int(bits or 8)) for s in svgs]
            m = {k: statistics.fmean(r["mcdf"][k] for r in rows) for k in ("psnr", "ssim", "flip")}
            print(f"| {size} | {option} | {m['psnr']:.2f} | {m['ssim']:.4f} | {m['flip']:.4f} | {len(rows)} |"
                  f"  <!-- {time.perf_counter() - t0:.0f} s -->", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
