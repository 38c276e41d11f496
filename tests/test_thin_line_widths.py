"""Widths and distances of thin antialiased lines (issue 12: thin lines at cutoff 0.65).

A line 3.5 px wide at 512 is 0.9 texel at 128 fields. At cutoff 0.65 eq. 2 draws its inner
35 % (``f / w < 0.354``), so a half width ``w`` 0.2 px too wide or a centre distance 0.4 px too
short moves the drawn line by a third of its width. The lines here are box-filtered from an
exact coverage (16 x 16 samples a pixel), so the analytic distance is the truth.
"""

from __future__ import annotations

import numpy as np
import pytest

import mcdf
from mcdf.distance import premultiplied, subpixel_signed_distance
from mcdf.plugins.outline import EDGE_TANGENT, extract_outline
from mcdf.stages import FlatImage

SIZE = 160
SAMPLES = 16
PALETTE = np.array([[255, 255, 255, 255], [0, 0, 0, 255]], np.uint8)


def _line(width: float, angle: float, offset: float = 0.0, size: int = SIZE):
    """Black line of ``width`` px through the image centre (+ ``offset`` across) at ``angle`` degrees on white.

    Returns the RGBA image, the offset ``u`` of every pixel centre from the centre line and
    its position ``along`` it."""
    a = np.deg2rad(angle)
    nx, ny = -np.sin(a), np.cos(a)
    centre = size / 2
    sub = (np.arange(SAMPLES) + 0.5) / SAMPLES
    coverage = np.zeros((size, size), np.float32)
    rows = np.arange(size, dtype=np.float64)[:, None]
    cols = np.arange(size, dtype=np.float64)[None, :]
    for sy in sub:
        for sx in sub:
            u = (cols + sx - centre) * nx + (rows + sy - centre) * ny - offset
            coverage += np.abs(u) < width / 2
    coverage /= SAMPLES * SAMPLES
    grey = np.round(255 * (1 - coverage)).astype(np.uint8)
    rgba = np.dstack([grey, grey, grey, np.full_like(grey, 255)])
    u = (cols + 0.5 - centre) * nx + (rows + 0.5 - centre) * ny - offset
    along = (cols + 0.5 - centre) * ny - (rows + 0.5 - centre) * nx
    return rgba, u, along


def _flat(rgba):
    """The two-colour flattening of black line art (what the default flatten gives OpenMoji's lines)."""
    labels = (rgba[..., 0] < 128).astype(np.int32)
    return FlatImage(labels=labels, palette=PALETTE, source=rgba)


@pytest.mark.parametrize("angle, offset", [(30, 0.0), (30, 0.3), (10, 0.0), (45, 0.3), (0, 0.3)])
def test_a_thin_line_has_its_half_width_and_centre_distances(angle, offset):
    width = 3.5
    rgba, u, along = _line(width, angle, offset)
    out = extract_outline(_flat(rgba))
    middle = np.abs(along) < SIZE / 2 - 30  # away from the image border, where the line is cut
    on_line = middle & (np.abs(u) < width / 2)
    w = out.half_width[on_line]
    # Before (nearest edge points): 1.81-1.85.
    assert abs(np.median(w) - width / 2) < 0.04, np.median(w)
    ratio = np.maximum(out.half_width - out.signed_distance, 0.0) / out.half_width
    error = ratio[on_line] - np.abs(u[on_line]) / (width / 2)
    # f / w across the line: rms 0.066 and more before.
    assert np.sqrt(np.mean(error ** 2)) < 0.035, np.sqrt(np.mean(error ** 2))
    centre = middle & (np.abs(u) < 0.6)
    assert abs(np.mean(ratio[centre]) - np.mean(np.abs(u[centre])) / (width / 2)) < 0.03


def test_distances_beside_an_edge_reach_the_edge_not_the_nearest_edge_point():
    rgba, u, along = _line(24.0, 30)  # edges 12 px either side of the centre line
    flat = _flat(rgba)
    args = (flat.labels == 1, premultiplied(rgba).reshape(-1, 4), flat.labels, premultiplied(PALETTE))
    truth = 12.0 - np.abs(u)
    middle = np.abs(along) < SIZE / 2 - 30
    beside = middle & (np.abs(truth) > 0.75) & (np.abs(truth) < 3.0)  # no edge pixels: they keep their own
    points = subpixel_signed_distance(*args)
    segments = subpixel_signed_distance(*args, tangent=0.7)
    assert np.mean(np.abs(points[beside]) - np.abs(truth[beside])) > 0.03  # too far: to a point off to the side
    assert np.abs(segments[beside] - truth[beside]).mean() < 0.02
    assert np.array_equal(np.sign(segments), np.sign(points))
    edge_pixels = middle & (np.abs(truth) < 0.5)
    assert np.array_equal(segments[edge_pixels], points[edge_pixels])
    both = subpixel_signed_distance(*args, tangent=0.7, with_points=True)  # one pass, both answers
    assert np.array_equal(both[0], segments) and np.array_equal(both[1], points)


