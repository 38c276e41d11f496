"""``mcdf pipeline run|check CONFIG.toml``: click commands over :mod:`mcdf.pipeline`.

Exit status: 0 on success, 1 when some items failed, 2 for an invalid config (every error
found, one a line) or usage, 130 when interrupted (re-run to resume).
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from mcdf.cli.common import CONTEXT, UserError, echo
from mcdf.errors import McdfError
from mcdf.pipeline.schema import EXECUTORS, SUMMARY_NAME


def _fail(exc: McdfError) -> UserError:
    """The error to raise for ``exc``: a config's several errors are printed one a line, the last raised."""
    lines = getattr(exc, "lines", None) or [str(exc)]
    for line in lines[:-1]:
        echo(f"mcdf: error: {line}", err=True)
    return UserError(lines[-1])


def _load(path: Path):
    from mcdf import pipeline as pl

    try:
        config = pl.load_config(path)
    except McdfError as exc:
        raise _fail(exc) from None
    for line in config.warnings:  # deprecated keys: one line each, the run goes on
        echo(f"mcdf: warning: {line}", err=True)
    return config


@click.group(name="pipeline", context_settings=CONTEXT)
def pipeline_group():
    """Run batches described by a TOML config (inputs, stages, outputs).

    \b
    Smallest config:
      [input]
      paths = ["sprites/*.png"]
      [output]
      dir = "out"
    Every key, with its default: examples/pipeline.toml.
    """


