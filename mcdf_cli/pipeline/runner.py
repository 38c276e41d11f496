"""Running a pipeline: plan, run the items on an executor, write the summary."""

from __future__ import annotations

import json
import os
import time
from datetime import datetime, timezone
from typing import Any, Callable, Mapping

from mcdf import __version__
from mcdf.atomic import atomic_write_bytes
from mcdf.errors import McdfError
from mcdf.pipeline.config import load_config, parse_config
from mcdf.pipeline.executors import run_dask, run_pool
from mcdf.pipeline.item import process_item
from mcdf.pipeline.parts import cache_path
from mcdf.pipeline.planning import Plan, WorkItem, plan, remove_stale_temporaries, stamp_path
from mcdf.pipeline.progress import Progress
from mcdf.pipeline.schema import EXECUTORS, STEPS, SUMMARY_NAME, ConfigError, PipelineConfig
from mcdf.pipeline.sheets import build_sheet
from mcdf.stages import StageRegistry


def run(config: PipelineConfig | Mapping | str | os.PathLike, *, executor: str | None = None,
        workers: int | None = None, address: str | None = None, progress: bool | None = None,
        force: bool = False, registry: StageRegistry | None = None,
        report: Callable[[str], None] | None = None) -> dict:
    """Run a pipeline; returns the summary (also written to ``OUT/summary.json`` unless switched off).

    Parameters
    ----------
    config : PipelineConfig, mapping or path
        A validated config, config data (paths relative to the working directory) or a
        TOML file.
    executor, workers, address, progress
        Override ``[run]``.
    force : bool
        Run items that are up to date too.
    registry : StageRegistry, optional
        Stages to use (default: the installed plugins); only with ``executor='inprocess'``.
    report : callable, optional
        Called with one line per warning or failure as they happen (the CLI prints them).

    Raises
    ------
    ConfigError
        The config is invalid (nothing has run).
    """
    if not isinstance(config, PipelineConfig):
        config = (parse_config(config, registry=registry) if isinstance(config, Mapping)
                  else load_config(config, registry=registry))
    kind = executor or config.run.executor
    if kind not in EXECUTORS:
        raise ConfigError(f"must be one of {', '.join(EXECUTORS)}, got {kind!r}", key="run.executor",
                          source=config.source)
    if registry is not None and kind != "inprocess":
        raise ValueError("a custom registry cannot be sent to worker processes; use executor='inprocess'")
    workers = config.run.workers if workers is None else workers
    address = address or config.run.address
    show = config.run.progress if progress is None else progress
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    the_plan = plan(config, force=force, registry=registry)
    # A killed run leaves hidden temporaries (never partial outputs): remove those of this batch's targets.
    remove_stale_temporaries([config.output.dir / SUMMARY_NAME] + [
        path for item in the_plan.items
        for path in (stamp_path(config.output.dir, item.name), config.output.dir / cache_path(item.name),
                     *(config.output.dir / rel for rel in config.outputs(item.name)))]
        + [config.output.dir / rel for atlas in config.output.atlases for rel in atlas.filenames()])
    planned_s = time.perf_counter() - t0
    results: dict[int, dict] = {}
    bar = Progress(len(the_plan.todo), enabled=bool(show))
    say = bar.wrap(report)

    def finished(item: WorkItem, result: dict) -> None:
        results[item.index] = result
        for warning in result.get("warnings", []):
            say(f"mcdf: warning: {item.source}: {warning}")
        if result["status"] == "failed":
            say(f"mcdf: error: {result['error']}")
        bar.advance()

    interrupted = False
    run_t0 = time.perf_counter()
    details: dict[str, Any] = {"kind": kind}
    try:
        if the_plan.todo and kind == "process":  # the bar's thread starts once the workers are forked
            details["workers"] = run_pool(the_plan.todo, config, workers, finished, progress=bar)
        elif the_plan.todo:
            with bar:
                if kind == "inprocess":
                    details["workers"] = 1
                    for item in the_plan.todo:
                        finished(item, process_item(item, config, registry))
                else:
                    details.update(run_dask(the_plan.todo, config, address, workers, finished))
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        summary = summary_of(the_plan, results, details, started, planned_s, time.perf_counter() - run_t0,
                           time.perf_counter() - t0, interrupted)
        if config.output.atlases and not interrupted:
            summary["atlases"] = [build_sheet(config, atlas, summary["items"], registry)
                                  for atlas in config.output.atlases]
            for sheet in summary["atlases"]:
                if sheet["status"] == "failed":
                    say(f"mcdf: error: {sheet['error']}")
                    summary["counts"]["failed_atlases"] = summary["counts"].get("failed_atlases", 0) + 1
        summary_error = _write_summary(config, summary) if config.output.summary else None
    if summary_error:
        # After the items' own outputs: they are written and stamped, only the summary is missing.
        error = SummaryWriteError(summary_error)
        error.summary = summary
        raise error
    return summary


