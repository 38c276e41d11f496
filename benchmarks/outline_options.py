"""Outline representations compared on the colour protocol (benchmarks/quality.py's protocol).

Options: ``relsdf3`` (RelSDF 3, metric 5: f/w stored linearly, bicubic of the squared taps, eq. 2
after sampling; what the default name ``relsdf`` writes), ``relsdf2`` (RelSDF 2, (f/w)^2 with eq. 2
after bicubic sampling), ``relsdf1`` (the paper's logarithmic RelSDF, bilinear), ``sdf``;
``METRIC:16`` for 16-bit outline samples. Each SVG is rasterised once at 512 (the input) and
at 1024 (the truth); fields at each ``--sizes`` are rendered at 1024 over white and compared
with the truth. Only the mcdf renders are scored (``benchmarks/quality.py`` has the raster
baselines), so every option of a run is measured on the same inputs with the same code.

    python benchmarks/outline_options.py [--limit 12] [--sizes 128,256] [--options relsdf3,relsdf2,relsdf1,sdf]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import quality  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
WHITE = (255, 255, 255, 255)


def main(argv=None) -> int:
    import mcdf
    from mcdf.plugins.quality_metrics import flip, psnr, ssim

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "openmoji" / "color")
    parser.add_argument("--limit", type=int, default=12)
    parser.add_argument("--sizes", default="128,256")
    parser.add_argument("--options", default="relsdf3,relsdf2,relsdf1,sdf")
    parser.add_argument("--per-image", action="store_true", help="print every image's PSNR too")
    args = parser.parse_args(argv)
    svgs = sorted(args.data.glob("*.svg"))[: args.limit or None]
    sizes = [int(s) for s in args.sizes.split(",")]
    options = args.options.split(",")
    scores = {(size, option): [] for size in sizes for option in options}
    seconds = dict.fromkeys(scores, 0.0)
    t_start, load_start = time.perf_counter(), os.getloadavg()[0]
    for svg in svgs:
        truth = quality.over_white(mcdf.load_image(svg, input_size=1024))
        source = mcdf.load_image(svg, input_size=512)
        for key in scores:
            size, option = key
            metric, _, bits = option.partition(":")
            t0 = time.perf_counter()
            image = mcdf.encode(source, size=size, outline_metric=metric, bits=int(bits or 8))
            ours = quality.over_white(mcdf.render(image, width=1024, background=WHITE))
            seconds[key] += time.perf_counter() - t0
            scores[key].append({"psnr": psnr(truth, ours), "ssim": ssim(truth, ours), "flip": flip(truth, ours)})
        if args.per_image:
            print(svg.stem, " ".join(f"{s}/{o}: {scores[(s, o)][-1]['psnr']:.2f}" for s, o in scores), flush=True)
    print("| fields | option | PSNR | SSIM | FLIP | n | encode + render |\n|---|---|---|---|---|---|---|")
    for (size, option), rows in scores.items():
        m = {k: statistics.fmean(r[k] for r in rows) for k in ("psnr", "ssim", "flip")}
        print(f"| {size} | {option} | {m['psnr']:.2f} | {m['ssim']:.4f} | {m['flip']:.4f} | {len(rows)} | "
              f"{seconds[(size, option)] / max(len(rows), 1):.2f} s |")
    print(f"\n{len(svgs)} images in {time.perf_counter() - t_start:.0f} s; load average (1 min) "
          f"{load_start:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