@pipeline_group.command(name="run", context_settings=CONTEXT)
@click.argument("config", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--force", is_flag=True, help="Redo every item, even those whose outputs are up to date.")
@click.option("--executor", type=click.Choice(EXECUTORS), help="Override [run] executor.")
@click.option("--workers", type=click.IntRange(0, 4096), help="Override [run] workers (0: one per core).")
@click.option("--address", help="Dask scheduler address (with --executor dask).")
@click.option("--progress/--no-progress", default=None,
              help="Show a progress bar [default: [run] progress, else only on a terminal].")
@click.option("-v", "--verbose", is_flag=True, help="Print a line per finished item.")
def run_command(config, force, executor, workers, address, progress, verbose):
    """Validate CONFIG, then encode, render, export and measure every input that is not up to date.

    \b
    Examples:
      mcdf pipeline run examples/pipeline.toml
      mcdf pipeline run batch.toml --executor inprocess --force
      mcdf pipeline run batch.toml --executor dask --address tcp://scheduler:8786
    """
    if executor in (None, "process"):
        # The pool's fork server imports numpy, OpenCV and the encoder while this process loads
        # the config and plans (a config that runs in process, or has nothing to do, leaves it idle);
        # none where mcdf.cli.main has made this process the workers' parent (prepare_pool).
        from mcdf.pipeline.executors import start_pool_server

        start_pool_server()
    from mcdf import pipeline as pl

    cfg = _load(config)
    if progress is None:
        progress = cfg.run.progress if cfg.run.progress is not None else sys.stderr.isatty()
    try:
        summary = pl.run(cfg, executor=executor, workers=workers, address=address, progress=progress,
                         force=force, report=lambda line: echo(line, err=True))
    except KeyboardInterrupt:
        echo("mcdf: interrupted; run the same command again to resume", err=True)
        sys.exit(130)
    except McdfError as exc:
        raise _fail(exc) from None
    if verbose:
        for item in summary["items"]:
            if item["status"] == "done":
                echo(f"{item['input']} -> {', '.join(item['outputs'])}")
    counts = summary["counts"]
    rate = f" ({summary['items_per_s']:.1f} items/s)" if summary.get("items_per_s") else ""
    where = f"; summary -> {cfg.output.dir / SUMMARY_NAME}" if cfg.output.summary else ""
    echo(f"{counts['done']} done, {counts['skipped']} up to date, {counts['failed']} failed "
         f"in {summary['wall_s']:.1f} s{rate} -> {cfg.output.dir}{where}")
    for sheet in summary.get("atlases", []):
        if sheet["status"] == "done":
            left = f", left out: {', '.join(sheet['left_out'])}" if sheet["left_out"] else ""
            echo(f"atlas {sheet['name']}: {sheet['frames']} frames, {sheet['size'][0]}x{sheet['size'][1]} texels "
                 f"-> {', '.join(sheet['outputs'])}{left}")
    if counts["failed"]:
        echo(f"mcdf: {counts['failed']} of {counts['inputs']} inputs failed", err=True)
    if counts.get("failed_atlases"):
        echo(f"mcdf: {counts['failed_atlases']} of {len(summary['atlases'])} atlases failed", err=True)
    if counts["failed"] or counts.get("failed_atlases"):
        sys.exit(1)


@pipeline_group.command(name="check", context_settings=CONTEXT)
@click.argument("config", type=click.Path(path_type=Path, dir_okay=False))
def check_command(config):
    """Validate CONFIG, try its stages, and show what a run would do.

    Beyond the names and values, every configured stage, the renderer, each quality metric
    and each exporter runs once on a tiny synthetic sprite (in a temporary folder): one that
    cannot run (a missing package, a broken plugin) is an error naming it. Nothing is written.

    \b
    Examples:
      mcdf pipeline check examples/pipeline.toml
    """
    from mcdf import pipeline as pl

    cfg = _load(config)
    try:
        pl.check_stages(cfg)  # every stage, renderer, metric and exporter runs on a tiny sprite
        the_plan = pl.plan(cfg)
    except McdfError as exc:
        raise _fail(exc) from None
    echo(describe_config(cfg, the_plan))


def describe_config(cfg, the_plan=None) -> str:
    """A few lines saying what a config does."""
    st, enc = cfg.stages, cfg.encode
    lines = [f"{cfg.source or 'config'}: OK"]
    n = len(cfg.input.files)
    todo = f" ({len(the_plan.todo)} to run, {len(the_plan.skipped)} up to date)" if the_plan else ""
    lines.append(f"  inputs:  {n} file{'s' * (n != 1)}{todo}")
    stages = [f"{s.kind}={s.name}" + (f"{s.params}" if s.params else "") for s in st.all()]
    lines.append(f"  stages:  {' '.join(stages)}")
    cutoff = "calibrated" if enc.cutoff is None else f"{enc.cutoff:g}"
    metric = enc.outline_metric + (f" (b {enc.relsdf_base:g}, r {enc.relsdf_rate:g})"
                                   if enc.outline_metric == "relsdf" else "")
    lines.append(f"  encode:  size {enc.size}, outline {metric}, spread {enc.spread:g}, reach {enc.reach:g}, "
                 f"cutoff {cutoff}, {enc.bits}-bit, inputs at {cfg.input_size}")
    outs = ["NAME.mcdf"] if cfg.output.mcdf else []
    for r in cfg.output.renders:
        bg = "transparent" if r.background is None else "#" + "".join(f"{v:02x}" for v in r.background[: 3 + (r.background[3] < 255)])
        outs.append(f"{r.filename('NAME')} (over {bg})")
    for e in cfg.output.exports:
        outs.append(f"{e.filename('NAME')}{'/' if e.is_folder else ''} ({e.format}"
                    + (f", layout {e.layout})" if e.layout else ")"))
    if cfg.output.metrics:
        outs.append(f"metrics {', '.join(cfg.output.metrics)}")
    if cfg.output.summary:
        outs.append(SUMMARY_NAME)
    lines.append(f"  outputs: {cfg.output.dir}: {', '.join(outs)}")
    run = cfg.run
    from mcdf.pipeline.executors import cpu_count

    workers = run.workers or cpu_count()
    how = {"process": f"process pool, {workers} workers", "inprocess": "in-process",
           "dask": f"dask at {run.address or 'a local cluster'}"}[run.executor]
    lines.append(f"  run:     {how}")
    return "\n".join(lines)
