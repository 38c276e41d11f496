"""Reproduce the paper's evaluation (section 4, Tables 1-3) on folders of SVGs or rasters.

Protocol (paper section 4 and ``../shared/data/README.md``):

* **Table 1** (line art): DF, SDF and RelSDF outline fields at 256x256 from the 512 input,
  rendered back at the input's size over white at cutoff 0.5 and compared with the input.
  DF stores no line thickness, so, as in the paper, it is drawn at a *fixed* cutoff that
  stands in for 0.5 (:func:`df_default_cutoff`, or :attr:`EvalConfig.df_cutoff`).
* **Table 2** (line art): the same at cutoffs above 0.5 (thinner lines: 0.75 DF, 0.515 SDF,
  0.65 RelSDF), and from 128x128 fields at 0.5 (DF: its fixed cutoff for 128).
* **Table 3** (colour, needs SVGs): RelSDF + RegSDF at 256x256 (the file's calibrated
  cutoff; the paper tuned it by hand between 0.45 and 0.55), the 512 raster and a raster of
  the same bytes as the paper's three RGBA8 field textures (443x443 for 256 fields), all
  magnified 2x and 4x, against the SVG rasterised at the magnified size. Zooms above 2x
  are measured on the input's most detailed windows (:func:`detail_windows`; the paper's
  zoomed patches), zooms up to 2x on the whole image.

Metrics are the registered ``quality_metric`` stages (PSNR, SSIM, FLIP, and LPIPS where
its packages and weights are present; otherwise it is listed as skipped with the reason).
Each image is one task on a process pool. :func:`run_evaluation` returns the tables;
:func:`write_outputs` writes them as Markdown, CSV and JSON, an HTML report (self-contained,
images embedded as PNG data URIs) and a contact sheet, every file atomically.

Means are over images; a non-finite value (PSNR of an image identical to its reference is
inf) is left out of the mean and counted in ``non_finite``; when every value is non-finite
the mean is that value.
"""

from mcdf.colours import over_white
from mcdf.evaluation.metrics import flip_map, mean_of, measure, metric_availability, render_region
from mcdf.evaluation.protocol import (DEFAULT_METRICS, LABELS, METRIC_FORMATS, METRIC_NAMES, OUTLINE_METHODS, PAPER,
                                      TABLES, EvalConfig, RowSpec, colour_rows, crop, detail_windows,
                                      df_default_cutoff, equal_bytes_side, evaluate_item, line_rows, magnify,
                                      thumbnail, windowed)
from mcdf.evaluation.report import contact_sheet, report_html, results_markdown, run_facts, run_summary, write_outputs
from mcdf.evaluation.runner import EvalResult, build_tables, list_inputs, run_evaluation
from mcdf.evaluation.tables import (Row, Table, read_table_csv, read_table_json, table_csv, table_json,
                                    table_markdown, table_text)

__all__ = [
    "EvalConfig", "EvalResult", "run_evaluation", "write_outputs", "list_inputs", "build_tables",
    "measure", "metric_availability", "flip_map", "render_region", "mean_of",
    "Table", "Row", "RowSpec", "table_markdown", "table_text", "table_csv", "table_json", "read_table_csv",
    "read_table_json", "report_html", "contact_sheet", "results_markdown", "run_facts", "run_summary",
    "line_rows", "colour_rows", "evaluate_item", "detail_windows", "df_default_cutoff", "equal_bytes_side",
    "windowed", "magnify", "crop", "thumbnail", "over_white",
    "PAPER", "TABLES", "LABELS", "OUTLINE_METHODS", "DEFAULT_METRICS", "METRIC_NAMES", "METRIC_FORMATS",
]
