"""Texel geometry shared by the encoder and its stages: how input pixels map onto field texels.

Conventions (as in :mod:`mcdf.stages`): pixel (x, y) has its centre at (x + 0.5, y + 0.5).
"""

from __future__ import annotations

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
