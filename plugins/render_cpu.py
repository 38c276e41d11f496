"""CPU renderer (numpy + OpenCV): the reference implementation of the spec's shading.

It samples as a GPU does with clamp-to-edge textures and no mipmaps: fields bilinearly
at texel centres, index channels by nearest texel, then shades per pixel exactly as
``spec/mcdf-v1.md#rendering`` says:

1. the two largest region fields f1 >= f2 (IDs a, b) pick two LUT colours;
2. they blend by ``t = clamp(0.5 + (f1 - f2) / fwidth(s))``, a one-pixel-wide ramp
   centred on the region boundary, where ``s = f1 - f2`` signed by whether a < b
   (unsigned, f1 - f2 has a kink on the boundary and its derivative would be wrong);
3. the outline covers them by ``clamp(0.5 + (o - cutoff) / fwidth(o))``, where fwidth is
   the screen-space change of the outline field over one pixel;
4. blending happens on premultiplied colours, so transparency stays transparent.
"""

from __future__ import annotations

import cv2
import numpy as np

from mcdf import hookimpl
from mcdf.model import McdfImage


def _sample_linear(channel: np.ndarray, width: int, height: int, scale: float) -> np.ndarray:
    """Bilinear samples at output pixel centres, clamp-to-edge, as float32 in [0, 1]."""
    data = channel.astype(np.float32) * np.float32(1.0 / scale)
    # cv2.resize maps pixel centres ((x + 0.5) * src / dst - 0.5) and replicates borders,
    # which is GPU bilinear filtering with clamp-to-edge; float input keeps weights exact.
    return cv2.resize(data, (width, height), interpolation=cv2.INTER_LINEAR)


def _sample_nearest(channels: np.ndarray, width: int, height: int) -> np.ndarray:
    """Nearest-texel samples: texel floor((x + 0.5) * src / dst), as a GPU's nearest filter."""
    h, w = channels.shape[-2:]
    rows = np.minimum(((np.arange(height) + 0.5) * h / height).astype(np.int64), h - 1)
    cols = np.minimum(((np.arange(width) + 0.5) * w / width).astype(np.int64), w - 1)
    return channels.take(rows, axis=-2).take(cols, axis=-1)


def fwidth(v: np.ndarray) -> np.ndarray:
    """``abs(dFdx(v)) + abs(dFdy(v))`` with fine derivatives over 2x2 pixel quads, as a GPU.

    Works on the last two axes of ``v``.
    """
    return _quad_difference(v, axis=-1) + _quad_difference(v, axis=-2)


def _quad_difference(v: np.ndarray, axis: int) -> np.ndarray:
    n = v.shape[axis]
    if n < 2:
        return np.zeros_like(v)
    a = np.moveaxis(v, axis, 0)
    out = np.empty_like(a)
    even = n - n % 2
    d = np.abs(a[1:even:2] - a[0:even:2])
    out[0:even:2] = d
    out[1:even:2] = d
    if n % 2:  # a lone last row/column pairs with its neighbour
        out[-1] = np.abs(a[-1] - a[-2])
    return np.moveaxis(out, 0, axis)


