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

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
import multiprocessing
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from mcdf.atomic import atomic_write_bytes
from mcdf.errors import McdfError

WHITE = (255, 255, 255, 255)
OUTLINE_METHODS = ("df", "sdf", "relsdf")
LABELS = {"df": "DF", "sdf": "SDF", "relsdf": "RelSDF"}
TABLES = (1, 2, 3)
#: Metrics in the order of the tables' columns (the paper's three first, then FLIP).
DEFAULT_METRICS = ("lpips", "psnr", "ssim", "flip")
METRIC_NAMES = {"lpips": "LPIPS", "psnr": "PSNR", "ssim": "SSIM", "flip": "FLIP"}
METRIC_FORMATS = {"lpips": "{:.3f}", "psnr": "{:.2f}", "ssim": "{:.4f}", "flip": "{:.4f}"}
#: Mean stroke half-width of the OpenMoji line art as a share of the image's side (13.77 px
#: wide at 512, ``docs/img/lines/results.md``): where DF's fixed cutoff puts a line's edge.
DF_LINE_HALF_WIDTH = 6.88 / 512

#: The paper's numbers (Tables 1-3: LPIPS, PSNR, SSIM), keyed like this module's rows.
PAPER = {
    "table1": {
        "df": {"lpips": 0.246, "psnr": 12.082, "ssim": 0.712},
        "sdf": {"lpips": 0.113, "psnr": 19.348, "ssim": 0.879},
        "relsdf": {"lpips": 0.117, "psnr": 18.884, "ssim": 0.875},
    },
    "table2": {
        "thin-df": {"lpips": 0.199, "psnr": 14.764, "ssim": 0.815},
        "thin-sdf": {"lpips": 0.228, "psnr": 15.946, "ssim": 0.798},
        "thin-relsdf": {"lpips": 0.191, "psnr": 15.264, "ssim": 0.816},
        "small-df": {"lpips": 0.267, "psnr": 12.398, "ssim": 0.698},
        "small-sdf": {"lpips": 0.188, "psnr": 17.638, "ssim": 0.816},
        "small-relsdf": {"lpips": 0.166, "psnr": 17.279, "ssim": 0.819},
    },
    "table3": {  # zoomed-in (x4) patches of four hand-picked images
        "4x-raster": {"lpips": 0.318, "psnr": 19.334, "ssim": 0.805},
        "4x-mcdf": {"lpips": 0.203, "psnr": 17.321, "ssim": 0.836},
    },
}


# ------------------------------------------------------------------------ settings


@dataclass(frozen=True)
class EvalConfig:
    """Settings of an evaluation run (defaults: the paper's).

    Attributes
    ----------
    input_size : int
        Longest side SVG inputs are rasterised at (the user's raster). Raster inputs are
        used at their own size.
    field_size, small_field_size : int
        Field sizes of Tables 1 and 2 (left), and of Table 2 (right).
    spread : float
        Texels the DF/SDF and region fields ramp over (``mcdf.encode``'s ``spread``).
    df_cutoff : float, optional
        DF's fixed cutoff at every field size; None: :func:`df_default_cutoff`.
    df_cutoffs : tuple of (int, float)
        DF's fixed cutoff per field size, before ``df_cutoff``.
    thin_cutoffs : tuple of (str, float)
        Table 2's cutoffs above 0.5, per outline metric.
    zooms : tuple of int
        Table 3's magnifications.
    windows, window : int
        Zooms above 2x are measured on ``windows`` windows of ``window`` input pixels
        (0 windows: the whole image).
    metrics : tuple of str
        Quality-metric stages to compute, where available.
    report : bool
        Make the tiles of the HTML report and the contact sheet.
    thumb : int
        Side of the report's tiles in pixels.
    """

    input_size: int = 512
    field_size: int = 256
    small_field_size: int = 128
    spread: float = 4.0
    df_cutoff: float | None = None
    df_cutoffs: tuple = ()
    thin_cutoffs: tuple = (("df", 0.75), ("sdf", 0.515), ("relsdf", 0.65))
    zooms: tuple = (2, 4)
    windows: int = 2
    window: int = 128
    metrics: tuple = DEFAULT_METRICS
    report: bool = True
    thumb: int = 128

    def df_cutoff_for(self, field_size: int) -> float:
        """DF's fixed cutoff (its stand-in for 0.5) at ``field_size``."""
        per_size = dict(self.df_cutoffs)
        if field_size in per_size:
            return float(per_size[field_size])
        if self.df_cutoff is not None:
            return float(self.df_cutoff)
        return df_default_cutoff(field_size, self.spread)

    def thin_cutoff(self, metric: str) -> float:
        return float(dict(self.thin_cutoffs)[metric])


def df_default_cutoff(field_size: int, spread: float = 4.0) -> float:
    """DF's default fixed cutoff: the DF level at the edge of a typical OpenMoji line.

    The DF stage stores ``1 - f / (2 spread)`` (``f``: texels to the nearest line centre),
    so the edge of a line of half-width ``h`` texels lies at ``1 - h / (2 spread)``; with
    ``h = DF_LINE_HALF_WIDTH * field_size`` that is 0.570 at 256 and 0.785 at 128 (the
    best-PSNR values of ``benchmarks/lines.py``'s sweep, 0.575 and 0.775, are within one
    of its 0.025 steps). Fixed for a field size, as the paper's: it cannot follow each
    line's own width, which DF does not store.
    """
    value = 1.0 - DF_LINE_HALF_WIDTH * field_size / (2.0 * spread)
    return round(min(max(value, 0.5), 0.99), 3)


@dataclass(frozen=True)
class RowSpec:
    """One row of a table: a method and its setting."""

    table: str
    key: str
    group: str
    method: str
    setting: str


