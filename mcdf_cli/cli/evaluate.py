"""``mcdf eval``: reproduce the paper's Tables 1-3 (a thin layer over :mod:`mcdf.evaluation`).

Exit status: 0 when every image was evaluated, 1 when some failed (reported, the rest
go on), 2 on bad usage or when there is nothing to evaluate.
"""

from __future__ import annotations

import sys
from pathlib import Path

import os

import click

from mcdf.cli.common import CONTEXT, UserError as UsageError, echo
from mcdf.errors import McdfError

#: Names of the tables, metrics and outline methods, as :mod:`mcdf.evaluation` has them (a test keeps them
#: equal): here so that ``mcdf eval --help`` needs no numpy.
TABLES = (1, 2, 3)
OUTLINE_METHODS = ("df", "sdf", "relsdf")
DEFAULT_METRICS = ("lpips", "psnr", "ssim", "flip")
DEFAULT_THIN_CUTOFFS = (("df", 0.75), ("sdf", 0.515), ("relsdf", 0.65))


def default_data() -> Path:
    """Where ``mcdf eval`` looks for data when no folder is given: ``$MCDF_DATA``, else
    ``../shared/data/openmoji`` from the current folder (the repository root of a checkout)."""
    return Path(os.environ.get("MCDF_DATA") or Path("..") / "shared" / "data" / "openmoji")


def _int_list(text: str, what: str, allowed=None) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(f"{what}: {text!r} is not a comma-separated list of integers") from None
    if not values or (allowed is not None and not set(values) <= set(allowed)):
        raise UsageError(f"{what}: {text!r}: choose from {','.join(map(str, allowed or ()))}")
    return values


def _cutoffs(text: str, what: str, keys_are_sizes: bool) -> tuple:
    """'df=0.75,sdf=0.515' (or '256=0.57,128=0.785') to ((key, value), ...)."""
    pairs = []
    for part in text.split(","):
        key, sep, value = (p.strip() for p in part.partition("="))
        try:
            if not sep:
                raise ValueError
            number = float(value)
            if not 0.0 <= number <= 1.0:
                raise ValueError
            if keys_are_sizes:
                key = int(key)
            elif key not in OUTLINE_METHODS:
                raise ValueError
        except ValueError:
            example = "256=0.57,128=0.785" if keys_are_sizes else "df=0.75,sdf=0.515,relsdf=0.65"
            raise UsageError(f"{what}: {part!r} is not KEY=CUTOFF with a cutoff in 0..1 (for example {example})") from None
        pairs.append((key, number))
    return tuple(pairs)


@click.command(name="eval", context_settings=CONTEXT)
@click.option("--tables", default="1,2,3", show_default=True, help="Which of the paper's tables to reproduce.")
@click.option("--lines", "lines_dir", type=click.Path(path_type=Path, file_okay=False),
              help="Folder of line-art SVGs or rasters for Tables 1-2 [default: $MCDF_DATA/black, else "
                   "../shared/data/openmoji/black from the current folder].")
@click.option("--colour", "colour_dir", type=click.Path(path_type=Path, file_okay=False),
              help="Folder of colour SVGs for Table 3 [default: $MCDF_DATA/color, else ../shared/data/openmoji/color].")
@click.option("-o", "--output", "--out", "out", type=click.Path(path_type=Path, file_okay=False),
              default=Path("out/eval"), show_default=True,
              help="Folder for the tables (Markdown, CSV, JSON), report.html and contact-sheet.png (--out: old name).")
@click.option("--limit", type=click.IntRange(1, None), help="Only the first N images of each folder.")
@click.option("--workers", "-j", "--jobs", "jobs", type=click.IntRange(1, 256),
              help="Worker processes [default: one per core] (-j/--jobs: old names).")
@click.option("--input-size", default=512, show_default=True, type=click.IntRange(8, 8192),
              help="Longest side SVGs are rasterised at (the input raster).")
@click.option("--field-size", default=256, show_default=True, type=click.IntRange(4, 8192),
              help="Field size of Tables 1, 2 (left) and 3.")
@click.option("--small-field-size", default=128, show_default=True, type=click.IntRange(4, 8192),
              help="Field size of Table 2 (right).")
@click.option("--df-cutoff", metavar="C|SIZE=C,...",
              help="DF's fixed cutoff standing in for 0.5, for every field size or per size "
                   "[default: the DF level at a typical line's edge: 0.57 at 256, 0.785 at 128].")
@click.option("--thin-cutoffs", default="df=0.75,sdf=0.515,relsdf=0.65", show_default=True,
              help="Table 2's cutoffs above 0.5.")
@click.option("--zooms", default="2,4", show_default=True, help="Table 3's magnifications.")
@click.option("--windows", default=2, show_default=True, type=click.IntRange(0, 64),
              help="Zooms above 2x are measured on this many most-detailed windows per image (0: whole image).")
@click.option("--window", default=128, show_default=True, type=click.IntRange(8, 8192),
              help="Side of those windows, in input pixels.")