class SummaryWriteError(McdfError):
    """``summary.json`` could not be written (a read-only or full output folder); ``.summary`` holds it."""

    summary: dict = {}


def _write_summary(config: PipelineConfig, summary: dict) -> str | None:
    """Write ``OUT/summary.json`` atomically; the one-line reason it could not be written, or None."""
    path = config.output.dir / SUMMARY_NAME
    try:
        config.output.dir.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, json.dumps(summary, indent=2).encode())
    except OSError as exc:
        return f"{path}: cannot write the summary ({exc.strerror or exc})"
    return None


def summary_of(the_plan: Plan, results: dict, executor: dict, started, planned_s, run_s, wall_s, interrupted) -> dict:
    config = the_plan.config
    items = []
    skipped = {item.index for item in the_plan.skipped}
    for item in the_plan.items:
        if item.index in results:
            items.append(results[item.index])
        elif item.index in skipped:
            stamp = the_plan.stamps.get(item.name, {})
            items.append({"input": item.source, "name": item.name, "status": "skipped",
                          "reason": "up to date", "outputs": stamp.get("outputs", config.outputs(item.name)),
                          "metrics": stamp.get("metrics", {}), "warnings": stamp.get("warnings", [])})
        else:
            items.append({"input": item.source, "name": item.name, "status": "not run"})
    done = [r for r in items if r["status"] == "done"]
    failed = [r for r in items if r["status"] == "failed"]
    totals = {step: round(sum(r.get("timings_s", {}).get(step, 0.0) for r in items), 6) for step in STEPS}
    cpu_s = round(sum(r.get("cpu_s", 0.0) for r in items if r["status"] in ("done", "failed")), 3)
    metric_means = {}
    for name in config.output.metrics:
        values = [r["metrics"][name] for r in items if isinstance(r.get("metrics", {}).get(name), float)]
        if values:
            metric_means[name] = sum(values) / len(values)
    return {
        "mcdf": __version__,
        "config": str(config.source.resolve()) if config.source else None,
        "output_dir": str(config.output.dir),
        "started": started.isoformat(timespec="seconds"),
        "wall_s": round(wall_s, 3),
        "plan_s": round(planned_s, 3),
        "run_s": round(run_s, 3),
        "interrupted": interrupted,
        "executor": executor,
        "counts": {"inputs": len(items), "done": len(done), "skipped": len(the_plan.skipped), "failed": len(failed),
                   "not_run": sum(r["status"] == "not run" for r in items)},
        "items_per_s": round(len(done) / run_s, 3) if done and run_s > 0 else None,
        "totals_s": totals,
        "cpu_s": cpu_s,
        "mean_s": {step: round(totals[step] / len(done), 6) for step in STEPS} if done else {},
        "metrics_mean": metric_means,
        "skipped": [item.name for item in the_plan.skipped],
        "failed": [{"input": r["input"], "name": r["name"], "step": r.get("step"), "error": r.get("error")}
                   for r in failed],
        "settings_sha256": the_plan.settings_digest,
        "items": items,
    }
