"""RelSDF 3's encoder: no ink far from every line where a thin line's cell meets a thick one's.

``f / w`` is measured at the nearest line centre, so it jumps where the cells of a thin stroke
and a filled disc meet; the bicubic sampling overshoots such jumps into specks of ink along
the cell boundary (OpenMoji 1F92F: dotted lines across its face). The encoder gives wide shapes
their own (capped) width up to their edge (``mcdf.api.relsdf3_widths``) and closes the jumps
that are left (``mcdf.api._least_relative_distance``).
"""

from __future__ import annotations

import cv2
import numpy as np

import mcdf
from mcdf.api import RELSDF3_LARGEST_JUMP, _least_relative_distance


def _face(n: int = 256) -> np.ndarray:
    """Filled black eyes and mouth and two thin strokes on a yellow face, antialiased."""
    scale = 16 * 4 * n / 256  # 4 bits of sub-pixel shift, drawn 4x and reduced by area
    img = np.zeros((4 * n, 4 * n, 4), np.uint8)
    img[:] = (252, 234, 43, 255)
    p = lambda x, y: (int(x * scale), int(y * scale))  # noqa: E731
    for cx in (90, 166):
        cv2.circle(img, p(cx, 120), int(12 * scale), (0, 0, 0, 255), -1, cv2.LINE_AA, 4)
    cv2.ellipse(img, p(128, 190), p(30, 22), 0, 0, 360, (0, 0, 0, 255), -1, cv2.LINE_AA, 4)
    for x0, dx in ((60, 20), (196, -20)):
        cv2.line(img, p(x0, 150), p(x0 + dx, 215), (0, 0, 0, 255), 8, cv2.LINE_AA, 4)
    return cv2.resize(img, (n, n), interpolation=cv2.INTER_AREA)


def _specks(image, truth: np.ndarray) -> int:
    out = mcdf.render(image, width=256, height=256, background=(0, 0, 0, 255))[..., :3].astype(int)
    edges = cv2.Canny(truth[..., :3], 10, 30) > 0
    far = cv2.distanceTransform((~edges).view(np.uint8), cv2.DIST_L2, 5) > 3
    return int(((np.abs(out - truth[..., :3].astype(int)).max(axis=2) > 24) & far).sum())


def test_no_specks_where_thin_and_thick_lines_cells_meet(monkeypatch):
    face = _face()
    fixed = mcdf.encode(face, size=128, fit=False)
    assert fixed.params.outline_metric == "relsdf3"
    assert _specks(fixed, face) == 0
    # without both the closing of jumps and the wide shapes' own widths up to their edge,
    # dotted boundaries where the strokes' cells meet the eyes'
    closing = mcdf.api._least_relative_distance
    monkeypatch.setattr("mcdf.api._least_relative_distance", lambda t, *args, **kwargs: t)
    widths_alone = _specks(mcdf.encode(face, size=128, fit=False), face)
    monkeypatch.setattr("mcdf.api.relsdf3_widths", lambda found, px_per_texel: found)
    neither = _specks(mcdf.encode(face, size=128, fit=False), face)
    assert neither > 50
    # each alone removes most of them (since format 1.8's box-filter ramp, all: before it the
    # widths alone left a few)
    assert widths_alone < neither / 10
    monkeypatch.setattr("mcdf.api._least_relative_distance", closing)
    assert _specks(mcdf.encode(face, size=128, fit=False), face) < neither / 10