@click.option("--metrics", default=",".join(DEFAULT_METRICS), show_default=True,
              help="Quality-metric stages; unavailable ones (LPIPS without its weights) are listed as skipped.")
@click.option("--no-report", is_flag=True, help="Write only the tables (no report.html, no contact sheet).")
@click.option("-q", "--quiet", is_flag=True, help="No progress lines.")
def eval_command(tables, lines_dir, colour_dir, out, limit, jobs, input_size, field_size, small_field_size,
                 df_cutoff, thin_cutoffs, zooms, windows, window, metrics, no_report, quiet):
    """Reproduce the paper's Tables 1-3 and show the results as pictures.

    \b
    Table 1: DF, SDF and RelSDF fields at 256x256, cutoff 0.5, vs the 512 input (line art).
    Table 2: cutoffs above 0.5 at 256, and 128x128 fields at 0.5 (line art).
    Table 3: RelSDF + RegSDF at 256 vs the 512 raster and an equal-bytes raster, magnified
             2x and 4x, vs the SVG rasterised at that size (colour SVGs).
    Each table is printed and written as Markdown, CSV and JSON (means and per-image
    values); OUT/report.html shows every image's renders, crops and FLIP error maps.

    \b
    Examples:
      mcdf eval                                   # the shared OpenMoji set, all tables
      mcdf eval --tables 1 --limit 4 --output out/quick
      mcdf eval --lines sprites/ --tables 1,2 --df-cutoff 256=0.6,128=0.8
    """
    from mcdf import evaluation

    wanted = _int_list(tables, "--tables", TABLES)
    zoom_list = _int_list(zooms, "--zooms")
    if any(z < 1 or z > 16 for z in zoom_list):
        raise UsageError(f"--zooms: {zooms!r}: magnifications must lie in 1..16")
    df_single, df_sizes = None, ()
    if df_cutoff:
        if "=" in df_cutoff:
            df_sizes = _cutoffs(df_cutoff, "--df-cutoff", True)
        else:
            try:
                df_single = float(df_cutoff)
                if not 0.0 <= df_single <= 1.0:
                    raise ValueError
            except ValueError:
                raise UsageError(f"--df-cutoff: {df_cutoff!r} is not a cutoff in 0..1 or SIZE=C,...") from None
    thin = dict(_cutoffs(thin_cutoffs, "--thin-cutoffs", False))
    thin = tuple((m, thin.get(m, dict(DEFAULT_THIN_CUTOFFS)[m])) for m in OUTLINE_METHODS)
    metric_list = tuple(m.strip() for m in metrics.split(",") if m.strip())
    if not metric_list:
        raise UsageError("--metrics: give at least one metric")

    def folder(given: Path | None, default: Path, what: str, needed: bool) -> Path | None:
        if not needed:
            return None
        if given is not None:
            if not given.is_dir():
                raise UsageError(f"{what} {given}: no such folder")
            return given
        if default.is_dir():
            return default
        raise UsageError(f"no {what} folder given and the default {default} is not there (give {what} or set MCDF_DATA)")

    lines = folder(lines_dir, default_data() / "black", "--lines", bool({1, 2} & set(wanted)))
    colour = folder(colour_dir, default_data() / "color", "--colour", 3 in wanted)
    for path in filter(None, (lines, colour)):
        if not evaluation.list_inputs(path, 1):
            raise UsageError(f"{path}: no SVG or raster images in this folder")
    config = evaluation.EvalConfig(
        input_size=input_size, field_size=field_size, small_field_size=small_field_size, df_cutoff=df_single,
        df_cutoffs=df_sizes, thin_cutoffs=thin, zooms=zoom_list, windows=windows, window=window,
        metrics=metric_list, report=not no_report)

    def progress(item, done, total):
        if quiet:
            return
        state = f"FAILED: {item['error']}" if item["error"] else f"{item['wall_s']:.1f} s"
        echo(f"[{done}/{total}] {item['kind']} {item['image']} {state}", err=True)

    try:
        result = evaluation.run_evaluation(config, lines=lines, colour=colour, tables=wanted, limit=limit, jobs=jobs,
                                           progress=progress)
        written = evaluation.write_outputs(result, out)
    except (McdfError, OSError) as exc:
        raise UsageError(str(exc)) from None
    for table in result.tables.values():
        echo("")
        echo(evaluation.table_text(table))
    echo("")
    echo(evaluation.run_summary(result))
    for name, reason in result.skipped_metrics.items():
        echo(f"skipped metric {name}: {reason}")
    for item in result.failed:
        echo(f"mcdf: error: {item['path']}: {item['error']}", err=True)
    echo(f"wrote {len(written)} files to {out}/ (report: {out / 'report.html'})" if not no_report
               else f"wrote {len(written)} files to {out}/")
    if result.failed:
        echo(f"mcdf: {len(result.failed)} of {result.run['images']} images failed", err=True)
        sys.exit(1)
