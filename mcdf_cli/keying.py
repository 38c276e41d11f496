"""Keying out a flat background: a JPEG's or a screenshot's white (or any flat colour) made transparent.

Only the background is keyed: the pixels within the noise tolerance of the key colour that
are connected to the image's border. A fill of the same colour inside the sprite (the white of
an eye) stays. The antialiased pixels along the background's edge are unmixed from the key
colour, as the encoder unmixes edges against transparency: a pixel ``c`` that covers ``a`` of
a colour ``f`` over the key ``k`` is ``c = a f + (1 - a) k``; ``a`` is the smallest coverage
that keeps ``f`` a colour (every channel in 0..255), so edges keep their sub-pixel position.
"""

from __future__ import annotations

import cv2
import numpy as np

#: Largest channel difference from the key that still counts as background (JPEG noise at q50 is
#: a few levels; its ringing next to dark lines reaches about 20).
DEFAULT_TOLERANCE = 24
#: 'auto' keys the border's colour only when this share of the border pixels is that colour.
FLAT_BORDER_SHARE = 0.9


def border_key(rgba: np.ndarray, tolerance: int = DEFAULT_TOLERANCE) -> tuple[int, int, int] | None:
    """The colour of a flat, opaque border (the median of the border pixels), or None when there is none.

    Parameters
    ----------
    rgba : (H, W, 4) ndarray of uint8
    tolerance : int
        Largest channel difference from the median that counts as the same colour.
    """
    edge = np.concatenate([rgba[0], rgba[-1], rgba[1:-1, 0], rgba[1:-1, -1]]).astype(np.int16)
    if (edge[:, 3] < 255).mean() > 1 - FLAT_BORDER_SHARE:  # already transparent: nothing to key
        return None
    key = np.median(edge[:, :3], axis=0).round().astype(np.int16)
    near = (np.abs(edge[:, :3] - key).max(axis=1) <= tolerance).mean()
    return tuple(int(v) for v in key) if near >= FLAT_BORDER_SHARE else None


def key_background(rgba: np.ndarray, key: tuple[int, int, int], tolerance: int = DEFAULT_TOLERANCE) -> np.ndarray:
    """``rgba`` with the background of colour ``key`` made transparent and its edge unmixed.

    Parameters
    ----------
    rgba : (H, W, 4) ndarray of uint8
        Straight alpha.
    key : (r, g, b) of int
    tolerance : int
        Largest channel difference from ``key`` that counts as background.

    Returns
    -------
    (H, W, 4) ndarray of uint8
        A new image: background pixels (0, 0, 0, 0); the two-pixel band along the
        background's edge unmixed; every other pixel as it was.
    """
    rgb = rgba[..., :3].astype(np.float32)
    k = np.asarray(key, np.float32)
    near = (np.abs(rgb - k).max(axis=2) <= tolerance) & (rgba[..., 3] > 0)
    count, labels = cv2.connectedComponents(near.view(np.uint8), connectivity=8)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    background = np.isin(labels, border[border > 0])
    if not background.any():
        return rgba.copy()
    band = cv2.dilate(background.view(np.uint8), np.ones((3, 3), np.uint8), iterations=2).view(bool) & ~background
    out = rgba.copy()
    out[background] = 0
    c = rgb[band]
    # the least coverage a that keeps f = k + (c - k) / a within 0..255 in every channel
    room = np.where(c >= k, 255.0 - k, k)
    a = np.clip(np.max(np.abs(c - k) / np.maximum(room, 1e-3), axis=1), 1.0 / 255, 1.0)
    f = np.clip(k + (c - k) / a[:, None], 0, 255)
    out[band, :3] = np.rint(f).astype(np.uint8)
    out[band, 3] = np.rint(a * rgba[..., 3][band]).astype(np.uint8)
    return out
