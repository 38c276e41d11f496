"""The evaluation protocol: settings, rows of the tables, the images compared, one image's work."""

from __future__ import annotations

import io
import math
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mcdf.colours import WHITE, over_white
from mcdf.errors import McdfError
from mcdf.evaluation.metrics import mean_of, measure, render_region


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

    source = mcdf.load_image(path, input_size=config.input_size)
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
    source = mcdf.load_image(path, input_size=config.input_size)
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
        truth = over_white(mcdf.load_image(path, input_size=z * config.input_size))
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
    from mcdf.threads import pin_threads

    pin_threads(1)  # one process per core already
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
