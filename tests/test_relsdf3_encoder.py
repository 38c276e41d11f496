"""RelSDF 3's encoder: no ink far from every line where a thin line's cell meets a thick one's.

``f / w`` is measured at the nearest line centre, so it jumps where the cells of a thin stroke
and a filled disc meet; the bicubic sampling overshoots such jumps into specks of ink along
the cell boundary (OpenMoji 1F92F: dotted lines across its face). The encoder closes the jumps
(``mcdf.api._least_relative_distance``).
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
    # the same encode without the closing of jumps draws the dotted boundaries
    monkeypatch.setattr("mcdf.api._least_relative_distance", lambda t, *args, **kwargs: t)
    assert _specks(mcdf.encode(face, size=128, fit=False), face) > 50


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
