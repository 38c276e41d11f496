"""Euclidean distance transforms shared by the stages (thin wrappers over OpenCV).

Distances are measured between pixel centres, in pixels. A pixel's boundary lies half a
pixel from its centre, which :func:`signed_distance` accounts for.
"""

from __future__ import annotations

from functools import lru_cache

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


def premultiplied(rgba: np.ndarray) -> np.ndarray:
    """uint8 straight-alpha RGBA (..., 4) to premultiplied float32 in [0, 1]."""
    c = rgba.astype(np.float32) * np.float32(1 / 255)
    c[..., :3] *= c[..., 3:4]
    return c


def subpixel_signed_distance(
    mask: np.ndarray,
    observed: np.ndarray,
    label_colour: np.ndarray,
    *,
    tolerance: float = 0.1,
    nearest_in: np.ndarray | None = None,
) -> np.ndarray:
    """Signed distance to the edge of ``mask``, placed with sub-pixel accuracy from antialiasing.

    A binary mask puts every edge on pixel boundaries, so its distance field draws
    staircases and facets. The source's antialiased edge pixels say where the edge
    really lies: a pixel whose colour is a mix ``a * c_in + (1 - a) * c_out`` of the
    colours on either side is a fraction ``a`` inside. Along the line from a boundary
    pixel to its nearest pixel across the edge the two coverages add up to the edge's
    position, and every other pixel measures its distance to the edge through the
    nearest boundary pixel across (as the "anti-aliased EDT" of Gustavson and Strand,
    2011, to first order). Where a pixel is no such two-colour mix (a third colour
    covers the edge, as an outline does over region boundaries) its coverage is taken
    as binary, which gives :func:`signed_distance` exactly.

    Parameters
    ----------
    mask : (H, W) ndarray of bool
    observed : (H, W, 4) ndarray of float32
        The source image, premultiplied (:func:`premultiplied`).
    label_colour : (H, W, 4) ndarray of float32
        The flat colour each pixel was given, premultiplied.
    tolerance : float
        Largest distance (premultiplied RGBA, 0-1 units) of a pixel's colour from the
        two-colour mix for its coverage to be trusted.
    nearest_in : (H, W) ndarray of int, optional
        ``nearest_source(mask)``, if the caller has it already.

    Returns
    -------
    (H, W) ndarray of float32, positive inside.
    """
    if not mask.any() or mask.all():
        return signed_distance(mask)
    h, w = mask.shape
    flat_mask = mask.ravel()
    nearest_in = (nearest_source(mask) if nearest_in is None else nearest_in).ravel()
    nearest_out = nearest_source(~mask).ravel()
    across = np.where(flat_mask, nearest_out, nearest_in)  # nearest pixel on the other side

    # Coverage of the boundary pixels (those are the only pixels "across" ever points at).
    in_band = np.zeros(h * w, bool)
    in_band[across] = True
    in_band[across[across]] = True
    band = np.flatnonzero(in_band)
    inside = flat_mask[band]
    obs = observed.reshape(-1, 4)[band]
    own = label_colour.reshape(-1, 4)[band]
    other = label_colour.reshape(-1, 4)[across[band]]
    c_in = np.where(inside[:, None], own, other)
    c_out = np.where(inside[:, None], other, own)
    axis = c_in - c_out
    norm2 = np.einsum("ij,ij->i", axis, axis)
    alpha = np.einsum("ij,ij->i", obs - c_out, axis) / np.maximum(norm2, 1e-12)
    alpha = np.clip(alpha, 0.0, 1.0)
    residual = np.linalg.norm(obs - c_out - alpha[:, None] * axis, axis=1)
    trusted = (norm2 > 0.01) & (residual <= tolerance)
    alpha = np.where(trusted, alpha, inside.astype(np.float32))
    coverage = np.zeros(h * w, np.float32)
    coverage[band] = alpha

    # Signed distance from each boundary pixel's centre to the edge.
    edge = np.zeros(h * w, np.float32)
    partner = across[band]
    edge[band] = coverage[band] + coverage[partner] - np.where(inside, 0.5, 1.5)

    ty, tx = np.divmod(across, w)
    yy, xx = _grid(h, w)
    dist = np.hypot((ty - yy).astype(np.float32), (tx - xx).astype(np.float32))
    offset = edge[across]
    return np.where(flat_mask, dist + offset, offset - dist).reshape(h, w)


@lru_cache(maxsize=8)
def _grid(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    yy, xx = np.divmod(np.arange(h * w, dtype=np.int32), np.int32(w))
    yy.flags.writeable = xx.flags.writeable = False
    return yy, xx