def line_rows(config: EvalConfig, tables=TABLES) -> list[dict]:
    """Specs of the line-art rows (Tables 1 and 2) with the field size and cutoff of each."""
    fs, small = config.field_size, config.small_field_size
    rows = []
    for m in (OUTLINE_METHODS if 1 in tables else ()):
        c = config.df_cutoff_for(fs) if m == "df" else 0.5
        rows.append(dict(spec=RowSpec("table1", m, "", LABELS[m], _setting(fs, c, m == "df")), size=fs, metric=m,
                         cutoff=c))
    if 2 in tables:
        for m in OUTLINE_METHODS:
            c = config.thin_cutoff(m)
            rows.append(dict(spec=RowSpec("table2", f"thin-{m}", "cutoff above 0.5", LABELS[m], _setting(fs, c)),
                             size=fs, metric=m, cutoff=c))
        for m in OUTLINE_METHODS:
            c = config.df_cutoff_for(small) if m == "df" else 0.5
            rows.append(dict(spec=RowSpec("table2", f"small-{m}", f"{small}x{small} fields, cutoff 0.5", LABELS[m],
                                          _setting(small, c, m == "df")), size=small, metric=m, cutoff=c))
    return rows


def _setting(size: int, cutoff: float, df_fixed: bool = False) -> str:
    text = f"{size}x{size} fields, cutoff {cutoff:g}"
    return text + " (DF's fixed stand-in for 0.5)" if df_fixed else text


def colour_rows(config: EvalConfig) -> list[RowSpec]:
    """Specs of Table 3's rows: per zoom, the 512 raster, RelSDF + RegSDF, the equal-bytes raster."""
    fs, n = config.field_size, config.input_size
    side = equal_bytes_side(fs, fs)
    rows = []
    for z in config.zooms:
        where = (f"{config.windows} window{'s' if config.windows > 1 else ''} of {config.window} input px per image"
                 if windowed(config, z)
                 else "whole image")
        group = f"{z}x ({z * n}x{z * n}), {where}"
        rows += [
            RowSpec("table3", f"{z}x-raster", group, f"raster {n}x{n}", "magnified bilinearly"),
            RowSpec("table3", f"{z}x-mcdf", group, "RelSDF + RegSDF", f"{fs}x{fs} fields, calibrated cutoff"),
            RowSpec("table3", f"{z}x-budget", group, f"raster {side}x{side} (equal bytes)",
                    f"bytes of 3 RGBA8 {fs}x{fs} textures, magnified bilinearly"),
        ]
    return rows


def windowed(config: EvalConfig, zoom: int) -> bool:
    return zoom > 2 and config.windows > 0


def equal_bytes_side(field_w: int, field_h: int) -> int:
    """Side of a square RGBA8 raster with the bytes of the paper's three RGBA8 field textures."""
    return round(math.sqrt(3 * field_w * field_h))


# ------------------------------------------------------------------------- images


def over_white(rgba: np.ndarray) -> np.ndarray:
    """Composite straight-alpha RGBA over white: (H, W, 3) uint8."""
    if rgba[..., 3].min() == 255:
        return np.ascontiguousarray(rgba[..., :3])
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    return np.clip(rgba[..., :3].astype(np.float32) * a + 255.0 * (1.0 - a) + 0.5, 0, 255).astype(np.uint8)


def magnify(rgb: np.ndarray, width: int, height: int) -> np.ndarray:
    """Bilinear magnification as a GPU samples a texture (pixel centres, clamp to edge)."""
    return np.clip(cv2.resize(rgb.astype(np.float32), (width, height), interpolation=cv2.INTER_LINEAR) + 0.5,
                   0, 255).astype(np.uint8)


