"""Speed and memory: encode 512 -> 256 and render 1024, against OpenCV building blocks in the same run.

    python benchmarks/speed.py [--data ../shared/data/openmoji/color] [--images 8] [--repeats 15] [--check] [--stages]
                               [--parts] [--outline-metric relsdf3]

Prints medians in milliseconds of CPU time (``time.process_time``: on a shared machine the
wall clock counts the other processes' turns too; everything runs on one thread), and each step's time as a multiple of one OpenCV exact EDT
(``cv2.distanceTransform(mask, DIST_L2, DIST_MASK_PRECISE)``) and one Zhang-Suen thinning
of the same 512x512 outline mask, so the numbers carry over between machines; then the
medians over images against the targets (:data:`TARGETS`, in EDTs) with peak memory
(tracemalloc: numpy arrays, OpenCV's own scratch not counted). ``--check`` exits 1 when
a target is missed. ``--stages`` adds where the encode's time goes, per stage, from separate
timed runs (the stages through a timing view of the registry, the encoder's own work between
them from its progress steps), in ms and in EDTs. ``--parts`` adds the outline's kernels
(:data:`OUTLINE_PARTS`: thinning, skeleton, distances, half widths, the encoder's RelSDF 3 steps, and the
shared kernels where the regions, flatten, colouring, slot and fit steps call them),
each one's own time inside the encode.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import tracemalloc
from pathlib import Path

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one thread: CPU time is the work
    os.environ.setdefault(_name, "1")

import cv2
import numpy as np

import mcdf
from mcdf.pluginmanager import default_registry
from mcdf.plugins.flatten import flatten_colours
from mcdf.plugins.outline import extract_outline

ROOT = Path(__file__).resolve().parent.parent
#: Most time, in exact EDTs of the 512x512 outline mask, for encode 512 -> 256 and a 1024x1024 CPU render.
TARGETS = {"encode": 15.0, "render": 10.0}


#: The clock of every measurement: this process's CPU time (one thread), not the wall clock.
clock = time.process_time


def median_ms(function, repeats: int) -> float:
    function()  # warm up (caches, lazy imports)
    times = []
    for _ in range(repeats):
        start = clock()
        function()
        times.append(clock() - start)
    return 1000 * statistics.median(times)


def peak_mib(function) -> float:
    tracemalloc.start()
    function()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


class TimingRegistry:
    """A view of a registry whose stages add their run time (seconds) to ``times[kind]``."""

    def __init__(self, registry):
        self._registry = registry
        self.times: dict[str, float] = {}

    def get(self, kind: str, name: str):
        import dataclasses

        stage = self._registry.get(kind, name)

        def timed(*args, **kwargs):
            start = clock()
            try:
                return stage.function(*args, **kwargs)
            finally:
                self.times[kind] = self.times.get(kind, 0.0) + clock() - start

        return dataclasses.replace(stage, function=timed)

    def names(self, kind: str):
        return self._registry.names(kind)


#: Progress steps of mcdf.encode and the stages that run inside each; the rest of a step is the encoder's own work.
STEP_STAGES = {"flatten": ("flatten",), "outline": ("outline", "field_metric"), "colouring": ("colouring",),
               "regions": ("regions",), "fit": ("renderer",)}
#: What the encoder does itself in each step (mcdf/api.py).
OWN_WORK = {"flatten": "checks", "outline": "outline resize, cutoff, region map (connected_regions)",
            "colouring": "colouring check (touching_conflicts)", "regions": "slot order, quantise, image",
            "fit": "fit comparison, class warnings"}


def stage_times(rgba: np.ndarray, repeats: int, **encode) -> dict[str, float]:
    """Median ms of each stage and of the encoder's own work in each step, over ``repeats`` encodes."""
    registry = TimingRegistry(default_registry())
    samples: dict[str, list[float]] = {}
    for run in range(repeats + 1):
        registry.times.clear()
        marks = []
        start = clock()
        mcdf.encode(rgba, size=256, registry=registry, progress=lambda step: marks.append((step, clock())), **encode)
        end = clock()
        if run == 0:
            continue  # warm up
        row = {f"stage {kind}": t for kind, t in registry.times.items()}
        steps = [("setup", start)] + marks + [("end", end)]
        for (step, t0), (_, t1) in zip(steps, steps[1:]):
            inside = sum(registry.times.get(kind, 0.0) for kind in STEP_STAGES.get(step, ()))
            row[f"encoder: {OWN_WORK.get(step, step)}"] = t1 - t0 - inside
        row["total"] = end - start
        for key, value in row.items():
            samples.setdefault(key, []).append(1000 * value)
    return {key: statistics.median(values) for key, values in samples.items()}


