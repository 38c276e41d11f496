"""Euclidean distance transforms shared by the stages (thin wrappers over OpenCV).

Distances are measured between pixel centres, in pixels. A pixel's boundary lies half a
pixel from its centre, which :func:`signed_distance` accounts for.
"""

from __future__ import annotations

import cv2
import numpy as np

#: Distance reported where there is nothing to measure to (an empty mask).
FAR = np.float32(1e6)


def distance_to(mask: np.ndarray) -> np.ndarray:
    """Distance from every pixel to the nearest pixel where ``mask`` is True (exact EDT).

    Parameters
    ----------
    mask : (H, W) ndarray of bool

    Returns
    -------
    (H, W) ndarray of float32
        0 on the mask; :data:`FAR` everywhere if the mask is empty.

    Examples
    --------
    >>> m = np.zeros((1, 5), bool); m[0, 0] = True
    >>> distance_to(m).tolist()
    [[0.0, 1.0, 2.0, 3.0, 4.0]]
    """
    if not mask.any():
        return np.full(mask.shape, FAR, np.float32)
    return cv2.distanceTransform((~mask).view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def signed_distance(mask: np.ndarray) -> np.ndarray:
    """Signed distance to the boundary of ``mask``: positive inside, negative outside.

    The boundary is the pixel edges between mask and non-mask pixels, so a mask pixel
    next to a non-mask pixel gets +0.5 and its neighbour -0.5.

    Examples
    --------
    >>> m = np.zeros((1, 6), bool); m[0, :3] = True
    >>> signed_distance(m).tolist()
    [[2.5, 1.5, 0.5, -0.5, -1.5, -2.5]]
    """
    if not mask.any():
        return np.full(mask.shape, -FAR, np.float32)
    if mask.all():
        return np.full(mask.shape, FAR, np.float32)
    inside = distance_to(~mask)
    outside = distance_to(mask)
    return np.where(mask, inside - 0.5, 0.5 - outside).astype(np.float32)


def nearest_source(mask: np.ndarray) -> np.ndarray:
    """Flat index (into ``mask.ravel()``) of the nearest True pixel of ``mask``, per pixel.

    Uses OpenCV's 5x5 chamfer approximation of the Euclidean metric, which can pick a
    neighbour of the exact nearest pixel in near-ties. ``mask`` must not be empty.

    Examples
    --------
    >>> m = np.zeros((1, 4), bool); m[0, 0] = m[0, 3] = True
    >>> nearest_source(m).tolist()
    [[0, 0, 3, 3]]
    """
    sources = np.flatnonzero(mask.ravel())
    if sources.size == 0:
        raise ValueError("nearest_source needs at least one True pixel")
    _, labels = cv2.distanceTransformWithLabels(
        (~mask).view(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    # OpenCV numbers the source pixels 1..N in raster order.
    return sources[labels - 1]