def detail_windows(rgb: np.ndarray, size: int, count: int) -> list[tuple[int, int, int]]:
    """Up to ``count`` non-overlapping ``size`` x ``size`` windows ``(x, y, size)`` with the most detail.

    Detail is the gradient magnitude of the grey image summed over the window (edges of
    lines and regions); windows lie on a grid of ``size / 8`` steps and are picked greedily,
    most detailed first. An image smaller than ``size`` gives one window of its smaller side.
    """
    h, w = rgb.shape[:2]
    size = max(1, min(size, h, w))
    grey = rgb.astype(np.float32).mean(axis=2)
    mag = np.hypot(cv2.Sobel(grey, cv2.CV_32F, 1, 0), cv2.Sobel(grey, cv2.CV_32F, 0, 1))
    integral = cv2.integral(mag.astype(np.float64))
    step = max(1, size // 8)
    ys = sorted(set(range(0, h - size + 1, step)) | {h - size})
    xs = sorted(set(range(0, w - size + 1, step)) | {w - size})
    yy, xx = np.meshgrid(np.array(ys), np.array(xs), indexing="ij")
    score = (integral[yy + size, xx + size] - integral[yy, xx + size] - integral[yy + size, xx] + integral[yy, xx])
    order = np.argsort(-score, axis=None, kind="stable")
    chosen: list[tuple[int, int, int]] = []
    for flat in order:
        y, x = int(yy.flat[flat]), int(xx.flat[flat])
        if all(abs(x - cx) >= size or abs(y - cy) >= size for cx, cy, _ in chosen):
            chosen.append((x, y, size))
            if len(chosen) == count:
                break
    return chosen


def crop(image: np.ndarray, x: int, y: int, w: int, h: int | None = None) -> np.ndarray:
    """``image[y : y + h, x : x + w]`` (a square of side ``w`` when ``h`` is None)."""
    return image[y : y + (w if h is None else h), x : x + w]


# ------------------------------------------------------------------------ metrics


def metric_availability(metrics, registry=None) -> tuple[list[str], dict[str, str]]:
    """Split ``metrics`` into those that run here and ``{name: reason}`` for the rest.

    A stage registered with an ``unavailable()`` attribute says why it cannot run without
    running; any other stage is tried on two tiny images, and its error is the reason.
    """
    from mcdf.pluginmanager import default_registry

    registry = registry or default_registry()
    usable, skipped = [], {}
    probe = np.zeros((16, 16, 3), np.uint8)
    for name in metrics:
        try:
            stage = registry.get("quality_metric", name)
        except McdfError as exc:
            skipped[name] = str(exc)
            continue
        check = stage.attributes.get("unavailable")
        reason = check() if callable(check) else None
        if reason is None and not callable(check):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    stage(probe, probe)
            except Exception as exc:  # a metric's missing library, reported by the stage
                reason = str(exc) or type(exc).__name__
        if reason:
            skipped[name] = reason
        else:
            usable.append(name)
    return usable, skipped


def measure(reference: np.ndarray, test: np.ndarray, metrics, *, registry=None,
            with_map: bool = False) -> tuple[dict[str, float], np.ndarray | None]:
    """Every metric of ``test`` against ``reference`` ((H, W, 3) uint8), and FLIP's error map.

    The built-in ``flip`` stage is computed here with ``flip_evaluator`` directly (the same
    call, LDR, default viewing conditions) so that its error map ((H, W) float in [0, 1])
    comes with its mean; other stages are called through the registry.
    """
    from mcdf.pluginmanager import default_registry
    from mcdf.plugins import quality_metrics

    registry = registry or default_registry()
    values: dict[str, float] = {}
    error_map = None
    for name in metrics:
        stage = registry.get("quality_metric", name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # PSNR of identical images divides by zero: inf
            if name == "flip" and stage.function is quality_metrics.flip:
                error = flip_map(reference, test)
                values[name] = float(error.mean(dtype=np.float64))
                error_map = error if with_map else None
            else:
                values[name] = float(stage(reference, test))
    return values, error_map


#: Margin around the differing pixels for :func:`flip_map`. At FLIP's default 67 pixels per
#: degree its widest filter (the blue-yellow CSF, scale 0.04) has radius ceil(3 sqrt(0.04 /
#: (2 pi^2)) 67) = 10 px (the feature filters 9): an error reaches 10 px from a difference and
#: depends on pixels 10 px further, so 2 x 10 is exact; 24 leaves some room.
FLIP_MARGIN = 24


def flip_map(reference: np.ndarray, test: np.ndarray) -> np.ndarray:
    """LDR-FLIP error map ((H, W) float32) of ``test`` against ``reference`` ((H, W, 3) uint8).

    ``flip_evaluator.evaluate`` at its defaults, run only on the bounding box of the pixels
    that differ, grown by :data:`FLIP_MARGIN`: FLIP's filters are local and LDR-FLIP has no
    image-wide terms, so the error is exactly 0 where both images agree over the filters'
    reach, and the map equals the whole image's (the tests check it) at a fraction of the cost.
    """
    import flip_evaluator

    h, w = reference.shape[:2]
    out = np.zeros((h, w), np.float32)
    differ = np.any(reference != test, axis=2)
    if not differ.any():
        return out
    rows, cols = np.flatnonzero(differ.any(axis=1)), np.flatnonzero(differ.any(axis=0))
    y0, y1 = max(0, rows[0] - FLIP_MARGIN), min(h, rows[-1] + 1 + FLIP_MARGIN)
    x0, x1 = max(0, cols[0] - FLIP_MARGIN), min(w, cols[-1] + 1 + FLIP_MARGIN)
    ref = reference[y0:y1, x0:x1].astype(np.float32) / 255.0
    tst = test[y0:y1, x0:x1].astype(np.float32) / 255.0
    error, _, _ = flip_evaluator.evaluate(ref, tst, "LDR", applyMagma=False, computeMeanError=False)
    out[y0:y1, x0:x1] = error[..., 0]
    return out


def render_region(image, width: int, height: int, box: tuple[int, int, int, int], **options) -> np.ndarray:
    """Pixels ``box = (x, y, w, h)`` of ``mcdf.render(image, width=width, height=height, **options)``.

    When the render is an even whole number of pixels per texel (4x of a 512 input from 256
    fields: 8), only the texels under the box (and a margin of 4, clamping aside) are rendered:
    the renderer samples at pixel centres and takes derivatives over 2x2 quads, so the pixels
    are the same as the full render's (the tests check it). Otherwise the whole image is
    rendered and cropped.
    """
    import mcdf
    from mcdf.model import McdfImage

    x, y, bw, bh = box
    k = width // image.width
    if k < 2 or k % 2 or width != k * image.width or height != k * image.height:
        return mcdf.render(image, width=width, height=height, **options)[y : y + bh, x : x + bw]
    margin = 4
    tx0, ty0 = max(0, x // k - margin) & ~1, max(0, y // k - margin) & ~1
    tx1, ty1 = min(image.width, -(-(x + bw) // k) + margin), min(image.height, -(-(y + bh) // k) + margin)
    sub = McdfImage(
        region_fields=np.ascontiguousarray(image.region_fields[:, ty0:ty1, tx0:tx1]),
        region_indices=np.ascontiguousarray(image.region_indices[:, ty0:ty1, tx0:tx1]),
        lut=image.lut, params=image.params,
        outline=None if image.outline is None else np.ascontiguousarray(image.outline[ty0:ty1, tx0:tx1]),
        outline_indices=(None if image.outline_indices is None
                         else np.ascontiguousarray(image.outline_indices[ty0:ty1, tx0:tx1])),
        source_size=((tx1 - tx0) * k, (ty1 - ty0) * k), info={})
    pixels = mcdf.render(sub, width=(tx1 - tx0) * k, height=(ty1 - ty0) * k, **options)
    ox, oy = x - tx0 * k, y - ty0 * k
    return pixels[oy : oy + bh, ox : ox + bw]


def mean_of(values) -> float:
    """Mean of the finite values; the common non-finite value when none is finite (nan if none)."""
    values = [float(v) for v in values]
    finite = [v for v in values if math.isfinite(v)]
    if finite:
        return math.fsum(finite) / len(finite)
    return values[0] if values and all(v == values[0] for v in values) else float("nan")


# -------------------------------------------------------------------------- tiles

_MAGMA = cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(1, 256), cv2.COLORMAP_MAGMA)[0, :, ::-1]


def png_bytes(rgb: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb)).save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


def magma_png(error: np.ndarray) -> bytes:
    """A FLIP error map ((H, W) in [0, 1]) as a palette PNG in the magma colour map."""
    from PIL import Image

    im = Image.fromarray(np.clip(np.rint(error * 255.0), 0, 255).astype(np.uint8)).convert("P")
    im.putpalette(_MAGMA.astype(np.uint8).ravel().tolist())
    buf = io.BytesIO()
    im.save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


def magma(error: np.ndarray) -> np.ndarray:
    """A FLIP error map as (H, W, 3) uint8 in the magma colour map."""
    return _MAGMA[np.clip(np.rint(error * 255.0), 0, 255).astype(np.uint8)]


def thumbnail(image: np.ndarray, side: int) -> np.ndarray:
    """Area-downsample so the longest side is ``side`` (never upsample)."""
    h, w = image.shape[:2]
    k = side / max(h, w)
    if k >= 1:
        return image
    return cv2.resize(image, (max(1, round(w * k)), max(1, round(h * k))), interpolation=cv2.INTER_AREA)


# -------------------------------------------------------------------- the workers


def _lines_item(path: Path, config: EvalConfig, metrics, tables) -> dict:
    import mcdf

    source = mcdf.load_image(path, target_size=config.input_size)
    reference = over_white(source)
    h, w = reference.shape[:2]
    rows = line_rows(config, tables)
    images = {}
    for size, metric in dict.fromkeys((r["size"], r["metric"]) for r in rows):
        images[(size, metric)] = mcdf.encode(source, size=size, outline_metric=metric, spread=config.spread)
    report = config.report
    side = config.thumb
    (cx, cy, cs), = detail_windows(reference, side // 2, 1) if report else [(0, 0, 0)]
    out = {"values": {}, "tiles": {}, "warnings": []}
    if report:
        out["tiles"]["input"] = png_bytes(thumbnail(reference, side))
        out["tiles"]["input-crop"] = png_bytes(crop(reference, cx, cy, cs))
    for row in rows:
        spec = row["spec"]
        image = images[(row["size"], row["metric"])]
        test = mcdf.render(image, width=w, height=h, cutoff=row["cutoff"], background=WHITE)[..., :3]
        values, error = measure(reference, test, metrics, with_map=report)
        out["values"][(spec.table, spec.key)] = values
        if report:
            out["tiles"][f"{spec.table}/{spec.key}"] = png_bytes(thumbnail(test, side))
            out["tiles"][f"{spec.table}/{spec.key}-crop"] = png_bytes(crop(test, cx, cy, cs))
            if error is not None:
                out["tiles"][f"{spec.table}/{spec.key}-flip"] = magma_png(thumbnail(error, side))
    for image in images.values():
        out["warnings"] += image.info.get("warnings", [])
    out["facts"] = {"size": [w, h]}
    return out


def _colour_item(path: Path, config: EvalConfig, metrics, tables) -> dict:
    import mcdf

    if path.suffix.lower() != ".svg":
        raise ValueError("Table 3 needs vector ground truth: an SVG, not a raster")
    source = mcdf.load_image(path, target_size=config.input_size)
    src = over_white(source)
    h, w = src.shape[:2]
    image = mcdf.encode(source, size=config.field_size, spread=config.spread)
    side_bytes = equal_bytes_side(image.width, image.height)
    k = side_bytes / math.sqrt(w * h)
    small = cv2.resize(src, (max(1, round(w * k)), max(1, round(h * k))), interpolation=cv2.INTER_AREA)
    windows = detail_windows(src, config.window, config.windows)
    side = config.thumb
    report = config.report
    out = {"values": {}, "tiles": {}, "warnings": list(image.info.get("warnings", [])),
           "facts": {"size": [w, h], "cutoff": round(float(image.params.cutoff), 4), "windows": windows,
                     "budget": [small.shape[1], small.shape[0]]}}
    if report:
        out["tiles"]["input"] = png_bytes(thumbnail(src, side))
    zmin, zmax = min(config.zooms), max(config.zooms)
    for z in config.zooms:
        truth = over_white(mcdf.load_image(path, target_size=z * config.input_size))
        th, tw = truth.shape[:2]
        if windowed(config, z):
            boxes = [(x * z, y * z, min(s * z, tw - x * z), min(s * z, th - y * z)) for x, y, s in windows]
        else:
            boxes = [(0, 0, tw, th)]
        # the report's zoom crop: ``side`` output pixels at the most detailed spot of the first box
        bx, by, bw, bh = boxes[0]
        inside = src[by // z : (by + bh) // z, bx // z : (bx + bw) // z]
        (dx, dy, _), = detail_windows(inside, max(1, side // z), 1)
        zoom_at = (min(bx + dx * z, bx + max(0, bw - side)), min(by + dy * z, by + max(0, bh - side)))
        if report and z == zmax:
            out["tiles"]["truth-zoom"] = png_bytes(crop(truth, *zoom_at, side))
        if report and z == zmin:
            out["tiles"]["truth"] = png_bytes(thumbnail(truth, side))
        for name in ("raster", "mcdf", "budget"):
            if name == "mcdf":
                if boxes == [(0, 0, tw, th)]:
                    parts = [mcdf.render(image, width=tw, height=th, background=WHITE)[..., :3]]
                else:  # only the texels under each window
                    parts = [render_region(image, tw, th, box, background=WHITE)[..., :3] for box in boxes]
            else:
                full = magnify(src if name == "raster" else small, tw, th)
                parts = [crop(full, *box) for box in boxes]
            key = f"{z}x-{name}"
            measured = [measure(crop(truth, *box), part, metrics, with_map=report) for box, part in zip(boxes, parts)]
            out["values"][("table3", key)] = {m: mean_of(v[m] for v, _ in measured) for m in measured[0][0]}
            if not report:
                continue
            error = measured[0][1]
            if z == zmin and boxes == [(0, 0, tw, th)]:
                out["tiles"][f"table3/{key}"] = png_bytes(thumbnail(parts[0], side))
                if error is not None:
                    out["tiles"][f"table3/{key}-flip"] = magma_png(thumbnail(error, side))
            if z == zmax:
                at = (zoom_at[0] - bx, zoom_at[1] - by)
                out["tiles"][f"table3/{key}-zoom"] = png_bytes(crop(parts[0], *at, side))
                if error is not None:
                    out["tiles"][f"table3/{key}-zoomflip"] = magma_png(crop(error, *at, side))
    return out


def _init_worker() -> None:
    cv2.setNumThreads(1)  # one process per core already
    warnings.simplefilter("ignore", RuntimeWarning)


def evaluate_item(kind: str, path: str, config: EvalConfig, metrics, tables) -> dict:
    """Evaluate one image (``kind`` 'lines' for Tables 1-2, 'colour' for Table 3); never raises."""
    path = Path(path)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        result = (_lines_item if kind == "lines" else _colour_item)(path, config, tuple(metrics), tuple(tables))
        result["error"] = None
    except (McdfError, ValueError, OSError) as exc:
        result = {"values": {}, "tiles": {}, "warnings": [], "facts": {}, "error": str(exc)}
    except Exception as exc:  # a bug or a broken plugin: report it with the image, go on
        result = {"values": {}, "tiles": {}, "warnings": [], "facts": {}, "error": f"{type(exc).__name__}: {exc}"}
    result.update(kind=kind, image=path.stem, path=str(path), wall_s=time.perf_counter() - t0,
                  cpu_s=time.process_time() - c0)
    return result


# ------------------------------------------------------------------------- tables


@dataclass
class Row:
    """A table row: a method, its setting and its value per image and metric."""

    key: str
    group: str
    method: str
    setting: str
    values: dict = field(default_factory=dict)  # image -> {metric: value}

    def mean(self, metric: str) -> float:
        return mean_of(v[metric] for v in self.values.values() if metric in v)

    def non_finite(self, metric: str) -> int:
        return sum(1 for v in self.values.values() if metric in v and not math.isfinite(v[metric]))

    def n(self) -> int:
        return len(self.values)


@dataclass
class Table:
    """One of the paper's tables as reproduced: rows of methods, columns of metrics."""

    key: str
    title: str
    caption: str
    metrics: list
    higher_is_better: dict
    rows: list
    skipped: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    @property
    def images(self) -> list[str]:
        seen = {}
        for row in self.rows:
            seen.update(dict.fromkeys(row.values))
        return list(seen)

    @property
    def groups(self) -> list[str]:
        return list(dict.fromkeys(row.group for row in self.rows))

    def row(self, key: str) -> Row:
        return next(r for r in self.rows if r.key == key)

    def to_dict(self) -> dict:
        return {
            "table": self.key, "title": self.title, "caption": self.caption, "metrics": list(self.metrics),
            "higher_is_better": dict(self.higher_is_better), "skipped": dict(self.skipped),
            "notes": list(self.notes), "images": self.images,
            "rows": [{"key": r.key, "group": r.group, "method": r.method, "setting": r.setting, "n": r.n(),
                      "mean": {m: _json_number(r.mean(m)) for m in self.metrics},
                      "non_finite": {m: r.non_finite(m) for m in self.metrics if r.non_finite(m)},
                      "per_image": {img: {m: _json_number(v) for m, v in vals.items()} for img, vals in r.values.items()}}
                     for r in self.rows],
        }

    @classmethod
    def from_dict(cls, data: dict) -> "Table":
        rows = [Row(r["key"], r["group"], r["method"], r["setting"],
                    {img: {m: _number(v) for m, v in vals.items()} for img, vals in r["per_image"].items()})
                for r in data["rows"]]
        return cls(data["table"], data["title"], data["caption"], list(data["metrics"]),
                   dict(data["higher_is_better"]), rows, dict(data.get("skipped", {})), list(data.get("notes", [])))


def _json_number(v: float):
    """JSON has no inf or nan: write them as the strings 'inf', '-inf', 'nan' (as ``mcdf pipeline``)."""
    return float(v) if math.isfinite(v) else str(float(v))


def _number(v) -> float:
    return float(v)  # float("inf") reads the strings back


def fmt(metric: str, value: float) -> str:
    if not math.isfinite(value):
        return "∞" if value > 0 else ("–∞" if value < 0 else "–")
    return METRIC_FORMATS.get(metric, "{:.4g}").format(value)


def column_name(table: Table, metric: str) -> str:
    arrow = "↑" if table.higher_is_better.get(metric, True) else "↓"
    return f"{METRIC_NAMES.get(metric, metric)} {arrow}"


def table_markdown(table: Table, *, per_image: bool = True) -> str:
    """The table as Markdown: means per row, then (``per_image``) one table of values per image and group."""
    grouped = any(table.groups)
    head = (["test"] if grouped else []) + ["method", "setting"] + [column_name(table, m) for m in table.metrics] + ["n"]
    lines = [f"## {table.title}", "", table.caption, ""]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    daggers = []
    for row in table.rows:
        cells = [row.group] if grouped else []
        cells += [row.method, row.setting]
        for m in table.metrics:
            text = fmt(m, row.mean(m))
            if row.non_finite(m):
                text += "†"
                daggers.append(f"{row.method} ({row.group or table.key}) {METRIC_NAMES.get(m, m)}: "
                               f"{row.non_finite(m)} of {row.n()}")
            cells.append(text)
        cells.append(str(row.n()))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if daggers:
        lines += ["† mean of the finite values; images identical to their reference (PSNR ∞) left out: "
                  + "; ".join(daggers) + ".", ""]
    for name, reason in table.skipped.items():
        lines += [f"{METRIC_NAMES.get(name, name)}: skipped ({reason}).", ""]
    lines += [f"{note}" for note in table.notes] + ([""] if table.notes else [])
    if per_image and table.images:
        for group in table.groups:
            rows = [r for r in table.rows if r.group == group]
            lines += [f"### Per image{': ' + group if group else ''}", ""]
            head = ["image"] + [f"{r.method} {METRIC_NAMES.get(m, m)}" for r in rows for m in table.metrics]
            lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            for img in table.images:
                cells = [img] + [fmt(m, r.values[img][m]) if img in r.values and m in r.values[img] else "–"
                                 for r in rows for m in table.metrics]
                lines.append("| " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def table_text(table: Table) -> str:
    """The means as an aligned plain-text table for the terminal."""
    grouped = any(table.groups)
    head = (["test"] if grouped else []) + ["method", "setting"] + [column_name(table, m) for m in table.metrics] + ["n"]
    body = [([r.group] if grouped else []) + [r.method, r.setting]
            + [fmt(m, r.mean(m)) + ("†" if r.non_finite(m) else "") for m in table.metrics] + [str(r.n())]
            for r in table.rows]
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    numeric = len(head) - len(table.metrics) - 1
    out = [table.title]

    def line(cells):
        return "  ".join(c.ljust(w) if i < numeric else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))

    out.append(line(head))
    out += [line(cells) for cells in body]
    if table.skipped:
        out.append("  skipped: " + ", ".join(METRIC_NAMES.get(n, n) for n in table.skipped) + " (reason below)")
    return "\n".join(out)


CSV_FIELDS = ("table", "group", "method", "setting", "image")


def table_csv(table: Table) -> str:
    """One line per row and image, and one per row with image 'mean'; inf as 'inf'."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(list(CSV_FIELDS) + list(table.metrics))
    for row in table.rows:
        base = [table.key, row.group, row.method, row.setting]
        writer.writerow(base + ["mean"] + [repr(row.mean(m)) for m in table.metrics])
        for img, vals in row.values.items():
            writer.writerow(base + [img] + [repr(float(vals[m])) if m in vals else "" for m in table.metrics])
    return buf.getvalue()


def read_table_csv(text: str) -> dict:
    """{(method, group): {image: {metric: value}}} from :func:`table_csv` text (means under 'mean')."""
    reader = csv.DictReader(io.StringIO(text))
    metrics = [f for f in reader.fieldnames if f not in CSV_FIELDS]
    out: dict = {}
    for line in reader:
        out.setdefault((line["method"], line["group"]), {})[line["image"]] = {
            m: float(line[m]) for m in metrics if line[m] != ""}
    return out


def table_json(table: Table) -> str:
    return json.dumps(table.to_dict(), indent=1, ensure_ascii=False, allow_nan=False) + "\n"


def read_table_json(text: str) -> Table:
    return Table.from_dict(json.loads(text))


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
                   f"As Table 1. Thinner lines: cutoffs " + ", ".join(f"{LABELS[m]} {c:g}" for m, c in config.thin_cutoffs)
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


# ------------------------------------------------------------------------ outputs


def write_outputs(result: EvalResult, out: Path) -> list[Path]:
    """Write every table as OUT/tableN.{md,csv,json}, OUT/results.md, OUT/run.json, and the
    report (OUT/report.html, OUT/contact-sheet.png) when the config makes tiles. Atomic."""
    out = Path(out)
    written = []

    def put(name: str, data: bytes | str):
        path = out / name
        atomic_write_bytes(path, data.encode() if isinstance(data, str) else data)
        written.append(path)

    for key, table in result.tables.items():
        put(f"{key}.md", table_markdown(table))
        put(f"{key}.csv", table_csv(table))
        put(f"{key}.json", table_json(table))
    put("results.md", results_markdown(result))
    put("run.json", json.dumps(run_facts(result), indent=1, allow_nan=False) + "\n")
    if result.config.report:
        put("report.html", report_html(result))
        put("contact-sheet.png", contact_sheet(result))
    return written


def run_facts(result: EvalResult) -> dict:
    config = asdict(result.config)
    config["df_cutoff_used"] = {str(s): result.config.df_cutoff_for(s)
                                for s in (result.config.field_size, result.config.small_field_size)}
    return {
        "run": result.run, "config": config, "skipped_metrics": result.skipped_metrics,
        "failed": [{"image": i["path"], "error": i["error"]} for i in result.failed],
        "items": [{"image": i["image"], "kind": i["kind"], "wall_s": round(i["wall_s"], 3),
                   "cpu_s": round(i["cpu_s"], 3), "warnings": i["warnings"],
                   "facts": _jsonable(i.get("facts", {}))} for i in result.items],
    }


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    return value


def run_summary(result: EvalResult) -> str:
    r = result.run
    load = (f"load average (1 min) {r['load_start'][0]} at the start, {r['load_end'][0]} at the end, "
            f"mean {r['load_mean_1min']}, max {r['load_max_1min']}" if r.get("load_start") else "load average unknown")
    return (f"{r['images']} images in {r['wall_s']:.1f} s on {r['jobs']} worker processes "
            f"({r['cpu_count']} cores; {r['cpu_s']:.0f} s of worker CPU); {load}; {r['failed']} failed.")


def results_markdown(result: EvalResult) -> str:
    parts = ["# mcdf eval: the paper's Tables 1-3", "", run_summary(result), ""]
    for item in result.failed:
        parts.append(f"- failed: {item['path']}: {item['error']}")
    parts += [""] + [table_markdown(t) for t in result.tables.values()]
    return "\n".join(parts).rstrip() + "\n"


# ------------------------------------------------------------------------- report


def _uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _caption(table: Table | None, key: str, image: str) -> str:
    if table is None:
        return ""
    try:
        vals = table.row(key).values.get(image, {})
    except StopIteration:
        return ""
    return " · ".join(f"{METRIC_NAMES.get(m, m)} {fmt(m, vals[m])}" for m in table.metrics if m in vals)


def _table_html(table: Table) -> str:
    grouped = any(table.groups)
    head = (["test"] if grouped else []) + ["method", "setting"] + [column_name(table, m) for m in table.metrics] + ["n"]
    best = {}
    for group in table.groups:
        rows = [r for r in table.rows if r.group == group]
        for m in table.metrics:
            vals = [(r.mean(m), r.key) for r in rows if math.isfinite(r.mean(m))]
            if vals:
                best[(group, m)] = (max if table.higher_is_better.get(m, True) else min)(vals)[1]
    out = [f"<h3>{html.escape(table.title)}</h3>", f"<p class=cap>{html.escape(table.caption)}</p>", "<table>",
           "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"]
    for r in table.rows:
        cells = ([r.group] if grouped else []) + [r.method, r.setting]
        tds = "".join(f"<td>{html.escape(c)}</td>" for c in cells)
        for m in table.metrics:
            text = html.escape(fmt(m, r.mean(m)) + ("†" if r.non_finite(m) else ""))
            tds += f"<td class=num>{'<b>' + text + '</b>' if best.get((r.group, m)) == r.key else text}</td>"
        out.append(f"<tr>{tds}<td class=num>{r.n()}</td></tr>")
    out.append("</table>")
    return "\n".join(out)


def _figure(png: bytes | None, label: str, caption: str = "", *, zoom: bool = False, width: int = 128) -> str:
    if png is None:
        return f"<figure class=empty style='width:{width}px'></figure>"
    cls = " class=px" if zoom else ""
    return (f"<figure style='width:{width}px'><img{cls} width={width} height={width} src='{_uri(png)}' "
            f"alt='{html.escape(label)}'><figcaption><b>{html.escape(label)}</b>"
            + (f"<br>{html.escape(caption)}" if caption else "") + "</figcaption></figure>")


def report_html(result: EvalResult) -> str:
    """A static, self-contained HTML page: the tables, then per image its input, the renders of
    every method, zoomed crops and FLIP error maps (magma: black no error, yellow-white most)."""
    cfg = result.config
    w = cfg.thumb
    t = result.tables
    css = """
body{font:14px/1.4 'DejaVu Sans',sans-serif;margin:16px;color:#222;background:#fafafa}
h1{font-size:22px;margin:0 0 4px} h2{margin:28px 0 6px;border-bottom:2px solid #ccc}
h3{margin:14px 0 4px;font-size:15px} .cap{color:#555;max-width:1100px;margin:2px 0 6px}
table{border-collapse:collapse;margin:4px 0 10px;background:#fff}
td,th{border:1px solid #ccc;padding:3px 7px;font-size:13px} th{background:#eee} td.num{text-align:right}
.skip{color:#a33;margin:2px 0 8px;font-size:12px}
.item{background:#fff;border:1px solid #ddd;margin:10px 0;padding:6px 8px}
.blocks{display:flex;flex-wrap:wrap;gap:14px}
.block h4{margin:2px 0;font-size:12px;color:#444} .grid{display:flex;flex-wrap:wrap;gap:4px}
figure{margin:0;font-size:10px;color:#333} figure img{display:block;border:1px solid #bbb;background:#fff}
img.px{image-rendering:pixelated} figure.empty{height:1px}
figcaption{line-height:1.25;margin-top:1px;word-break:break-word}
"""
    body = ["<h1>mcdf eval: the paper's Tables 1-3, reproduced</h1>",
            f"<p class=cap>{html.escape(run_summary(result))}</p>"]
    for item in result.failed:
        body.append(f"<p class=skip>failed: {html.escape(item['path'])}: {html.escape(item['error'])}</p>")
    body.append("<h2>Tables</h2>")
    body += [f"<p class=skip>{html.escape(METRIC_NAMES.get(n, n))}: skipped in every table ({html.escape(why)})</p>"
             for n, why in result.skipped_metrics.items()]
    body += [_table_html(x) for x in t.values()]
    lines = [i for i in result.items if i["kind"] == "lines" and not i["error"]]
    colour = [i for i in result.items if i["kind"] == "colour" and not i["error"]]
    if lines:
        body.append("<h2>Line art (Tables 1 and 2)</h2><p class=cap>Per image: full renders (top), "
                    f"zoomed crops of {w // 2}x{w // 2} input pixels shown at 2x (middle) and FLIP error maps "
                    "against the input (bottom).</p>")
        for item in lines:
            body.append(_lines_html(item, result))
    if colour:
        body.append("<h2>Colour (Table 3)</h2><p class=cap>Per image: the SVG and each method at "
                    f"{min(cfg.zooms)}x (whole image, with FLIP error maps against the SVG), and a {w}x{w} crop at "
                    f"{max(cfg.zooms)}x from the most detailed window, with its FLIP map.</p>")
        for item in colour:
            body.append(_colour_html(item, result))
    return ("<!doctype html>\n<html lang=en><head><meta charset=utf-8><title>mcdf eval report</title>"
            f"<style>{css}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def _line_blocks(result: EvalResult) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """(table key, heading, [(row key, label)]) of the line-art rows present."""
    blocks = []
    for key, prefix in (("table1", ""), ("table2", "thin-"), ("table2", "small-")):
        table = result.tables.get(key)
        if table is None:
            continue
        rows = [r for r in table.rows if r.key.startswith(prefix)]
        if rows:
            head = ("Table 1: " + rows[0].setting.split(",")[0] + ", cutoff 0.5") if key == "table1" else \
                f"Table 2: {rows[0].group}"
            blocks.append((key, head, [(r.key, f"{r.method} {r.setting.split('fields, ')[-1].split(' (')[0]}")
                                      for r in rows]))
    return blocks


def _lines_html(item: dict, result: EvalResult) -> str:
    tiles, w, img = item["tiles"], result.config.thumb, item["image"]
    parts = [f"<div class=item><h3>{html.escape(img)}</h3><div class=blocks>",
             "<div class=block><h4>input</h4><div class=grid style='flex-direction:column'>",
             _figure(tiles.get("input"), "input"), _figure(tiles.get("input-crop"), "input, crop", zoom=True),
             "</div></div>"]
    for table_key, head, rows in _line_blocks(result):
        table = result.tables[table_key]
        cols = []
        for key, label in rows:
            name = f"{table_key}/{key}"
            cols.append("<div class=grid style='flex-direction:column'>"
                        + _figure(tiles.get(name), label, _caption(table, key, img))
                        + _figure(tiles.get(name + "-crop"), f"{label}, crop", zoom=True)
                        + _figure(tiles.get(name + "-flip"), f"{label}, FLIP") + "</div>")
        parts.append(f"<div class=block><h4>{html.escape(head)}</h4><div class=grid>{''.join(cols)}</div></div>")
    parts.append("</div></div>")
    return "".join(parts)


def _colour_html(item: dict, result: EvalResult) -> str:
    cfg, tiles, img = result.config, item["tiles"], item["image"]
    table = result.tables.get("table3")
    zmin, zmax = min(cfg.zooms), max(cfg.zooms)
    names = (("raster", f"raster {cfg.input_size}"), ("mcdf", "RelSDF + RegSDF"), ("budget", "equal-bytes raster"))
    full = [_figure(tiles.get("truth"), f"SVG at {zmin}x")]
    full += [_figure(tiles.get(f"table3/{zmin}x-{n}"), label, _caption(table, f"{zmin}x-{n}", img)) for n, label in names]
    full_flip = ["<figure class=empty style='width:128px'></figure>"]
    full_flip += [_figure(tiles.get(f"table3/{zmin}x-{n}-flip"), f"{label}, FLIP") for n, label in names]
    zoom = [_figure(tiles.get("truth-zoom"), f"SVG at {zmax}x", zoom=True)]
    zoom += [_figure(tiles.get(f"table3/{zmax}x-{n}-zoom"), f"{label} {zmax}x", _caption(table, f"{zmax}x-{n}", img),
                     zoom=True) for n, label in names]
    zoom_flip = ["<figure class=empty style='width:128px'></figure>"]
    zoom_flip += [_figure(tiles.get(f"table3/{zmax}x-{n}-zoomflip"), f"{label} {zmax}x, FLIP") for n, label in names]
    cut = item["facts"].get("cutoff")
    cut = f"{cut:.3f}" if isinstance(cut, float) else cut
    return (f"<div class=item><h3>{html.escape(img)}</h3><div class=blocks>"
            f"<div class=block><h4>{zmin}x, whole image (mcdf cutoff {cut})</h4><div class=grid>{''.join(full)}</div>"
            f"<div class=grid>{''.join(full_flip)}</div></div>"
            f"<div class=block><h4>{zmax}x crop</h4><div class=grid>{''.join(zoom)}</div>"
            f"<div class=grid>{''.join(zoom_flip)}</div></div></div></div>")


def contact_sheet(result: EvalResult, *, per_kind: int = 6) -> bytes:
    """A PNG: for up to ``per_kind`` images of each kind (evenly spread), a labelled row of tiles.

    Line art: input, then each method's render, with the input's zoomed crop and the
    methods' crops in a second row. Colour: the SVG and each method at the lowest zoom, and
    the crops at the highest zoom with their FLIP maps.
    """
    from PIL import Image, ImageDraw, ImageFont

    cfg = result.config
    side = cfg.thumb
    label_h = 14
    try:
        font = ImageFont.load_default(size=11)
    except TypeError:
        font = ImageFont.load_default()

    def pick(kind):
        items = [i for i in result.items if i["kind"] == kind and not i["error"] and i["tiles"]]
        if len(items) <= per_kind:
            return items
        idx = np.linspace(0, len(items) - 1, per_kind).round().astype(int)
        return [items[i] for i in dict.fromkeys(idx)]

    rows: list[list[tuple[bytes | None, str]]] = []
    line_cols = [(f"{tk}/{key}", label) for tk, _, keys in _line_blocks(result) for key, label in keys]
    for item in pick("lines"):
        t = item["tiles"]
        rows.append([(t.get("input"), f"{item['image']} input")] + [(t.get(k), lab) for k, lab in line_cols])
        rows.append([(t.get("input-crop"), "crop x2")] + [(t.get(k + "-crop"), lab) for k, lab in line_cols])
    zmin, zmax = min(cfg.zooms), max(cfg.zooms)
    names = (("raster", f"raster {cfg.input_size}"), ("mcdf", "RelSDF+RegSDF"), ("budget", "equal bytes"))
    for item in pick("colour"):
        t = item["tiles"]
        rows.append([(t.get("truth"), f"{item['image']} SVG {zmin}x")]
                    + [(t.get(f"table3/{zmin}x-{n}"), f"{lab} {zmin}x") for n, lab in names]
                    + [(t.get("truth-zoom"), f"SVG {zmax}x crop")]
                    + [(t.get(f"table3/{zmax}x-{n}-zoom"), f"{lab} {zmax}x") for n, lab in names]
                    + [(t.get(f"table3/{zmax}x-{n}-zoomflip"), f"FLIP {n}") for n, _ in names[:2]])
    if not rows:
        rows = [[(None, "no images")]]
    cols = max(len(r) for r in rows)
    sheet = Image.new("RGB", (cols * (side + 4) + 4, len(rows) * (side + label_h + 4) + 4), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for i, row in enumerate(rows):
        for j, (png, label) in enumerate(row):
            x, y = 4 + j * (side + 4), 4 + i * (side + label_h + 4)
            draw.text((x + 1, y), label[:24], fill=(170, 0, 0), font=font)
            if png is None:
                continue
            tile = Image.open(io.BytesIO(png)).convert("RGB")
            if tile.width != side or tile.height != side:
                k = side / max(tile.width, tile.height)
                resample = Image.NEAREST if k > 1 else Image.LANCZOS
                tile = tile.resize((max(1, round(tile.width * k)), max(1, round(tile.height * k))), resample)
            sheet.paste(tile, (x, y + label_h))
            draw.rectangle([x - 1, y + label_h - 1, x + tile.width, y + label_h + tile.height], outline=(180, 180, 180))
    buf = io.BytesIO()
    sheet.save(buf, format="PNG", optimize=True)
    return buf.getvalue()
