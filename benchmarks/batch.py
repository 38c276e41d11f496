"""Batch throughput: 1,000 sprites through `mcdf pipeline` on the process pool, against in-process.

    python benchmarks/batch.py [--data ../shared/data/openmoji/color] [--count 1000] [--inprocess-count 96]
                               [--workers 0] [--size 256] [--input-size 512]

The colour OpenMoji SVGs are rasterised at --input-size and written as PNGs to a
temporary folder, repeated (hard links) to --count input paths, then encoded to
--size fields with the process pool (all cores unless --workers), and the first
--inprocess-count of them in-process in the same run, for the speed-up. Rates count
from the start of the executor (pool start-up included) to the last item. Other
programs' CPU use changes the numbers, so the load average (os.getloadavg) is printed
before and after each phase. The target is at least 12 images/s on a 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from PIL import Image

import mcdf
from mcdf import pipeline

ROOT = Path(__file__).resolve().parent.parent


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def prepare(data: Path, folder: Path, count: int, input_size: int) -> list[Path]:
    svgs = sorted(data.glob("*.svg")) or sorted((ROOT / "examples" / "openmoji").glob("*.svg"))
    originals = folder / "originals"
    originals.mkdir()
    pngs = []
    for svg in svgs:
        png = originals / f"{svg.stem}.png"
        Image.fromarray(mcdf.load_image(svg, input_size=input_size)).save(png)
        pngs.append(png)
    inputs = folder / "inputs"
    inputs.mkdir()
    paths = []
    for i in range(count):
        source = pngs[i % len(pngs)]
        path = inputs / f"{i:04d}-{source.stem}.png"
        try:
            os.link(source, path)
        except OSError:
            shutil.copyfile(source, path)
        paths.append(path)
    return paths


def batch(paths: list[Path], out: Path, executor: str, workers: int, size: int, input_size: int) -> dict:
    config = pipeline.parse_config({
        "input": {"paths": [str(p) for p in paths]},
        "encode": {"size": size, "input_size": input_size},
        "output": {"dir": str(out)},
        "run": {"executor": executor, "workers": workers},
    })
    return pipeline.run(config, force=True, progress=os.isatty(2))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "openmoji" / "color")
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--inprocess-count", type=int, default=96)
    parser.add_argument("--workers", type=int, default=0, help="pool size; 0: one per core")
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--input-size", type=int, default=512)
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="mcdf-batch-") as tmp:
        tmp = Path(tmp)
        print(f"load average before: {load()} ({os.cpu_count()} CPUs, {len(os.sched_getaffinity(0))} usable)")
        paths = prepare(args.data, tmp, args.count, args.input_size)
        distinct = len({p.name.split("-", 1)[1] for p in paths})
        print(f"{len(paths)} input paths ({distinct} distinct {args.input_size}px PNGs) -> {args.size} fields")

        t = time.perf_counter()
        pool = batch(paths, tmp / "out-pool", "process", args.workers, args.size, args.input_size)
        pool_wall = time.perf_counter() - t
        pool_rate = pool["counts"]["done"] / pool["run_s"]
        print(f"process pool ({pool['executor']['workers']} workers): {pool['counts']['done']} done, "
              f"{pool['counts']['failed']} failed in {pool['run_s']:.1f} s = {pool_rate:.2f} images/s "
              f"(whole call incl. hashing {pool_wall:.1f} s); mean per image in a worker: "
              + ", ".join(f"{k} {1000 * v:.0f} ms" for k, v in pool["mean_s"].items() if v))
        print(f"load average after the pool: {load()}")

        subset = paths[: args.inprocess_count]
        inproc = batch(subset, tmp / "out-inprocess", "inprocess", 1, args.size, args.input_size)
        in_rate = inproc["counts"]["done"] / inproc["run_s"]
        print(f"in-process ({len(subset)} of the inputs, OpenCV's default threads): {inproc['run_s']:.1f} s = "
              f"{in_rate:.2f} images/s, CPU {inproc['cpu_s'] / inproc['run_s']:.2f} cores; mean per image: "
              + ", ".join(f"{k} {1000 * v:.0f} ms" for k, v in inproc["mean_s"].items() if v))
        print(f"load average after in-process: {load()}")

        encode_ms = [1000 * item["timings_s"]["encode"] for item in pool["items"] if item["status"] == "done"]
        cpu_per_image = pool["cpu_s"] / max(1, pool["counts"]["done"])
        workers = pool["executor"]["workers"]
        print(f"\nthroughput {pool_rate:.2f} images/s (target 12), speed-up over in-process {pool_rate / in_rate:.2f}x; "
              f"encode per image in the pool: median {statistics.median(encode_ms):.0f} ms, "
              f"p90 {statistics.quantiles(encode_ms, n=10)[-1]:.0f} ms")
        print(f"CPU time per image in a worker {1000 * cpu_per_image:.0f} ms: {workers} idle cores would give at most "
              f"{workers / cpu_per_image:.1f} images/s (pool CPU {pool['cpu_s']:.0f} s over {pool['run_s']:.0f} s wall "
              f"= {pool['cpu_s'] / pool['run_s']:.2f} of {workers} cores)")


if __name__ == "__main__":
    main()
