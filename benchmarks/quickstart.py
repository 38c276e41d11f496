"""The README quick start (``mcdf pipeline run examples/pipeline.toml``), timed by parts.

    python benchmarks/quickstart.py [--runs 3] [--config examples/pipeline.toml]

Prints, for the whole command run as a user runs it (a fresh output folder each run, the
process executor): its wall time, the CPU time of the command and all its processes, and the
run's own report (summary.json); then the CPU time of each part of one process doing the same
work in order (interpreter and imports, config, plan, and per item: load, encode, write,
render, PNG, metrics; an SVG's rasteriser runs in a child process, counted apart), with ``python -c "import numpy"`` measured in the same run as the
reference. CPU times (process_time) are what a busy machine disturbs least; wall times on a
shared machine are only as good as its load, which is printed (``os.getloadavg``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The command a user types, as a module call (the ``mcdf`` script does the same).
RUN = ("import sys; sys.argv = ['mcdf', 'pipeline', 'run', {config!r}{extra}]; "
       "from mcdf.cli import main; main()")


def _become_subreaper() -> bool:
    """Adopt this process's orphaned descendants (Linux): the pool's fork server, its workers and their
    children outlive the command by a moment, and their CPU time is counted only once they are waited for."""
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0) == 0  # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        return False


def run_child(argv: list[str], cwd: Path) -> tuple[float, float]:
    """Wall seconds of ``argv``, and the CPU seconds (user + system) of it and every process it started."""
    import resource

    def children_cpu() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    before = children_cpu()
    start = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = proc.stderr.read().decode(errors="replace")
    proc.wait()
    wall = time.perf_counter() - start
    proc.stderr.close()
    while True:  # the adopted fork server and resource tracker, once they have seen the command go
        try:
            os.wait()
        except ChildProcessError:
            break
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}):\n{err}")
    return wall, children_cpu() - before


def whole_runs(config: Path, out: Path, runs: int, executor: str | None) -> list[dict]:
    extra = f", '--executor', {executor!r}" if executor else ""
    argv = [sys.executable, "-c", RUN.format(config=str(config), extra=extra)]
    rows = []
    for _ in range(runs):
        shutil.rmtree(out, ignore_errors=True)
        load = os.getloadavg()[0]
        numpy_wall, numpy_cpu = run_child([sys.executable, "-c", "import numpy"], config.parent)
        wall, cpu = run_child(argv, config.parent)
        summary = json.loads((out / "summary.json").read_text())
        rows.append({"load": load, "wall": wall, "cpu": cpu, "report": summary["wall_s"],
                     "items_cpu": summary["cpu_s"], "numpy_wall": numpy_wall, "numpy_cpu": numpy_cpu})
    return rows


PARTS = """
import json, resource, sys, time
clock = time.process_time


def children():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


t0 = clock()
parts = {{}}
def lap(name, since):
    now = clock(); parts[name] = parts.get(name, 0.0) + now - since; return now