#: The outline's kernels ``--parts`` times inside whole encodes of their own (module, function):
#: each part's own time, the parts it calls taken out (line_half_widths runs where the encoder
#: first reads ``Outline.half_width``, inside relsdf3_widths).
OUTLINE_PARTS = (("mcdf.plugins.outline", "zhang_suen_thinning"), ("mcdf.plugins.outline", "zhang_suen_skeleton"),
                 ("mcdf.plugins.outline", "nearest_source"), ("mcdf.plugins.outline", "outline_distance"),
                 ("mcdf.distance", "_tangent_distance"), ("mcdf.plugins.outline", "line_half_widths"),
                 ("mcdf.plugins.outline", "relaxed_distance"), ("mcdf.plugins.outline", "nearest_value"),
                 ("mcdf.plugins.outline", "nearest_within"),
                 ("mcdf.api", "relsdf3_widths"), ("mcdf.api", "_relsdf2_centre_values"),
                 ("mcdf.api", "_least_relative_distance"), ("mcdf.api", "connected_regions"),
                 # the shared kernels where other stages call them (a name that two modules bind
                 # is timed under "module.name")
                 ("mcdf.distance", "subpixel_signed_distance"), ("mcdf.plugins.regions", "nearest_source"),
                 ("mcdf.plugins.flatten", "nearest_value"), ("mcdf.plugins.colouring", "near_pairs"),
                 ("mcdf.slots", "order_costs"), ("mcdf.fit", "fit_score"))


class PartTimes:
    """While active, the functions of :data:`OUTLINE_PARTS` add their own CPU time (their callees'
    taken out) to ``times["part <name>"]``; a part that calls another part pays for its own work only."""

    def __init__(self):
        import importlib

        self.times: dict[str, float] = {}
        self._stack: list[float] = []  # time spent in parts called by each running part
        self._patched = []
        names = [name for _, name in OUTLINE_PARTS]
        for module_name, name in OUTLINE_PARTS:
            module = importlib.import_module(module_name)
            if hasattr(module, name):
                label = name if names.count(name) == 1 else f"{module_name.removeprefix('mcdf.')}.{name}"
                self._patched.append((module, name, getattr(module, name), label))

    def _wrap(self, name, function):
        def timed(*args, **kwargs):
            self._stack.append(0.0)
            start = clock()
            try:
                return function(*args, **kwargs)
            finally:
                spent = clock() - start
                inner = self._stack.pop()
                self.times[f"part {name}"] = self.times.get(f"part {name}", 0.0) + spent - inner
                if self._stack:
                    self._stack[-1] += spent

        return timed

    def __enter__(self):
        for module, name, function, label in self._patched:
            setattr(module, name, self._wrap(label, function))
        return self

    def __exit__(self, *exc):
        for module, name, function, _ in self._patched:
            setattr(module, name, function)


