"""Quality metrics of the evaluation: which can run here, and measuring with them."""

from __future__ import annotations

import math
import warnings

import numpy as np

from mcdf.errors import McdfError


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
    rendered and cropped. Every channel of the file is cut to the window, its corner channels
    (``cRNR``) too.
    """
    import dataclasses

    import mcdf

    x, y, bw, bh = box
    k = width // image.width
    if k < 2 or k % 2 or width != k * image.width or height != k * image.height:
        return mcdf.render(image, width=width, height=height, **options)[y : y + bh, x : x + bw]
    margin = 4
    tx0, ty0 = max(0, x // k - margin) & ~1, max(0, y // k - margin) & ~1
    tx1, ty1 = min(image.width, -(-(x + bw) // k) + margin), min(image.height, -(-(y + bh) // k) + margin)

    def cut(channel):  # every per-texel channel, the corner channels (cRNR) included
        return None if channel is None else np.ascontiguousarray(channel[..., ty0:ty1, tx0:tx1])

    sub = dataclasses.replace(
        image, region_fields=cut(image.region_fields), region_indices=cut(image.region_indices),
        outline=cut(image.outline), outline_indices=cut(image.outline_indices), corners=cut(image.corners),
        source_size=((tx1 - tx0) * k, (ty1 - ty0) * k), info={}, frames=[], frame_padding=0)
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
