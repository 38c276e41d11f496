"""``mcdf pipeline run|check CONFIG.toml`` and ``mcdf plugins list``: click commands over :mod:`mcdf.pipeline`.

Exit status: 0 on success, 1 when some items failed, 2 for an invalid config or usage,
130 when interrupted (re-run to resume).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from mcdf import pipeline as pl
from mcdf.errors import McdfError

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


class ConfigUsageError(click.ClickException):
    """A one-line error with exit status 2 (as ``mcdf.cli.UserError``)."""

    exit_code = 2

    def show(self, file=None):
        click.echo(f"mcdf: error: {self.format_message()}", err=True)


def _load(path: Path) -> pl.PipelineConfig:
    try:
        return pl.load_config(path)
    except McdfError as exc:
        raise ConfigUsageError(str(exc)) from None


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
@click.option("--executor", type=click.Choice(pl.EXECUTORS), help="Override [run] executor.")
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
    cfg = _load(config)
    if progress is None:
        progress = cfg.run.progress if cfg.run.progress is not None else sys.stderr.isatty()
    try:
        summary = pl.run(cfg, executor=executor, workers=workers, address=address, progress=progress,
                         force=force, report=lambda line: click.echo(line, err=True))
    except KeyboardInterrupt:
        click.echo("mcdf: interrupted; run the same command again to resume", err=True)
        sys.exit(130)
    except McdfError as exc:
        raise ConfigUsageError(str(exc)) from None
    if verbose:
        for item in summary["items"]:
            if item["status"] == "done":
                click.echo(f"{item['input']} -> {', '.join(item['outputs'])}")
    counts = summary["counts"]
    rate = f" ({summary['items_per_s']:.1f} items/s)" if summary.get("items_per_s") else ""
    where = f"; summary -> {cfg.output.dir / pl.SUMMARY_NAME}" if cfg.output.summary else ""
    click.echo(f"{counts['done']} done, {counts['skipped']} up to date, {counts['failed']} failed "
               f"in {summary['wall_s']:.1f} s{rate} -> {cfg.output.dir}{where}")
    if counts["failed"]:
        click.echo(f"mcdf: {counts['failed']} of {counts['inputs']} inputs failed", err=True)
        sys.exit(1)


@pipeline_group.command(name="check", context_settings=CONTEXT)
@click.argument("config", type=click.Path(path_type=Path, dir_okay=False))
def check_command(config):
    """Validate CONFIG and show what a run would do, without running anything.

    \b
    Examples:
      mcdf pipeline check examples/pipeline.toml
    """
    cfg = _load(config)
    try:
        the_plan = pl.plan(cfg)
    except McdfError as exc:
        raise ConfigUsageError(str(exc)) from None
    click.echo(describe_config(cfg, the_plan))


def describe_config(cfg: pl.PipelineConfig, the_plan: pl.Plan | None = None) -> str:
    """A few lines saying what a config does."""
    st, enc = cfg.stages, cfg.encode
    lines = [f"{cfg.source or 'config'}: OK"]
    n = len(cfg.input.files)
    todo = f" ({len(the_plan.todo)} to run, {len(the_plan.skipped)} up to date)" if the_plan else ""
    lines.append(f"  inputs:  {n} file{'s' * (n != 1)}{todo}")
    stages = [f"{s.kind}={s.name}" + (f"{s.params}" if s.params and s.kind != "field_metric" else "")
              for s in st.all()]
    lines.append(f"  stages:  {' '.join(stages)}")
    cutoff = "calibrated" if enc.cutoff is None else f"{enc.cutoff:g}"
    lines.append(f"  encode:  size {enc.size}, spread {enc.spread:g}, reach {enc.reach:g}, cutoff {cutoff}, "
                 f"{enc.bits}-bit, SVG at {cfg.svg_size}")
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
        outs.append(pl.SUMMARY_NAME)
    lines.append(f"  outputs: {cfg.output.dir}: {', '.join(outs)}")
    run = cfg.run
    workers = run.workers or pl._cpu_count()
    how = {"process": f"process pool, {workers} workers", "inprocess": "in-process",
           "dask": f"dask at {run.address or 'a local cluster'}"}[run.executor]
    lines.append(f"  run:     {how}")
    return "\n".join(lines)


@click.group(name="plugins", context_settings=CONTEXT)
def plugins_group():
    """The installed plugins and the stages they register."""


@plugins_group.command(name="list", context_settings=CONTEXT)
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of a table.")
def list_command(as_json):
    """List every registered stage: kind, name, plugin, distribution, version, description.

    \b
    Examples:
      mcdf plugins list
      mcdf plugins list --json | jq '.[] | select(.kind == "flatten")'
    """
    from mcdf.pluginmanager import build_registry, make_plugin_manager

    try:
        pm = make_plugin_manager()
        registry = build_registry(pm)
    except McdfError as exc:
        raise ConfigUsageError(str(exc)) from None
    rows = []
    for stage in registry.all():
        info = pm.mcdf_plugin_info.get(stage.plugin)
        rows.append({"kind": stage.kind, "name": stage.name, "plugin": stage.plugin,
                     "distribution": info.distribution if info else None,
                     "version": info.version if info else None, "description": stage.description})
    if as_json:
        click.echo(json.dumps(rows, indent=2))
        return
    header = ("KIND", "NAME", "PLUGIN", "DISTRIBUTION", "VERSION", "DESCRIPTION")
    table = [header] + [(r["kind"], r["name"], r["plugin"], r["distribution"] or "-", r["version"] or "-",
                         r["description"]) for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(header) - 1)]
    for row in table:
        click.echo("  ".join(cell.ljust(w) for cell, w in zip(row, widths)) + "  " + row[-1])
