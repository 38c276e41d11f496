"""The colour layer beneath an outline: fills that reach the outline's drawn edge.

An outline stage gives each outline pixel the colour of the nearest non-outline pixel
(paper, Fig. 4), so the fills either side of a line meet beneath it. The pixels along a
line's edge are antialiased: a fill ``F`` against the outline colour ``O`` is a mix
``a F + (1 - a) O``. Where that mix happens to lie near a third palette colour ``X`` (a
light grey against black reads as a darker grey the image also uses), the flatten stage
labels those edge pixels ``X``: a strip one pixel wide between the fill and the line. The
outline pixels behind the strip then take ``X``, and the fill ends where the strip begins,
up to a pixel short of the outline's drawn edge; magnified, ``X`` shows through the gap
(OpenMoji 1F39A: a light grey fill 0.37 texel short of a straight edge, a darker grey
hairline along it at 16x), and a thinner outline (a cutoff below 0.5) reveals ``X`` instead
of the fill.

:func:`edge_mix_fills` finds such strip pixels and :func:`with_edge_fills` labels them as
their fill. The outline's distance and the colour layer beneath it should both come from the
result (an outline stage calls it on the flat image once it knows the outline's mask): the
outline's edge then lies inside the strip pixel, where its mix says (the line was drawn up
to 0.75 px too thin there: the strip counted as a colour of its own, so the edge sat on its
far side), and the fill runs up to that edge and on beneath the line. The colour layer
alone trades one error for another: a fill that reaches an edge drawn too thin shows the
fill where the truth is dark (1F3AC at 4x of 256 fields over black: 37.8 -> 36.3 dB).
"""

from __future__ import annotations

import cv2
import numpy as np

from mcdf.distance import premultiplied
from mcdf.stages import FlatImage

