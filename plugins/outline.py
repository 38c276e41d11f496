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
from mcdf.distance import distance_to, nearest_source
from mcdf.stages import FlatImage, Outline


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Relative luminance (Rec. 709 weights) of sRGB colours in [0, 255], in [0, 1]."""
    linear = (np.asarray(rgb, np.float64) / 255.0) ** 2.2
    return linear @ np.array([0.2126, 0.7152, 0.0722])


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
        ``half_width`` holds, at every pixel, the distance from the pixel centre to the
        outline's edge (the EDT of the mask less half a pixel); at skeleton pixels this
        is the half thickness *w* of eq. 1-2, never below half a pixel.

    Notes
    -----
    The outline colour is the palette colour covering most outline pixels.
    """
    palette = flat.palette
    is_outline_colour = (palette[:, 3] > 0) & (luminance(palette[:, :3]) <= max_luminance)
    mask = is_outline_colour[flat.labels]
    skeleton = cv2.ximgproc.thinning(mask.view(np.uint8) * 255, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN) > 0
    half_width = np.maximum(distance_to(~mask) - 0.5, 0.5).astype(np.float32)

    colour = (0, 0, 0, 255)
    if mask.any():
        counts = np.bincount(flat.labels[mask], minlength=len(palette))
        colour = tuple(int(c) for c in palette[int(np.argmax(counts))])

    regions = flat
    rest = ~mask
    if mask.any():
        if rest.any():
            labels = flat.labels.ravel()[nearest_source(rest)].reshape(flat.labels.shape)
            regions = FlatImage(labels=labels, palette=palette)
        else:  # outline only: the colour layer is transparent background
            regions = FlatImage(labels=np.zeros_like(flat.labels), palette=np.zeros((1, 4), np.uint8))
    return Outline(mask=mask, skeleton=skeleton, half_width=half_width, colour=colour, regions=regions)


@hookimpl
def mcdf_register_stages(register):
    register("outline", "dark", extract_outline, description="Dark strokes, Zhang-Suen skeleton, half-widths")