def test_closing_jumps_keeps_a_lines_own_field():
    class Found:  # the two fields least_relative_distance reads
        skeleton = np.ones((1, 1), bool)

    # one line of half width 4 px, texels of 2 px: t grows by 2 / (4 * 5) = 0.1 a texel
    t = np.minimum(np.abs(np.arange(16, dtype=np.float32) - 7.3) * 0.1, 1.0)[None].repeat(5, axis=0)
    Found.half_width = np.full((10, 32), 4.0, np.float32)
    assert np.array_equal(_least_relative_distance(t, Found, 2.0, (16, 5), 5.0), t)
    # a jump to the clamp beside it is closed down to the line's growth rate
    jumped = t.copy()
    jumped[:, 10:] = 1.0
    closed = _least_relative_distance(jumped, Found, 2.0, (16, 5), 5.0)
    assert np.allclose(closed[:, :11], t[:, :11])
    # never below the line's own growth (0.1 a texel: no ink the lines do not have), and no step
    # left larger than a diagonal one plus the largest jump the passes leave open
    exact = np.minimum(t[0, 10] + 0.1 * np.arange(6), 1.0)
    assert (closed[:, 10:] >= exact - 1e-6).all() and (closed[:, 11:] < 1.0).all()
    assert (np.diff(closed[:, 9:], axis=1) <= 0.1 * 2 ** 0.5 + RELSDF3_LARGEST_JUMP + 1e-6).all()


def _disc_under_a_stroke(n: int = 256):
    """A filled black disc of radius 24 px with a thin stroke (4 px wide) 6 px above its top, antialiased."""
    img = np.zeros((8 * n, 8 * n, 4), np.uint8)
    img[:] = (252, 234, 43, 255)
    centre, radius = (130.3, 140.6), 24.0
    cv2.circle(img, (int(centre[0] * 8 * 16), int(centre[1] * 8 * 16)), int(radius * 8 * 16), (0, 0, 0, 255), -1,
               cv2.LINE_AA, 4)
    y = int((centre[1] - radius - 8) * 8 * 16)
    cv2.line(img, (40 * 8 * 16, y), (220 * 8 * 16, y), (0, 0, 0, 255), 4 * 8, cv2.LINE_AA, 4)
    return cv2.resize(img, (n, n), interpolation=cv2.INTER_AREA), centre, radius


def test_a_wide_shapes_edge_keeps_its_own_capped_width():
    from mcdf.api import RELSDF3_MAX_HALF_WIDTH
    from mcdf.model import RELSDF3_RANGE

    img, (cx, cy), radius = _disc_under_a_stroke()
    image = mcdf.encode(img, size=128, fit=False)  # 2 px a texel: the disc is 12 texels in radius
    x = RELSDF3_RANGE * image.outline.astype(np.float64) / 255
    j, i = np.mgrid[0:128, 0:128]
    inside = radius / 2 - np.hypot(i + 0.5 - cx / 2, j + 0.5 - cy / 2)  # texels, positive inside the disc
    cap = RELSDF3_MAX_HALF_WIDTH
    # near its edge, the disc's f / w is 1 - d / 4: its own width (not the stroke's, whose centre
    # is nearer above the disc), capped at 4 texels (not its radius, 12)
    near = np.abs(inside) < 1.5
    moved = (1 - x[near]) * cap - inside[near]  # how far the drawn edge is off, in texels
    assert np.abs(moved).max() < 0.3 and np.abs(moved).mean() < 0.08
    above = near & (j + 0.5 < cy / 2)
    assert np.abs((1 - x[above]) * cap - inside[above]).max() < 0.3
    assert (x[inside > cap + 1] == 0).all()  # deep inside: the centre value
    # drawn at 16x, the disc is round: the radius of the drawn disc in every direction
    out = mcdf.render(image, width=2048, height=2048, background=(255, 255, 255, 255))[..., 0] < 128
    ys, xs = np.nonzero(out[880:1400, 780:1300])
    ys, xs = ys + 880 + 0.5, xs + 780 + 0.5
    disc = np.hypot(xs - cx * 8, ys - cy * 8) < radius * 8 + 40  # not the stroke, 64 px further
    angle = np.arctan2(ys[disc] - cy * 8, xs[disc] - cx * 8)
    reach = np.hypot(xs[disc] - cx * 8, ys[disc] - cy * 8)
    bins = np.digitize(angle, np.linspace(-np.pi, np.pi, 73))
    edge = np.array([reach[bins == b].max() for b in np.unique(bins)]) / 16  # texels
    assert np.abs(edge - radius / 2).max() < 0.3