def render_cpu(
    image: McdfImage,
    *,
    width: int,
    height: int,
    cutoff: float | None = None,
    background: tuple[int, int, int, int] | None = None,
) -> np.ndarray:
    """Render ``image`` at ``width`` x ``height``.

    Parameters
    ----------
    image : McdfImage
    width, height : int
        Output size in pixels.
    cutoff : float, optional
        Outline cutoff; higher draws thinner lines. Defaults to the file's.
    background : (r, g, b, a) of int, optional
        Composite over this colour; None keeps transparency.

    Returns
    -------
    (height, width, 4) ndarray of uint8
        sRGB with straight alpha.
    """
    p = image.params
    cutoff = p.cutoff if cutoff is None else float(cutoff)
    field_max = float(np.iinfo(image.region_fields.dtype).max)
    fields = np.stack([_sample_linear(f, width, height, field_max) for f in image.region_fields])
    indices = _sample_nearest(image.region_indices, width, height)
    (f1, i1, id1), (f2, i2, id2) = top_two(fields, indices, np.arange(4, dtype=np.uint8))
    # f1 - f2 has a kink on the boundary (the two IDs swap places there); oriented by ID
    # order it is smooth, so its screen-space derivative is the ramp's true width.
    gap = f1 - f2
    oriented = np.where(id1 < id2, gap, -gap)
    t = np.clip(0.5 + gap / np.maximum(fwidth(oriented), 1e-6), 0.0, 1.0)[..., None]
    lut = image.lut.astype(np.float32) / 255.0
    lut[:, :3] *= lut[:, 3:4]  # premultiplied
    c2 = lut[i2]
    colour = c2 + (lut[i1] - c2) * t

    if image.outline is not None:
        o = _sample_linear(image.outline, width, height, float(np.iinfo(image.outline.dtype).max))
        coverage = np.clip(0.5 + (o - cutoff) / np.maximum(fwidth(o), 1e-6), 0.0, 1.0)[..., None]
        ink = np.array(p.outline_colour, np.float32) / 255.0
        ink[:3] *= ink[3]
        colour += (ink - colour) * coverage

    if background is not None:
        bg = np.array(background, np.float32) / 255.0
        bg[:3] *= bg[3]
        colour += bg * (1.0 - colour[..., 3:4])
    return to_straight_rgba8(colour)


def top_two(fields, *payloads):
    """Per pixel, the largest and second largest of four fields, each with its payload values.

    A comparison tournament (ties go to the lower ID), as a shader would write it.

    Parameters
    ----------
    fields : (4, H, W) array
    payloads : (4, H, W) arrays
        Values that travel with their field (LUT indices, derivative widths).

    Returns
    -------
    (f1, *p1), (f2, *p2)
        The largest and second largest field, f1 >= f2, and their payloads.
    """
    a, b, c, d = fields
    ab, cd = a >= b, c >= d
    hi1, lo1 = np.where(ab, a, b), np.where(ab, b, a)
    hi2, lo2 = np.where(cd, c, d), np.where(cd, d, c)
    first = hi1 >= hi2
    run1 = lo1 >= hi2  # pair 1 won: its runner-up vs pair 2's winner
    run2 = lo2 > hi1  # pair 2 won: its runner-up vs pair 1's winner

    def pick(v):
        vh1, vl1 = np.where(ab, v[0], v[1]), np.where(ab, v[1], v[0])
        vh2, vl2 = np.where(cd, v[2], v[3]), np.where(cd, v[3], v[2])
        best = np.where(first, vh1, vh2)
        second = np.where(first, np.where(run1, vl1, vh2), np.where(run2, vl2, vh1))
        return best, second

    picked = [pick(v) for v in (fields, *payloads)]
    return tuple(p[0] for p in picked), tuple(p[1] for p in picked)


def to_straight_rgba8(premultiplied: np.ndarray) -> np.ndarray:
    """Premultiplied float RGBA in [0, 1] to straight-alpha uint8 (round half up)."""
    alpha = premultiplied[..., 3:4]
    if alpha.min() >= 1.0:  # opaque (over a background): nothing to divide
        rgb = premultiplied[..., :3]
    else:
        rgb = np.divide(premultiplied[..., :3], alpha, out=np.zeros_like(premultiplied[..., :3]), where=alpha > 0)
    out = np.empty(premultiplied.shape, np.uint8)
    np.clip(rgb * 255.0 + 0.5, 0, 255, out=out[..., :3], casting="unsafe")
    np.clip(alpha * 255.0 + 0.5, 0, 255, out=out[..., 3:4], casting="unsafe")
    return out


@hookimpl
def mcdf_register_stages(register):
    register("renderer", "cpu", render_cpu, description="numpy/OpenCV reference renderer")
