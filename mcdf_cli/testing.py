"""Helpers for testing mcdf and its plugins: small antialiased synthetic sprites.

Shapes are drawn with OpenCV at 4x and area-downsampled, so their edges carry the same
kind of antialiasing a rasterised SVG has.
"""

from __future__ import annotations

import cv2
import numpy as np

from mcdf.colours import over_white  # noqa: F401  (tests composite with it)

SUPERSAMPLE = 4
YELLOW = (252, 234, 43, 255)
RED = (234, 90, 71, 255)
BLUE = (60, 100, 230, 255)
GREEN = (60, 170, 75, 255)
BLACK = (0, 0, 0, 255)
WHITE = (255, 255, 255, 255)


def draw(size, shapes, background=(0, 0, 0, 0)) -> np.ndarray:
    """Paint ``shapes`` (from :func:`disc`, :func:`line`, :func:`polygon`) on a ``size`` canvas.

    ``size`` is an int (square) or (width, height). Returns (H, W, 4) uint8 RGBA.
    """
    w, h = (size, size) if isinstance(size, int) else size
    big = np.zeros((h * SUPERSAMPLE, w * SUPERSAMPLE, 4), np.uint8)
    big[:] = background
    for shape in shapes:
        shape(big, SUPERSAMPLE)
    return cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)


def disc(cx, cy, r, colour, thickness=None):
    """A filled disc, or a ring of ``thickness`` pixels centred on radius ``r``."""
    def paint(canvas, s):
        t = -1 if thickness is None else max(1, round(thickness * s))
        cv2.circle(canvas, (round(cx * s), round(cy * s)), round(r * s), colour, t, lineType=cv2.LINE_AA)
    return paint


def line(p, q, width, colour):
    """A straight stroke with round caps."""
    def paint(canvas, s):
        cv2.line(canvas, (round(p[0] * s), round(p[1] * s)), (round(q[0] * s), round(q[1] * s)), colour,
                 max(1, round(width * s)), lineType=cv2.LINE_AA)
    return paint


def polygon(points, colour):
    """A filled polygon."""
    def paint(canvas, s):
        pts = np.round(np.asarray(points, np.float64) * s).astype(np.int32)
        cv2.fillPoly(canvas, [pts], colour, lineType=cv2.LINE_AA)
    return paint


def smiley(size: int = 128) -> np.ndarray:
    """A transparent sprite: yellow face, black outline ring, red mouth, two black eyes."""
    k = size / 128
    return draw(size, [
        disc(64 * k, 64 * k, 50 * k, YELLOW),
        disc(64 * k, 64 * k, 50 * k, BLACK, thickness=6 * k),
        disc(64 * k, 84 * k, 14 * k, RED),
        disc(46 * k, 50 * k, 5 * k, BLACK),
        disc(82 * k, 50 * k, 5 * k, BLACK),
    ])


#: Chromium's names on PATH, for the tests that screenshot pages in a headless browser.
BROWSERS = ("chromium", "chromium-browser", "google-chrome")


def chromium(purpose: str) -> str:
    """The path of a Chromium for a test; skips the test without one, fails it under CI (``CI=true``).

    ``purpose`` names what needs it, for the failure message.
    """
    import os
    import shutil

    import pytest

    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    reason = f"no Chromium on PATH (tried {', '.join(BROWSERS)}; Debian: apt-get install chromium)"
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(f"CI must have a browser for {purpose}: {reason}")
    pytest.skip(reason)