def part_times(rgba: np.ndarray, repeats: int, **encode) -> dict[str, float]:
    """Median ms of each of :data:`OUTLINE_PARTS` over ``repeats`` encodes (after one to warm up)."""
    samples: dict[str, list[float]] = {}
    with PartTimes() as parts:
        for run in range(repeats + 1):
            parts.times.clear()
            mcdf.encode(rgba, size=256, **encode)
            if run:
                for key, value in parts.times.items():
                    samples.setdefault(key, []).append(1000 * value)
    return {key: statistics.median(values) for key, values in samples.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "openmoji" / "color")
    parser.add_argument("--images", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--check", action="store_true", help="exit 1 when encode or render misses its target")
    parser.add_argument("--stages", action="store_true", help="also time each stage of the encode")
    parser.add_argument("--parts", action="store_true",
                        help="also time the outline's kernels inside the encode (their own time, separate runs)")
    parser.add_argument("--outline-metric", help="encode with this outline metric (default: mcdf's)")
    args = parser.parse_args(argv)
    encode = {"outline_metric": args.outline_metric} if args.outline_metric else {}
    svgs = sorted(args.data.glob("*.svg"))[: args.images] or sorted((ROOT / "examples" / "openmoji").glob("*.svg"))
    cv2.setNumThreads(1)  # comparable numbers: one core for everything
    load = os.getloadavg()[0]

    rows = []
    for svg in svgs:
        rgba = mcdf.load_image(svg, input_size=512)
        mask = extract_outline(flatten_colours(rgba)).mask
        mask8 = mask.view(np.uint8) * 255
        image = mcdf.encode(rgba, size=256, **encode)
        rows.append({
            "image": svg.stem,
            "edt": median_ms(lambda: cv2.distanceTransform(mask8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE), args.repeats),
            "thinning": median_ms(lambda: cv2.ximgproc.thinning(mask8, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN),
                                  args.repeats),
            "encode": median_ms(lambda: mcdf.encode(rgba, size=256, **encode), args.repeats),
            "render": median_ms(lambda: mcdf.render(image, width=1024), args.repeats),
            "encode_mib": peak_mib(lambda: mcdf.encode(rgba, size=256, **encode)),
            "render_mib": peak_mib(lambda: mcdf.render(image, width=1024)),
            "stages": stage_times(rgba, args.repeats, **encode) if args.stages else {},
            "parts": part_times(rgba, args.repeats, **encode) if args.parts else {},
        })
    print(f"{len(rows)} images, 512x512 input, 256x256 fields, 1024x1024 render, 1 thread, "
          f"outline metric {image.params.outline_metric}, "
          f"median of {args.repeats} runs (ms of CPU time); load average {load:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end\n")
    print(f"| image | encode | render | exact EDT | Zhang-Suen | encode / EDT (target {TARGETS['encode']:.0f}) | "
          f"encode / thinning | render / EDT (target {TARGETS['render']:.0f}) | peak MiB encode | peak MiB render |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['image']} | {r['encode']:.1f} | {r['render']:.1f} | {r['edt']:.2f} | {r['thinning']:.2f} | "
              f"{r['encode'] / r['edt']:.1f} | {r['encode'] / r['thinning']:.1f} | {r['render'] / r['edt']:.1f} | "
              f"{r['encode_mib']:.0f} | {r['render_mib']:.0f} |")
    med = {k: statistics.median(r[k] for r in rows)
           for k in ("encode", "render", "edt", "thinning", "encode_mib", "render_mib")}
    print(f"\nmedian over images: one exact EDT {med['edt']:.2f} ms, one Zhang-Suen thinning {med['thinning']:.2f} ms")
    missed = []
    for step in ("encode", "render"):
        edts = med[step] / med["edt"]
        met = edts <= TARGETS[step]
        missed += [] if met else [step]
        print(f"{step}: {med[step]:.1f} ms = {edts:.1f} EDTs (target {TARGETS[step]:.0f}: "
              f"{'met' if met else 'MISSED'}), peak {med[step + '_mib']:.0f} MiB")
    if args.stages:
        keys = list(dict.fromkeys(k for r in rows for k in r["stages"]))
        print(f"\nwhere the encode's time goes (separate runs, median over images of the median of {args.repeats})\n")
        print("| part | ms | EDTs | share |")
        print("|---|---|---|---|")
        total = statistics.median(r["stages"]["total"] for r in rows)
        for key in sorted(keys, key=lambda k: (k == "total", -statistics.median(r["stages"].get(k, 0.0) for r in rows))):
            ms = statistics.median(r["stages"].get(key, 0.0) for r in rows)
            print(f"| {key} | {ms:.1f} | {ms / med['edt']:.1f} | {100 * ms / total:.0f} % |")
    if args.parts:
        keys = list(dict.fromkeys(k for r in rows for k in r["parts"]))
        print(f"\nthe outline's kernels inside the encode (own time, separate runs, median over images of the "
              f"median of {args.repeats})\n")
        print("| part | ms | EDTs |")
        print("|---|---|---|")
        for key in sorted(keys, key=lambda k: -statistics.median(r["parts"].get(k, 0.0) for r in rows)):
            ms = statistics.median(r["parts"].get(key, 0.0) for r in rows)
            print(f"| {key[5:]} | {ms:.1f} | {ms / med['edt']:.2f} |")
    return 1 if args.check and missed else 0


if __name__ == "__main__":
    raise SystemExit(main())
