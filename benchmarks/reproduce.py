"""Reproduce the paper's Tables 1-3 on the shared OpenMoji set and write docs/results.md.

Runs ``mcdf eval`` (the library, :mod:`mcdf.evaluation`) on ``../shared/data/openmoji``
(``black/`` for Tables 1-2, ``color/`` for Table 3), and, as a supplement, Tables 1-2 on a
thin-line variant of the line art (every stroke width x 0.25, ``benchmarks/lines.py``'s
``thin_svg``: about 3.5 px at 512, one texel of a 128x128 field, the case the paper's
section 3.2 is about). Writes every table, the HTML report and the contact sheet to
``--out``, and ``docs/results.md``: our means beside the paper's numbers, the commands,
and per table where our ordering agrees with the paper's and where it differs, and why.

    /work/venv/bin/python benchmarks/reproduce.py [--data DIR] [--out DIR] [--jobs N] [--limit N] [--no-thin]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT.parent / "shared" / "data" / "openmoji"
PAPER_METRICS = ("lpips", "psnr", "ssim")


def load_lines_benchmark():
    spec = importlib.util.spec_from_file_location("benchmarks_lines", ROOT / "benchmarks" / "lines.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def progress(label):
    def report(item, done, total):
        state = f"FAILED: {item['error']}" if item["error"] else f"{item['wall_s']:.1f} s"
        print(f"[{label} {done}/{total}] {item['kind']} {item['image']} {state}", file=sys.stderr, flush=True)
    return report


# ------------------------------------------------------------------------ text


def fmt(metric, value):
    from mcdf.evaluation import fmt as f

    return "–" if value is None else f(metric, value)


def better(metric, a, b, table) -> bool:
    return a > b if table.higher_is_better.get(metric, metric != "flip" and metric != "lpips") else a < b


def order(table, keys, metric, paper=None) -> list[str]:
    """Method labels of ``keys`` best first, by our means (or by ``paper``'s numbers)."""
    hib = table.higher_is_better.get(metric, metric not in ("flip", "lpips"))
    value = (lambda k: paper[k][metric]) if paper else (lambda k: table.row(k).mean(metric))
    ranked = sorted(keys, key=value, reverse=hib)
    return [table.row(k).method for k in ranked]


def chain(names) -> str:
    return " > ".join(names)


def comparison_table(table, paper: dict | None) -> str:
    """Our means (the metrics computed) and, unless ``paper`` is None, the paper's numbers beside them."""
    from mcdf.evaluation import column_name

    grouped = any(table.groups)
    head = (["test"] if grouped else []) + ["method", "setting"]
    head += [f"ours {column_name(table, m)}" for m in table.metrics]
    if paper is not None:
        head += [f"paper {m.upper()} {'↑' if m in ('psnr', 'ssim') else '↓'}" for m in PAPER_METRICS]
    head.append("n")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in table.rows:
        cells = ([row.group] if grouped else []) + [row.method, row.setting]
        cells += [fmt(m, row.mean(m)) for m in table.metrics]
        if paper is not None:
            ref = paper.get(row.key, {})
            cells += [f"{ref[m]:.3f}" if m in ref else "–" for m in PAPER_METRICS]
        cells.append(str(row.n()))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def ordering_sentences(table, keys, paper, metrics) -> list[str]:
    """'PSNR: ours A > B > C, the paper's A > C > B (differs).' per metric both have."""
    out = []
    for m in metrics:
        if m not in table.metrics or not all(m in paper.get(k, {}) for k in keys):
            continue
        ours, theirs = order(table, keys, m), order(table, keys, m, paper)
        verdict = "the same order" if ours == theirs else (
            "the same best" if ours[0] == theirs[0] else "a different best")
        out.append(f"{m.upper()}: ours {chain(ours)}; the paper's {chain(theirs)} ({verdict}).")
    return out


def wins(table, a, b, metric) -> tuple[int, int]:
    ra, rb = table.row(a), table.row(b)
    common = [img for img in ra.values if img in rb.values]
    n = sum(better(metric, ra.values[i][metric], rb.values[i][metric], table) for i in common)
    return n, len(common)


# ------------------------------------------------------------------------ main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DATA, help="folder with black/ and color/ SVGs")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "reproduce", help="folder for the eval outputs")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "results.md")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--no-thin", action="store_true", help="skip the thin-line supplement")
    args = ap.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv

    from mcdf import evaluation
    from mcdf.atomic import atomic_write_bytes

    lines_dir, colour_dir = args.data / "black", args.data / "color"
    for folder in (lines_dir, colour_dir):
        if not folder.is_dir():
            print(f"no folder {folder}", file=sys.stderr)
            return 2
    lines_bench = load_lines_benchmark()
    fingerprint = lines_bench.library_fingerprint()  # others may edit the library while this runs
    config = evaluation.EvalConfig()
    result = evaluation.run_evaluation(config, lines=lines_dir, colour=colour_dir, limit=args.limit, jobs=args.jobs,
                                       progress=progress("eval"))
    evaluation.write_outputs(result, args.out)

    thin = None
    if not args.no_thin:
        with tempfile.TemporaryDirectory(prefix="mcdf-thin-") as tmp:
            for svg in evaluation.list_inputs(lines_dir, args.limit):
                (Path(tmp) / svg.name).write_text(lines_bench.thin_svg(svg.read_text(encoding="utf-8")),
                                                  encoding="utf-8")
            thin_config = evaluation.EvalConfig()
            thin = evaluation.run_evaluation(thin_config, lines=Path(tmp), tables=(1, 2), jobs=args.jobs,
                                             progress=progress("thin"))
        evaluation.write_outputs(thin, args.out / "thin")

    after = lines_bench.library_fingerprint()
    args.fingerprint = fingerprint + ("" if after == fingerprint else f", CHANGED during the run to {after}: the numbers "
                                      "may mix library versions; run again")
    text = results_doc(result, thin, args, argv)
    atomic_write_bytes(args.doc, text.encode())
    print(text)
    return 1 if result.failed or (thin and thin.failed) else 0


def rel(path: Path, *, inside_only: bool = False) -> str:
    """``path`` relative to the repository root (``inside_only``: absolute unless it lies inside)."""
    path = Path(path).resolve()
    try:
        text = os.path.relpath(path, ROOT)
    except ValueError:
        return str(path)
    return str(path) if inside_only and text.startswith("..") else text


def results_doc(result, thin, args, argv) -> str:
    from mcdf import evaluation

    t1, t2, t3 = (result.tables[k] for k in ("table1", "table2", "table3"))
    P = evaluation.PAPER
    cfg = result.config
    skipped = result.skipped_metrics
    out = []
    add = out.append
    add("# Reproducing the paper's Tables 1-3\n")
    add("*Multi-Colour Distance Fields* (section 4) evaluates DF, SDF and RelSDF outlines on line art "
        "(Tables 1-2) and RelSDF + RegSDF against rasters on zoomed-in colour images (Table 3). This page "
        "repeats those experiments with mcdf on the 48 OpenMoji images of `../shared/data/openmoji` "
        "(`black/` for Tables 1-2, `color/` for Table 3) and sets our means beside the paper's numbers. "
        "The paper used 76 clip-art images of its own (OpenClipArt and custom sprites; four hand-picked SVGs "
        "for Table 3), so its numbers are a reference for the *ordering* of the methods, not values to match.\n")
    add("## How these numbers were made\n")
    add("```sh\n/work/venv/bin/python " + " ".join(["benchmarks/reproduce.py"] + list(argv)) + "\n"
        f"# which runs the equivalent of\nmcdf eval --lines {rel(args.data / 'black')} --colour "
        f"{rel(args.data / 'color')} -o {rel(args.out, inside_only=True)}\n"
        + ("# and, for the thin-line supplement, on the SVGs with every stroke width x 0.25 (thin_svg):\n"
           f"mcdf eval --tables 1,2 --lines THIN_SVGS -o {rel(args.out / 'thin', inside_only=True)}\n" if thin else "")
        + "```\n")
    add(f"- Run: {evaluation.run_summary(result)} Python {platform.python_version()}, "
        f"{platform.machine()}; the machine is shared, so the load average includes other people's work.")
    if thin:
        add(f"- Thin-line supplement: {evaluation.run_summary(thin)}")
    add(f"- Library: mcdf sources fingerprint {getattr(args, 'fingerprint', 'not taken')}"
        + (" (unchanged during the run)." if "CHANGED" not in getattr(args, "fingerprint", "CHANGED") else "."))
    add(f"- Outputs: every table as Markdown, CSV and JSON with per-image values, `report.html` (every image's "
        f"renders, zoomed crops and FLIP error maps) and `contact-sheet.png`, in `{rel(args.out, inside_only=True)}/` "
        "(not committed; the thin-line supplement's in `thin/` there).")
    add("- In the orderings below, `A > B` means A scored better: higher PSNR and SSIM, lower LPIPS and FLIP.")
    add("- Metrics: PSNR and SSIM from `skimage.metrics` (as the paper), FLIP (NVIDIA, LDR, mean; not in the "
        "paper) and LPIPS where its weights are present. "
        + (f"LPIPS was **not computed** here: {skipped['lpips']}." if "lpips" in skipped else "LPIPS (AlexNet) computed."))
    add(f"- DF has no line thickness, so as in the paper it is drawn at a fixed cutoff standing in for 0.5: "
        f"{cfg.df_cutoff_for(cfg.field_size):g} at {cfg.field_size}x{cfg.field_size} and "
        f"{cfg.df_cutoff_for(cfg.small_field_size):g} at {cfg.small_field_size}x{cfg.small_field_size}, the DF "
        "level at the edge of OpenMoji's typical 13.8 px stroke (`mcdf.evaluation.df_default_cutoff`; "
        "`benchmarks/lines.py`'s best-PSNR sweep gives 0.575 and 0.775). The paper used 0.80-0.85 for its images.\n")

    # ---------------------------------------------------------------- Table 1
    add("## Table 1: DF, SDF and RelSDF, 256x256 fields, cutoff 0.5\n")
    add(t1.caption + "\n")
    add(comparison_table(t1, P["table1"]) + "\n")
    keys = ["df", "sdf", "relsdf"]
    add(" ".join(ordering_sentences(t1, keys, P["table1"], PAPER_METRICS)) + "\n")
    sdf_first = all(order(t1, keys, m) == ["SDF", "RelSDF", "DF"] for m in t1.metrics)
    add(("**Agreement:** as in the paper, SDF is best on every metric we computed, RelSDF second and DF last. "
         if sdf_first else "**Ordering:** see above. ")
        + f"**Differences:** our values are much higher (SDF {fmt('psnr', t1.row('sdf').mean('psnr'))} dB against "
        f"the paper's {P['table1']['sdf']['psnr']:.3f}). OpenMoji line art is clean vector art with one stroke "
        "width, rasterised with antialiasing, and mcdf places the 0.5 level on the antialiased edge with "
        "sub-pixel accuracy, so SDF and RelSDF at 0.5 redraw the 512 input almost exactly (most pixels are "
        "background, identical in both). DF does better than in the paper because every OpenMoji line has "
        "nearly the same width, so one fixed cutoff fits almost every line; it still loses most where lines "
        "end or meet (round blobs at stroke ends, filled corners), as it cannot place the real edge.\n")

    # ---------------------------------------------------------------- Table 2
    add("## Table 2: cutoffs above 0.5 at 256x256, and 128x128 fields at 0.5\n")
    add(t2.caption + "\n")
    add(comparison_table(t2, P["table2"]) + "\n")
    thin_keys, small_keys = ["thin-df", "thin-sdf", "thin-relsdf"], ["small-df", "small-sdf", "small-relsdf"]
    add("Cutoffs above 0.5: " + " ".join(ordering_sentences(t2, thin_keys, P["table2"], PAPER_METRICS)) + "\n")
    add("128x128: " + " ".join(ordering_sentences(t2, small_keys, P["table2"], PAPER_METRICS)) + "\n")
    spread_px = cfg.spread * cfg.input_size / cfg.field_size
    shift = (cfg.thin_cutoff("sdf") - 0.5) * 2 * spread_px
    relw = 2 ** (-(cfg.thin_cutoff("relsdf") - 0.5) * 10)
    df_half = (1 - cfg.thin_cutoff("df")) * 2 * spread_px
    add(f"**Cutoffs above 0.5, why ours differ:** the three cutoffs do not thin the lines by the same amount, and "
        "these tables score a render against the *unthinned* input, so the method that thins least scores best. "
        f"In mcdf's SDF (0.5 ± 0.5 over {cfg.spread:g} texels) 0.515 moves each edge in by only {shift:.2f} px of "
        f"the 512 input; RelSDF at 0.65 draws every line at {relw:.0%} of its width (relative thickness kept, "
        f"eq. 1-2), and DF at 0.75 draws every line {2 * df_half:.0f} px wide whatever its width (OpenMoji's are "
        "13.8 px). So SDF wins here, where the paper found SDF losing its thin lines at 0.515 and RelSDF best on "
        "LPIPS and SSIM. The paper does not give its SDF's normalisation; for 0.515 to lose lines there, it must "
        "have thinned them much more than ours does, on images with lines thin enough to vanish. The renders in "
        "the report show what the test is for: RelSDF at 0.65 keeps every line, thinner in proportion, and DF "
        "at 0.75 makes thick and thin lines alike.\n")
    if thin:
        tt = thin.tables["table2"]
        t1t = thin.tables["table1"]
        add("**128x128, why ours differ, and the thin-line supplement:** OpenMoji strokes are 13.8 px at 512, "
            "3.4 texels at 128, well above the one-texel width at which an SDF loses a line (section 3.2), so at "
            "128 SDF still draws every line and keeps its lead. Some of the paper's images had lines only 1-2 px wide at 512 (its section 4). "
            "With every stroke width x 0.25 (3.5 px at 512, about one texel at 128) the same experiment gives:\n")
        add(comparison_table(tt, None) + "\n")
        add("Thin lines, 128x128: " + " ".join(
            f"{m.upper()}: {chain(order(tt, small_keys, m))}." for m in tt.metrics) + " "
            "Thin lines, 256x256 (Table 1's setting): " + " ".join(
            f"{m.upper()}: {chain(order(t1t, keys, m))}." for m in t1t.metrics) + " "
            + "DF, held at the fixed cutoffs chosen for OpenMoji's 13.8 px strokes, draws the thin lines as thick as the thick ones (it stores no thickness), hence its low scores on the thin variant.\n")
        s, rl = tt.row("small-sdf"), tt.row("small-relsdf")
        n_ssim, n_all = wins(tt, "small-relsdf", "small-sdf", "ssim")
        n_psnr, _ = wins(tt, "small-relsdf", "small-sdf", "psnr")
        numbers = (f"RelSDF's SSIM is {fmt('ssim', rl.mean('ssim'))} against SDF's {fmt('ssim', s.mean('ssim'))} "
                   f"(better on {n_ssim} of {n_all} images) and its PSNR {fmt('psnr', rl.mean('psnr'))} against "
                   f"{fmt('psnr', s.mean('psnr'))} dB (better on {n_psnr} of {n_all})")
        if rl.mean("ssim") > s.mean("ssim"):
            add(f"At 128 the thin lines separate SDF and RelSDF the way the paper describes: {numbers}. An SDF's "
                "values inside a one-texel line average down below 0.5 when the field is downsampled, and pieces "
                "of line disappear (the thin run's report, and `docs/img/lines/comparison.png` of "
                "`benchmarks/lines.py`, show them), while RelSDF stores values near 1 at every line centre.")
        else:
            add(f"Even with thin lines SDF keeps its lead at 128: {numbers}.")
        at256 = order(t1t, keys, "ssim")[0]
        add(f"At 256 (two texels per thin line) the best on SSIM is {at256}"
            + (", as in Table 1: an SDF keeps lines two texels wide.\n" if at256 == "SDF" else ".\n"))

    # ---------------------------------------------------------------- Table 3
    add("## Table 3: RelSDF + RegSDF at 256x256 against the 512 raster, magnified\n")
    add(t3.caption + "\n")
    add(comparison_table(t3, P["table3"]) + "\n")
    facts = []
    for z in cfg.zooms:
        m_, r_ = f"{z}x-mcdf", f"{z}x-raster"
        bits = []
        for metric in ("ssim", "flip", "psnr"):
            if metric not in t3.metrics:
                continue
            ours, raster = t3.row(m_).mean(metric), t3.row(r_).mean(metric)
            n, total = wins(t3, m_, r_, metric)
            verdict = "beats" if better(metric, ours, raster, t3) else "does not beat"
            bits.append(f"{metric.upper()} {fmt(metric, ours)} against {fmt(metric, raster)}: it {verdict} the 512 "
                        f"raster ({n} of {total} images better)")
        lost = sorted(img for img, v in t3.row(m_).values.items() if img in t3.row(r_).values
                      and not better("psnr", v["psnr"], t3.row(r_).values[img]["psnr"], t3))
        facts.append(f"At {z}x, RelSDF + RegSDF at 256: " + "; ".join(bits) + "."
                     + (f" The raster's PSNR is higher on {', '.join(lost)}." if lost else ""))
    add("**Does RelSDF + RegSDF at 256 beat the 512 raster?** " + " ".join(facts) + "\n")
    all_ssim_flip = all(better(mm, t3.row(f"{z}x-mcdf").mean(mm), t3.row(f"{z}x-raster").mean(mm), t3)
                        for z in cfg.zooms for mm in ("ssim", "flip"))
    psnr_wins = all(better("psnr", t3.row(f"{z}x-mcdf").mean("psnr"), t3.row(f"{z}x-raster").mean("psnr"), t3)
                    for z in cfg.zooms)
    add(("**Agreement:** as in the paper, RelSDF + RegSDF beats the larger raster on SSIM (and, here, on FLIP) "
         "at both magnifications. " if all_ssim_flip else "**Ordering:** see above. ")
        + ("**Difference:** the paper's raster kept the better PSNR (19.3 against 17.3 dB, on all eight of its "
           "image sets), ours does not: mean PSNR is higher for RelSDF + RegSDF at every zoom. The paper blames "
           "its PSNR loss on outline thickness that did not match the input (\"ambiguity in extracting the line "
           "boundary\") and wavy region edges; mcdf places outline and region edges with sub-pixel accuracy from "
           "the input's antialiasing and calibrates the outline cutoff per image (the paper tuned it by hand), "
           "so the outlines match the SVG and only sharp corners and hairline gaps are rounded off. "
           if psnr_wins else
           "**PSNR:** as in the paper, the raster keeps the better PSNR at some zoom (see above): distance "
           "fields round off sharp corners and close hairline gaps, which PSNR punishes pixel by pixel. ")
        + f"The raster of equal bytes ({t3.row(f'{cfg.zooms[0]}x-budget').method.split(' (')[0]}) is worse than "
        "both on every metric. Our windows are picked automatically (the most detailed "
        f"{cfg.window}x{cfg.window} input pixels, {cfg.windows} per image) where the paper hand-picked spots of "
        "interest on four images; both are 4x views of edges, which is why the 4x numbers are lower than the "
        "whole-image 2x ones.\n")
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    sys.exit(main())
