"""Outline field metrics: DF and SDF (paper 3.1, after Green 2007), RelSDF (paper 3.2) and
its successors RelSDF 2 and RelSDF 3 (spec outline metrics 4 and 5, docs/outline.md).

All are computed at input resolution. DF, SDF and RelSDF return values in [0, 1], where the
renderer's cutoff (default 0.5) selects the drawn line; RelSDF 2 and 3 return squared
relative distances, which the encoder turns into texel-centre values (``mcdf.encode``).
"""

from __future__ import annotations

import cv2
import numpy as np

from mcdf import hookimpl
from mcdf.distance import distance_to, nearest_source
from mcdf.model import RELSDF2_RANGE, RELSDF3_RANGE
from mcdf.stages import Outline


def sdf_field(outline: Outline, *, spread: float, **_) -> np.ndarray:
    """Signed distance field of the outline mask, normalised to [0, 1].

    ``n = 0.5 + d / (2 * spread)`` with ``d`` the signed distance to the outline's edge
    (positive inside), clamped: 0.5 on the edge, 1 at ``spread`` pixels inside.
    """
    d = outline.signed_distance
    return np.clip(0.5 + d / (2.0 * spread), 0.0, 1.0).astype(np.float32)


def df_field(outline: Outline, *, spread: float, **_) -> np.ndarray:
    """Unsigned distance field from the outline's skeleton (line centres), in [0, 1].

    ``n = 1 - f / (2 * spread)`` with ``f`` the distance to the nearest skeleton pixel:
    1 on line centres, 0 from ``2 * spread`` pixels away. It stores no line thickness.
    """
    f = distance_to(outline.skeleton)
    return np.clip(1.0 - f / (2.0 * spread), 0.0, 1.0).astype(np.float32)


def _ridge_half_widths(outline: Outline) -> np.ndarray:
    """RelSDF's (metric 3) half widths: the largest signed distance in the 3x3 neighbourhood of each
    pixel's nearest skeleton pixel (at least 0.5), as ``Outline.half_width`` was before it became
    sub-pixel and smoothed for RelSDF 2 (``mcdf.plugins.outline.line_half_widths``)."""
    ridge = np.maximum(cv2.dilate(outline.signed_distance, np.ones((3, 3), np.uint8)), 0.5)
    return ridge.ravel()[nearest_source(outline.skeleton)].reshape(outline.mask.shape)


def relsdf_field(outline: Outline, *, base: float = 2.0, rate: float = 10.0, **_) -> np.ndarray:
    """Relative signed distance field (RelSDF, eq. 1-2).

    ``n = 0.5 - log_b(f / w) / r``, clamped to [0, 1], where ``f`` is the distance to the
    line centre and ``w`` the line's half thickness at the nearest skeleton pixel. ``f``
    is taken as ``w - d`` with ``d`` the signed distance to the line's edge, which equals
    the distance to the centre for straight lines and round caps and puts the 0.5 level
    exactly on the (sub-pixel) edge. With b=2, r=10:
    n=1 within w/32 of a line centre, 0.5 at the line's edge (f = w), 0 from 32 w away.
    Because n depends on f/w only, any cutoff scales every line by the same factor, so
    relative thickness is kept.

    Examples
    --------
    A vertical line 5 pixels wide (half thickness 2.5):

    >>> from mcdf.stages import FlatImage
    >>> from mcdf.plugins.outline import extract_outline
    >>> labels = np.zeros((9, 15), np.int32); labels[:, 5:10] = 1
    >>> pal = np.array([[255, 255, 255, 255], [0, 0, 0, 255]], np.uint8)
    >>> field = relsdf_field(extract_outline(FlatImage(labels, pal)))
    >>> [round(float(v), 3) for v in field[4, 7:15]]
    [1.0, 0.632, 0.532, 0.474, 0.432, 0.358, 0.326, 0.3]
    """
    if not outline.skeleton.any():
        return np.zeros(outline.mask.shape, np.float32)
    # The paper's widths (3x3 ridge at the nearest skeleton pixel), not Outline.half_width:
    # RelSDF's files stay as they were when RelSDF 2 got sub-pixel, smoothed widths.
    w = _ridge_half_widths(outline)
    # f = w - d: the distance to the line centre, from the sub-pixel edge distance d
    # (exact for straight lines and round caps, and free of the skeleton's pixel jitter).
    f = np.maximum(w - outline.signed_distance, 0.0)
    with np.errstate(divide="ignore"):
        n = 0.5 - np.log(f / w) / (np.log(base) * rate)
    return np.clip(n, 0.0, 1.0).astype(np.float32)


#: RelSDF 2 values above 1 that the field keeps for the averaging over texels: ``(f / w)^2 / R^2``
#: up to ``f / w`` = 1.5 R (see :func:`relsdf2_field`).
RELSDF2_AVERAGED_UP_TO = 2.25