def test_thick_lines_take_the_tangent_distances_too():
    """Since format 1.8's box-filter ramp every line does (plugins/outline.py, outline_distance)."""
    rgba, u, along = _line(14.0, 30)  # edges 7 px either side of the centre line
    flat = _flat(rgba)
    mask = flat.labels == 1
    args = (mask, premultiplied(rgba).reshape(-1, 4), flat.labels, premultiplied(PALETTE))
    sd = extract_outline(flat).signed_distance
    assert np.array_equal(sd, subpixel_signed_distance(*args, tangent=EDGE_TANGENT))
    truth = 7.0 - np.abs(u)
    beside = (np.abs(along) < SIZE / 2 - 30) & (np.abs(truth) > 0.75) & (np.abs(truth) < 3.0)
    assert np.abs(sd[beside] - truth[beside]).mean() < 0.02


def test_a_conflation_seam_between_two_opaque_colours_keeps_its_edge():
    """A black ring drawn over a red disc, each antialiased on its own along their shared edge,
    lets the background through there (OpenMoji 1F6B7): no two-colour mix fits those pixels.
    Read as binary, their edge points were 0.32 px off on average."""
    size, radius, width = 96, 30.3, 8.0
    centre = size / 2
    sub = (np.arange(SAMPLES) + 0.5) / SAMPLES
    pos = np.arange(size, dtype=np.float64)
    red, black = np.zeros((size, size)), np.zeros((size, size))
    for sy in sub:
        for sx in sub:
            r = np.hypot(pos[None, :] + sx - centre, pos[:, None] + sy - centre)
            red += r < radius
            black += (r >= radius) & (r < radius + width)
    red, black = red / SAMPLES ** 2, black / SAMPLES ** 2
    alpha = black + (1 - black) * red  # black over (red over transparency)
    rgb = (1 - black) * red / np.maximum(alpha, 1e-9)  # straight red
    rgba = np.round(np.dstack([rgb * 255, 0 * rgb, 0 * rgb, alpha * 255])).astype(np.uint8)
    palette = np.array([[0, 0, 0, 0], [255, 0, 0, 255], [0, 0, 0, 255]], np.uint8)
    labels = np.where(black >= 0.5, 2, np.where(red >= 0.5, 1, 0)).astype(np.int32)
    sd = subpixel_signed_distance(labels == 2, premultiplied(rgba).reshape(-1, 4), labels, premultiplied(palette))
    r = np.hypot(pos[None, :] + 0.5 - centre, pos[:, None] + 0.5 - centre)
    truth = np.minimum(r - radius, radius + width - r)
    seam = (np.abs(r - radius) < 0.7) & (alpha < 0.99)
    assert seam.sum() > 50
    assert np.abs(sd[seam] - truth[seam]).mean() < 0.1


def _ring(width: float, radius: float, size: int):
    """Black ring of ``width`` px and centre-line ``radius`` on white, box-filtered from 16 x 16 samples a pixel."""
    sub = (np.arange(SAMPLES) + 0.5) / SAMPLES
    pos = np.arange(size, dtype=np.float64)
    coverage = np.zeros((size, size))
    for sy in sub:
        for sx in sub:
            coverage += np.abs(np.hypot(pos[None, :] + sx - size / 2, pos[:, None] + sy - size / 2) - radius) < width / 2
    grey = np.round(255 * (1 - coverage / SAMPLES ** 2)).astype(np.uint8)
    return np.dstack([grey, grey, grey, np.full_like(grey, 255)])


def _ink(rgb):
    return ((255.0 - rgb[..., :3].astype(np.float32).mean(axis=2)) / 255.0).sum()


@pytest.mark.parametrize("radius", [80.0, 80.3])
def test_a_thin_ring_keeps_eq2_width_at_cutoffs_035_and_065(radius):
    """A ring, not a straight line: the default flatten turns a long straight line's repeating
    antialiased greys into palette entries of their own, which no outline stage sees as ink.
    Before (nearest edge points): 0.81-0.83 of eq. 2 at 0.65."""
    size = 256
    rgba = _ring(3.5, radius, size)
    image = mcdf.encode(rgba, size=64)  # 4 px a texel: the line is 0.9 texel wide, as at 128 from 512
    reference = _ink(rgba)
    for cutoff in (0.35, 0.5, 0.65):
        render = mcdf.render(image, width=size, cutoff=cutoff, background=(255, 255, 255, 255))
        ratio = _ink(render) / reference / 2.0 ** (10 * (0.5 - cutoff))
        assert 0.9 <= ratio <= 1.1, (cutoff, ratio)
