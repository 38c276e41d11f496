"""Running an evaluation: every image on a process pool, then the tables."""

from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable


from mcdf.evaluation.metrics import metric_availability
from mcdf.evaluation.protocol import LABELS, TABLES, EvalConfig, _init_worker, colour_rows, evaluate_item, line_rows
from mcdf.evaluation.tables import Row, Table


# ------------------------------------------------------------------------ the run


@dataclass
class EvalResult:
    """What :func:`run_evaluation` found: the tables, each image's result, and how the run went."""

    config: EvalConfig
    tables: dict
    items: list
    skipped_metrics: dict
    run: dict

    @property
    def failed(self) -> list[dict]:
        return [item for item in self.items if item["error"]]


def list_inputs(folder: Path, limit: int | None = None, registry=None) -> list[Path]:
    """The folder's images that a source stage reads (SVGs and rasters), sorted by name."""
    from mcdf.pluginmanager import default_registry

    registry = registry or default_registry()
    suffixes = {s for name in registry.names("source") for s in registry.get("source", name).attributes.get("suffixes", ())}
    files = sorted(p for p in Path(folder).iterdir() if p.is_file() and p.suffix.lower() in suffixes)
    return files[:limit] if limit else files


def run_evaluation(config: EvalConfig, *, lines: Path | None = None, colour: Path | None = None, tables=TABLES,
                   limit: int | None = None, jobs: int | None = None,
                   progress: Callable[[dict, int, int], None] | None = None) -> EvalResult:
    """Run the tables' experiments, one process-pool task per image.

    ``lines`` (Tables 1 and 2) and ``colour`` (Table 3) are folders; ``limit`` keeps the
    first N images of each. ``jobs`` worker processes (default: one per core; 1: no pool, in
    this process). ``progress(item_result, done, total)`` is called as images finish.
    """
    tables = tuple(sorted(set(tables)))
    metrics, skipped = metric_availability(config.metrics)
    tasks = []
    if lines is not None and {1, 2} & set(tables):
        tasks += [("lines", p) for p in list_inputs(lines, limit)]
    if colour is not None and 3 in tables:
        tasks += [("colour", p) for p in list_inputs(colour, limit)]
    # heavy (colour) tasks first, interleaved, so that the pool ends evenly
    tasks.sort(key=lambda t: t[0] != "colour")
    jobs = max(1, jobs or os.cpu_count() or 1)
    t0, load0 = time.perf_counter(), _loadavg()
    loads = [load0]
    items = []
    if tasks and jobs == 1:  # in this process, one image after another
        for done, (kind, p) in enumerate(tasks, 1):
            items.append(evaluate_item(kind, str(p), config, metrics, tables))
            loads.append(_loadavg())
            if progress:
                progress(items[-1], done, len(tasks))
    elif tasks:
        # spawn, not fork: the parent has run FLIP (OpenMP) to probe the metrics, and a forked
        # child of an OpenMP process can hang in its first parallel region
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), initializer=_init_worker,
                                 mp_context=context) as pool:
            futures = [pool.submit(evaluate_item, kind, str(p), config, metrics, tables) for kind, p in tasks]
            for done, future in enumerate(as_completed(futures), 1):
                item = future.result()
                items.append(item)
                loads.append(_loadavg())
                if progress:
                    progress(item, done, len(tasks))
    order = {(k, str(p)): i for i, (k, p) in enumerate(sorted(tasks, key=lambda t: (t[0] != "lines", t[1].name)))}
    items.sort(key=lambda it: order[(it["kind"], it["path"])])
    wall = time.perf_counter() - t0
    run = {
        "wall_s": round(wall, 2), "jobs": jobs, "cpu_count": os.cpu_count(), "images": len(tasks),
        "cpu_s": round(sum(i["cpu_s"] for i in items), 2),
        "load_start": load0, "load_end": _loadavg(),
        "load_max_1min": max(l[0] for l in loads) if loads and loads[0] else None,
        "load_mean_1min": round(sum(l[0] for l in loads) / len(loads), 2) if loads and loads[0] else None,
        "lines": str(lines) if lines is not None else None, "colour": str(colour) if colour is not None else None,
        "tables": list(tables), "limit": limit, "failed": sum(1 for i in items if i["error"]),
    }
    built = build_tables(config, items, metrics, skipped, tables)
    return EvalResult(config, built, items, skipped, run)


def _loadavg():
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def build_tables(config: EvalConfig, items, metrics, skipped, tables=TABLES) -> dict[str, Table]:
    """Assemble the tables from the images' results (failed images are left out)."""
    from mcdf.pluginmanager import default_registry

    registry = default_registry()
    hib = {m: bool(registry.get("quality_metric", m).attributes.get("higher_is_better", True)) for m in metrics}
    metrics = list(metrics)
    specs = [r["spec"] for r in line_rows(config, tables)] + (colour_rows(config) if 3 in tables else [])
    rows = {(s.table, s.key): Row(s.key, s.group, s.method, s.setting) for s in specs}
    for item in items:
        if item["error"]:
            continue
        for (table, key), values in item["values"].items():
            if (table, key) in rows:
                rows[(table, key)].values[item["image"]] = values
    n, fs, small = config.input_size, config.field_size, config.small_field_size
    info = {
        "table1": (f"Table 1: DF, SDF and RelSDF, {fs}x{fs} fields, cutoff 0.5, against the input raster",
                   f"Line art: fields from the {n}x{n} input (SVGs rasterised at {n}; rasters as they are), rendered "
                   f"at the input's size over white, compared with the input over white. DF is drawn at a fixed "
                   f"cutoff standing in for 0.5 ({config.df_cutoff_for(fs):g}), as in the paper."),
        "table2": (f"Table 2: cutoffs above 0.5 at {fs}x{fs}, and {small}x{small} fields at 0.5",
                   "As Table 1. Thinner lines: cutoffs " + ", ".join(f"{LABELS[m]} {c:g}" for m, c in config.thin_cutoffs)
                   + f". Smaller fields: {small}x{small} at 0.5 (DF {config.df_cutoff_for(small):g})."),
        "table3": (f"Table 3: RelSDF + RegSDF at {fs}x{fs} against rasters, magnified "
                   + " and ".join(f"{z}x" for z in config.zooms) + ", against the SVG",
                   f"Colour: the SVG rasterised at {n} is the input; fields {fs}x{fs} with the encoder's calibrated "
                   f"cutoff; the {n} raster and a raster of the same bytes as three RGBA8 {fs}x{fs} textures are "
                   f"magnified bilinearly; all compared over white with the SVG rasterised at the magnified size. "
                   + (f"Zooms above 2x are measured on the {config.windows} most detailed {config.window}x"
                      f"{config.window} windows of each input (the paper's zoomed patches), per image the mean "
                      f"over its windows." if config.windows else "")),
    }
    out = {}
    for key in ("table1", "table2", "table3"):
        if int(key[-1]) not in tables:
            continue
        title, caption = info[key]
        table_rows = [r for (t, _), r in rows.items() if t == key]
        out[key] = Table(key, title, caption, metrics, hib, table_rows, dict(skipped))
    return out