def relsdf2_field(outline: Outline, **_) -> np.ndarray:
    """RelSDF 2 (spec metric 4): the squared relative distance ``(f / w)^2 / R^2``, up to 2.25.

    ``f`` and ``w`` as for :func:`relsdf_field` (``f = w - d``). Eq. 2 is applied after sampling:
    a renderer recovers ``f / w = R sqrt(n)`` and draws ``f / w <= b^(r (0.5 - c))``, so a cutoff
    scales every line by the same factor as RelSDF's. Unlike RelSDF's logarithm, ``(f / w)^2``
    is a quadratic polynomial across a straight line of constant width (``f`` = distance to
    the centre line), which bicubic (Catmull-Rom) sampling reproduces exactly: lines thinner
    than a texel, and lines lying between texel centres, keep their width, and thick lines'
    edges are free of RelSDF's bilinear waves. 0.5 is no longer the edge (``n = 1 / R^2``, 0.111
    with R = 3).

    The file stores texel-centre values, clamped to [0, 1]: the encoder averages this field
    over each texel's square and subtracts the variance of the distance over the square
    (``mcdf.encode``), which gives the centre value where the field is quadratic over the
    square. The field is therefore **not** clamped at 1 here but only at
    ``RELSDF2_AVERAGED_UP_TO`` (``f / w`` = 4.5 with R = 3): a texel whose square reaches past
    ``f / w`` = R would otherwise average the clamp, not the quadratic, and come out low.
    Lines about one texel wide (``w`` = half a texel, ``f / w`` = R at 1.5 texels from the
    centre) have such texels right beside them: with the clamp before averaging they were
    drawn 21 % too thick at cutoff 0.35 and at 57 % of eq. 2's width at 0.65, without it at
    111 % and 87 % (exact centre values give 112 % and 86 %: the rest is the bicubic of a clamped
    quadratic, `docs/outline.md`); lines wider than about three texels do not change.

    Examples
    --------
    >>> from mcdf.stages import FlatImage
    >>> from mcdf.plugins.outline import extract_outline
    >>> labels = np.zeros((9, 15), np.int32); labels[:, 5:10] = 1
    >>> pal = np.array([[255, 255, 255, 255], [0, 0, 0, 255]], np.uint8)
    >>> field = relsdf2_field(extract_outline(FlatImage(labels, pal)))
    >>> [round(float(v), 3) for v in field[4, 7:15]]
    [0.0, 0.018, 0.071, 0.16, 0.285, 0.464, 0.674, 0.922]
    """
    if not outline.skeleton.any():
        return np.ones(outline.mask.shape, np.float32)
    return _squared_relative_distance(outline, RELSDF2_RANGE)


def _squared_relative_distance(outline: Outline, scale: float) -> np.ndarray:
    """``(f / w)^2 / scale^2``, ``f = w - d``, up to :data:`RELSDF2_AVERAGED_UP_TO` (RelSDF 2 and 3)."""
    # The same operations in place: one array besides the scaled widths (the widths are
    # read, never written).
    w = np.asarray(outline.half_width, np.float32)
    ratio = np.subtract(w, outline.signed_distance)
    np.maximum(ratio, 0.0, out=ratio)
    ratio /= w * np.float32(scale)
    np.multiply(ratio, ratio, out=ratio)
    np.minimum(ratio, np.float32(RELSDF2_AVERAGED_UP_TO), out=ratio)
    return ratio.astype(np.float32, copy=False)


def relsdf3_field(outline: Outline, **_) -> np.ndarray:
    """RelSDF 3 (spec metric 5, the default ``relsdf``): ``(f / w)^2 / R^2`` with ``R = 5``, up to 2.25.

    The same squared relative distance as :func:`relsdf2_field`, with RelSDF 3's range: the
    encoder averages it over each texel's square, subtracts the distance's variance and stores
    the **square root** of the texel-centre value, ``clamp(f / (w R))``, linear in ``f / w``
    (``mcdf.encode``). A renderer squares each tap before the bicubic weights, so across a
    straight line it still interpolates the quadratic ``(f / w)^2`` exactly, while the linear
    store keeps 8-bit steps of ``R / 255`` in ``f / w`` at every distance (RelSDF 2's squared
    store has none near the line centre, where cutoffs above 0.5 draw) and ``R = 5`` keeps
    the taps two texels from a line one texel wide unclamped (RelSDF 2's ``R = 3`` clamps them,
    which drew such lines 11 % too thick at cutoff 0.35 and 13 % too thin at 0.65).

    Examples
    --------
    >>> from mcdf.stages import FlatImage
    >>> from mcdf.plugins.outline import extract_outline
    >>> labels = np.zeros((9, 15), np.int32); labels[:, 5:10] = 1
    >>> pal = np.array([[255, 255, 255, 255], [0, 0, 0, 255]], np.uint8)
    >>> field = relsdf3_field(extract_outline(FlatImage(labels, pal)))
    >>> [round(float(np.sqrt(v)), 3) for v in field[4, 7:15]]
    [0.0, 0.08, 0.16, 0.24, 0.32, 0.409, 0.492, 0.576]
    """
    if not outline.skeleton.any():
        return np.full(outline.mask.shape, RELSDF_AVERAGED_UP_TO, np.float32)
    return _squared_relative_distance(outline, RELSDF3_RANGE)


#: Squared RelSDF 3 values above 1 kept for the averaging over texels (``f / w`` up to 1.5 R).
RELSDF_AVERAGED_UP_TO = RELSDF2_AVERAGED_UP_TO


@hookimpl
def mcdf_register_stages(register):
    register("field_metric", "df", df_field, description="Distance from line centres (no thickness)")
    register("field_metric", "sdf", sdf_field, description="Signed distance to the outline edge (Green 2007)")
    register("field_metric", "relsdf", relsdf_field, description="Relative SDF: log distance over line thickness")
    register("field_metric", "relsdf2", relsdf2_field,
             description="RelSDF 2: squared distance over line thickness, eq. 2 after bicubic sampling")
    register("field_metric", "relsdf3", relsdf3_field,
             description="RelSDF 3: distance over line thickness, squared per tap, eq. 2 after bicubic sampling")
