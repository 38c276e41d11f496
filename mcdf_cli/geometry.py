"""Texel geometry shared by the encoder and its stages: how input pixels map onto field texels.

Conventions (as in :mod:`mcdf.stages`): pixel (x, y) has its centre at (x + 0.5, y + 0.5).
"""

from __future__ import annotations

import cv2
import numpy as np


def field_shape(width: int, height: int, size: int) -> tuple[int, int]:
    """(width, height) in texels of fields whose longest side is ``size``, keeping the aspect ratio."""
    longest = max(width, height)
    return max(1, round(width * size / longest)), max(1, round(height * size / longest))


def texel_centres(source: int, target: int) -> np.ndarray:
    """Source pixel under each target texel centre when ``source`` pixels map onto ``target`` texels."""
    return np.minimum(((np.arange(target) + 0.5) * source / target).astype(np.int64), source - 1)


def fit_inside(image, width: int, height: int) -> tuple[int, int]:
    """The largest (width, height) with the aspect ratio of ``image``'s source that fits in ``width`` x ``height``."""
    sw, sh = image.source_size
    if not (sw and sh):
        sw, sh = image.width, image.height
    scale = min(width / sw, height / sh)
    return max(1, min(width, round(sw * scale))), max(1, min(height, round(sh * scale)))


#: Table types a byte lookup (``cv2.LUT``) returns as they are.
_LUT_TYPES = (np.uint8, np.int8, np.uint16, np.int16, np.int32, np.float32, np.float64)


def per_pixel(table: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``table[labels]``: a per-label value (a region's ID, colour, ...) at every pixel of a label map.

    For an (H, W) map whose labels all index a table of at most 256 entries this is a byte
    table lookup (``cv2.LUT``, about 20x faster than numpy's gather from int32 indices);
    otherwise numpy indexing, which also raises for labels past the table (and serves tiny
    maps, which OpenCV may read as a scalar).
    """
    table = np.asarray(table)
    kind = np.uint8 if table.dtype == np.bool_ else table.dtype.type
    if (labels.ndim == 2 and labels.size > 64 and labels.dtype in (np.uint8, np.uint16, np.int16, np.int32)
            and table.ndim == 1 and 0 < len(table) <= 256 and kind in _LUT_TYPES):
        low, high, _, _ = cv2.minMaxLoc(labels)
        if low >= 0 and high < len(table):
            lut = np.zeros(256, kind)
            lut[: len(table)] = table.view(kind) if table.dtype == np.bool_ else table
            found = cv2.LUT(labels if labels.dtype == np.uint8 else labels.astype(np.uint8), lut)
            return found.view(np.bool_) if table.dtype == np.bool_ else found
    return table[labels]