import numpy, cv2
t = lap("import numpy, cv2", t0)
import mcdf, mcdf.api, mcdf.pipeline
from mcdf.pipeline.config import load_config
from mcdf.pipeline.planning import plan
t = lap("import mcdf", t)
from mcdf.pluginmanager import default_registry
registry = default_registry()
t = lap("plugins", t)
config = load_config({config!r})
t = lap("config", t)
the_plan = plan(config, force=True)
t = lap("plan", t)
from mcdf.images import encode_png
from mcdf.colours import composite_over
from mcdf.pipeline import item as it, parts as pp
from mcdf.atomic import atomic_write_bytes
enc, stages = config.encode, config.stages
named = it._NamingRegistry(registry)
for work in the_plan.todo:
    t, c = clock(), children()
    rgba, _ = it.load_input(work, config, named)
    t = lap("load", t)
    parts["load: its children"] = parts.get("load: its children", 0.0) + children() - c
    image = mcdf.encode(rgba, size=enc.size, spread=enc.spread, reach=enc.reach, cutoff=enc.cutoff, bits=enc.bits,
                        min_region_area=enc.min_region_area, outline_metric=enc.outline_metric,
                        relsdf_base=enc.relsdf_base, relsdf_rate=enc.relsdf_rate, flatten=stages.flatten.name,
                        flatten_options=stages.flatten.params, outline=stages.outline.name,
                        outline_options=stages.outline.params, colouring=stages.colouring.name,
                        regions=stages.regions.name, strict=enc.strict, key_colour=enc.key_colour,
                        corners=enc.corners, registry=named)
    t = lap("encode", t)
    out = config.output.dir
    out.mkdir(parents=True, exist_ok=True)
    pp.write_encoded(image, out / (work.name + ".mcdf"))
    t = lap("write .mcdf", t)
    for render in config.output.renders:
        pixels = mcdf.render(image, width=render.width, height=render.height, scale=render.scale,
                             cutoff=render.cutoff, background=render.background, renderer=stages.renderer.name,
                             registry=named)
        t = lap("render", t)
        path = out / render.filename(work.name)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = encode_png(pixels)
        t = lap("PNG encode", t)
        atomic_write_bytes(path, data)
        t = lap("write render", t)
    if config.output.metrics:
        h, w = rgba.shape[:2]
        test = mcdf.render(image, width=w, height=h, background=config.output.metrics_background,
                           renderer=stages.renderer.name, registry=named)[..., :3]
        reference = composite_over(rgba, config.output.metrics_background)
        t = lap("metrics render", t)
        for name in config.output.metrics:
            named.get("quality_metric", name)(reference, test)
            t = lap("metric " + name, t)
parts["total"] = clock() + children()
print(json.dumps(parts))
"""


def part_runs(config: Path, runs: int) -> list[dict]:
    rows = []
    for _ in range(runs):
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", PARTS.format(config=str(config))], cwd=config.parent,
                              capture_output=True, text=True)
        if proc.returncode:
            raise SystemExit(proc.stderr)
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]) | {"wall": time.perf_counter() - start})
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--config", type=Path, default=ROOT / "examples" / "pipeline.toml")
    parser.add_argument("--executor", help="override [run] executor (default: the config's)")
    parser.add_argument("--parts-only", action="store_true")
    args = parser.parse_args(argv)
    adopted = _become_subreaper()
    with tempfile.TemporaryDirectory(prefix="mcdf-quickstart-") as tmp:
        # A copy of the config's folder, so the run writes its outputs under tmp, not beside the config.
        src = args.config.resolve().parent
        shutil.copytree(src, Path(tmp) / src.name)
        config = Path(tmp) / src.name / args.config.name
        import tomllib

        out = (config.parent / tomllib.loads(config.read_text())["output"]["dir"]).resolve()
        if not args.parts_only:
            rows = whole_runs(config, out, args.runs, args.executor)
            print(f"whole command, {args.runs} runs (fresh output folder each; CPU of all its processes"
                  f"{'' if adopted else ', the pool not counted (no subreaper on this OS)'}):")
            print(f"{'load':>5} {'wall s':>7} {'CPU s':>6} {'report s':>8} {'items CPU s':>11} {'numpy wall':>10}")
            for r in rows:
                print(f"{r['load']:5.2f} {r['wall']:7.2f} {r['cpu']:6.2f} {r['report']:8.2f} {r['items_cpu']:11.2f} "
                      f"{r['numpy_wall']:10.3f}")
            print(f"median wall {statistics.median(r['wall'] for r in rows):.2f} s "
                  f"({statistics.median(r['wall'] / r['numpy_wall'] for r in rows):.1f}x import numpy), "
                  f"CPU {statistics.median(r['cpu'] for r in rows):.2f} s")
        parts = part_runs(config, args.runs)
        print(f"\nCPU s by part, one process doing the work in order (least of {args.runs}):")
        for name in parts[0]:
            if name != "wall":
                print(f"  {name:18} {min(p[name] for p in parts):6.3f}")


if __name__ == "__main__":
    main()