#: Largest distance (premultiplied RGBA, 0-1 units) of a pixel's colour from the mix of the fill
#: beyond it and the outline next to it for the pixel to be read as that mix.
MIX_TOLERANCE = 0.04
#: The fill's share of such a mix lies strictly between these (a pixel that is nearly all fill or
#: all outline is labelled as one of them already).
MIX_SHARE = (0.04, 0.96)
#: A strip pixel has no pixel of its own label farther from the outline (not next to it) within
#: this many pixels (a square): the strip is one pixel thick, not the tip of a region of its own.
STRIP_REACH = 2
#: The eight directions from a pixel to a neighbour, as (dy, dx).
_DIRECTIONS = ((0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def edge_mix_fills(flat: FlatImage, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Non-outline pixels next to the outline that are a mix of the fill beyond them and the outline.

    A pixel ``p`` qualifies when, for some direction ``d``, ``p + d`` is an outline pixel, ``p - d``
    a non-outline pixel of another label ``F`` than ``p``'s, and ``p``'s source colour is
    ``a F + (1 - a) O`` (``O``: the colour of ``p + d``) within :data:`MIX_TOLERANCE`, with ``a``
    inside :data:`MIX_SHARE`.

    Returns the flat indices of those pixels, the label ``F`` of each and its share ``a`` (the
    best fitting direction's, ties to the first of :data:`_DIRECTIONS`).
    """
    h, w = mask.shape
    none = np.zeros(0, np.int64)
    if flat.source is None or not mask.any() or mask.all():
        return none, none, np.zeros(0, np.float32)
    observed = flat.observed if flat.observed is not None else premultiplied(flat.source).reshape(-1, 4)
    m8 = mask.view(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    near = (cv2.dilate(m8, kernel) > m8).ravel()  # outside, next to the outline
    labels = flat.labels.ravel()
    if labels.size > 64 and 0 <= flat.labels.min() and flat.labels.max() < 255:
        # Only a pixel with a non-outline 8-neighbour of another label can qualify (``p - d``):
        # the labels' largest and least over the non-outline neighbours, where byte labels allow.
        own = flat.labels.astype(np.uint8)
        off_line = cv2.compare(m8, 0, cv2.CMP_EQ)  # 255 off the outline
        largest = cv2.dilate(cv2.bitwise_and(own, off_line), kernel)  # the line's pixels as 0
        least = cv2.erode(cv2.bitwise_or(own, cv2.bitwise_not(off_line)), kernel)  # ... as 255
        other = cv2.bitwise_or(cv2.compare(largest, own, cv2.CMP_NE), cv2.compare(least, own, cv2.CMP_NE))
        p = np.flatnonzero(near & (other.ravel() > 0))
    else:
        p = np.flatnonzero(near)
    py, px = np.divmod(p, w)
    flat_mask = mask.ravel()
    palette = premultiplied(flat.palette)
    obs = observed[p]
    own = labels[p]
    best = np.full(len(p), np.inf, np.float32)
    fill = np.full(len(p), -1, np.int64)
    share = np.zeros(len(p), np.float32)
    for dy, dx in _DIRECTIONS:
        oy, ox, fy, fx = py + dy, px + dx, py - dy, px - dx
        inside = (oy >= 0) & (oy < h) & (ox >= 0) & (ox < w) & (fy >= 0) & (fy < h) & (fx >= 0) & (fx < w)
        o = np.where(inside, oy * w + ox, 0)
        f = np.where(inside, fy * w + fx, 0)
        beyond = labels[f]
        ok = inside & flat_mask[o] & ~flat_mask[f] & (beyond != own)
        if not ok.any():
            continue
        at = np.flatnonzero(ok)
        c_o, c_f = palette[labels[o[at]]], palette[beyond[at]]
        axis = c_f - c_o
        norm2 = np.einsum("ij,ij->i", axis, axis)
        seen = obs[at] - c_o
        a = np.einsum("ij,ij->i", seen, axis) / np.maximum(norm2, 1e-12)
        seen -= np.clip(a, 0.0, 1.0)[:, None] * axis
        residual = np.sqrt(np.einsum("ij,ij->i", seen, seen))
        fits = (norm2 > 0.01) & (residual <= MIX_TOLERANCE) & (a > MIX_SHARE[0]) & (a < MIX_SHARE[1])
        better = fits & (residual < best[at])
        best[at[better]] = residual[better]
        fill[at[better]] = beyond[at[better]]
        share[at[better]] = a[better]
    found = np.flatnonzero(fill >= 0)
    # A strip is one pixel thick: a pixel with its own label on a pixel off the outline's edge
    # within STRIP_REACH (the label's own area: the tip of a region that ends at the line) keeps it.
    if found.size:
        r = STRIP_REACH
        fy, fx, label = py[found], px[found], own[found]
        edge_or_line = near | flat_mask  # the pixels that are no region's own area here
        thick = np.zeros(found.size, bool)
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                y, x = fy + dy, fx + dx
                inside = (y >= 0) & (y < h) & (x >= 0) & (x < w)
                q = np.where(inside, y * w + x, 0)
                thick |= inside & ~edge_or_line[q] & (labels[q] == label)
        found = found[~thick]
    return p[found], fill[found], share[found]


def with_edge_fills(flat: FlatImage, mask: np.ndarray) -> FlatImage:
    """``flat`` with the edge-mix strips along the outline ``mask`` labelled as their fill.

    The pixels of :func:`edge_mix_fills` take their fill's label ``F``; everything else,
    palette and source included, is ``flat``'s (``flat`` itself where there is no such
    pixel). The outline is unchanged (the strips are no outline colour either way). Both the
    outline's distance and the colour layer beneath it should come from the result: the
    outline's edge then lies inside the strip pixel, where its ``F``/``O`` mix says, and the
    fill runs up to it and on beneath the line.
    """
    strip, fill, _ = edge_mix_fills(flat, mask)
    if strip.size == 0:
        return flat
    labels = flat.labels.copy()
    labels.ravel()[strip] = fill
    return FlatImage(labels=labels, palette=flat.palette, source=flat.source, observed=flat.observed,
                     noise=flat.noise, settings=flat.settings)
