"""Outline extraction: dark strokes, their Zhang-Suen skeleton and line thickness.

The outline is taken out of the colour regions (each outline pixel is given to the
nearest non-outline colour) so that regions meet beneath it (paper, Fig. 4): the outline
channel then draws over a seamless colour layer, and thinning the outline at render time
(a higher cutoff) reveals colour, never a gap.
"""

from __future__ import annotations

import cv2
import numpy as np

from mcdf import hookimpl
from mcdf.distance import nearest_source
from mcdf.stages import FlatImage, Outline


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Relative luminance (Rec. 709 weights) of sRGB colours in [0, 255], in [0, 1]."""
    linear = (np.asarray(rgb, np.float64) / 255.0) ** 2.2
    return linear @ np.array([0.2126, 0.7152, 0.0722])


def zhang_suen_skeleton(mask: np.ndarray) -> np.ndarray:
    """Zhang-Suen skeleton (OpenCV contrib), completed with the medial axis where thinning loses lines.

    Zhang-Suen thinning erases some shapes entirely (short or two-pixel-thick diagonal
    strokes) and prunes short branches (a stroke end poking out past another line), so
    those lines would vanish from any field built on the skeleton. Medial-axis pixels
    are added back: two neighbouring pixels straddle the medial axis when their nearest
    edge points lie in opposite directions (more than 90 degrees apart), which also
    leaves out the spurs of convex corners. Every added pixel is the
    centre of a disc inside the outline, so the additions never widen a line.

    Parameters
    ----------
    mask : (H, W) ndarray of bool

    Returns
    -------
    (H, W) ndarray of bool
    """
    if not mask.any():
        return np.zeros_like(mask)
    thin = cv2.ximgproc.thinning(mask.view(np.uint8) * 255, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN) > 0
    if mask.all():
        return thin
    h, w = mask.shape
    fy, fx = np.divmod(nearest_source(~mask), w)  # nearest non-outline pixel
    yy, xx = np.mgrid[0:h, 0:w]
    vy, vx = (fy - yy).astype(np.float32), (fx - xx).astype(np.float32)
    medial = np.zeros_like(mask)
    for dy, dx in ((0, 1), (1, 0)):
        a = (slice(0, h - dy), slice(0, w - dx))
        b = (slice(dy, h), slice(dx, w))
        # Neighbours whose nearest edge points lie in opposite directions straddle the axis.
        opposite = vy[a] * vy[b] + vx[a] * vx[b] < 0
        far = mask[a] & mask[b] & opposite
        medial[a] |= far
        medial[b] |= far
    # Only where thinning left no skeleton nearby: elsewhere its one-pixel line is kept as is.
    missing = medial & ~cv2.dilate(thin.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
    return thin | missing


def extract_outline(flat: FlatImage, *, max_luminance: float = 0.02) -> Outline:
    """Find the outline of a flattened image.

    Parameters
    ----------
    flat : FlatImage
    max_luminance : float, optional
        Opaque palette colours at most this bright (relative luminance) are outline
        colours. The default takes black and near-black strokes.

    Returns
    -------
    Outline

    Notes
    -----
    The half thickness *w* at a skeleton pixel is the largest signed distance to the
    edge in its 3x3 neighbourhood: the skeleton of a line of even width lies half a
    pixel off its true centre, where the distance to the edge peaks. The outline colour
    is the palette colour covering most outline pixels.
    """
    palette = flat.palette
    is_outline_colour = (palette[:, 3] > 0) & (luminance(palette[:, :3]) <= max_luminance)
    mask = is_outline_colour[flat.labels]
    skeleton = zhang_suen_skeleton(mask)
    sd = flat.signed_distance(mask)
    half_width = np.full(mask.shape, 0.5, np.float32)
    if skeleton.any():
        ridge = np.maximum(cv2.dilate(sd, np.ones((3, 3), np.uint8)), 0.5)
        half_width = ridge.ravel()[nearest_source(skeleton)].reshape(mask.shape)

    colour = (0, 0, 0, 255)
    regions = flat
    if mask.any():
        counts = np.bincount(flat.labels[mask], minlength=len(palette))
        colour = tuple(int(c) for c in palette[int(np.argmax(counts))])
        rest = ~mask
        if rest.any():
            labels = flat.labels.ravel()[nearest_source(rest)].reshape(flat.labels.shape)
            regions = FlatImage(labels=labels, palette=palette, source=flat.source, observed=flat.observed)
        else:  # outline only: the colour layer is transparent background
            regions = FlatImage(labels=np.zeros_like(flat.labels), palette=np.zeros((1, 4), np.uint8))
    return Outline(mask=mask, skeleton=skeleton, signed_distance=sd, half_width=half_width, colour=colour,
                   regions=regions)


@hookimpl
def mcdf_register_stages(register):
    register("outline", "dark", extract_outline, description="Dark strokes, Zhang-Suen skeleton, half-widths")
