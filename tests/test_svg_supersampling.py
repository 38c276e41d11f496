"""SVG inputs are drawn at twice the size asked for and area-reduced: antialiasing nearer the exact coverage.

The reference for "exact" is the same SVG drawn at 8x and area-reduced; resvg's own
antialiasing at 1x is measurably off it along every edge, which the encoder reads edge
positions from.
"""

from __future__ import annotations

import numpy as np
import pytest

from mcdf.plugins import sources
from mcdf.plugins.sources import load_svg

RING = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 64 64" width="64" height="64">
<circle cx="31.3" cy="32.6" r="20.7" fill="#1a1a1a"/>
<circle cx="31.3" cy="32.6" r="11.2" fill="none" stroke="#e23" stroke-width="3.3"/>
<path d="M8 58 L30 41 L52 58 Z" fill="#3c6" stroke="#000" stroke-width="1.4"/>
</svg>"""


def _svg(tmp_path, text, name="art.svg"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_default_is_nearer_the_exact_coverage_than_resvg_alone(tmp_path):
    path = _svg(tmp_path, RING)
    exact = load_svg(path, target_size=128, supersample=8).astype(np.float64)
    plain = load_svg(path, target_size=128, supersample=1).astype(np.float64)
    default = load_svg(path, target_size=128).astype(np.float64)
    assert default.shape == plain.shape == (128, 128, 4)
    err_plain, err_default = np.abs(plain - exact).mean(), np.abs(default - exact).mean()
    assert err_plain > 0.1  # resvg alone is off (by about 0.3 levels a pixel here, all of it on edges)
    assert err_default < 0.6 * err_plain
    # flat interiors are untouched: the red stroke's opaque middle is exactly its colour
    assert tuple(default[round(2 * (32.6 - 11.2)), round(2 * 31.3)]) == (0xEE, 0x22, 0x33, 255)


@pytest.mark.parametrize("width", [70, 33, 61.3, 99.9, 12.3])
def test_a_drawing_that_is_not_square_keeps_resvg_size_and_its_place(tmp_path, width):
    path = _svg(tmp_path, f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} 100" width="{width}" '
                          f'height="100"><rect x="2" y="3" width="{width - 4}" height="90" fill="#c33"/></svg>')
    for size in (512, 333, 37):
        plain = load_svg(path, target_size=size, supersample=1)
        default = load_svg(path, target_size=size)
        assert default.shape == plain.shape
        ys, xs = np.mgrid[: plain.shape[0], : plain.shape[1]]
        a = default[..., 3].astype(np.float64)
        scale = size / 100
        # the rectangle's centre, from coverage, where the viewBox puts it: resvg centres the
        # rounded-up side's slack (up to half a pixel at 1x, a quarter of one drawn at 2x)
        assert abs((a * xs).sum() / a.sum() + 0.5 - scale * width / 2) <= 0.26
        assert abs((a * ys).sum() / a.sum() + 0.5 - scale * 48) < 0.05


def test_drawings_too_large_to_supersample_are_drawn_once(tmp_path, monkeypatch):
    path = _svg(tmp_path, RING)
    monkeypatch.setattr(sources, "SVG_SUPERSAMPLE_MAX_PIXELS", 100 * 100)
    assert np.array_equal(load_svg(path, target_size=64), load_svg(path, target_size=64, supersample=1))
    assert not np.array_equal(load_svg(path, target_size=40), load_svg(path, target_size=40, supersample=1))
    # max_pixels bounds the drawing at 2x too
    assert np.array_equal(load_svg(path, target_size=40, max_pixels=2000),
                          load_svg(path, target_size=40, supersample=1))


def test_supersample_below_one_is_refused(tmp_path):
    with pytest.raises(ValueError, match="supersample"):
        load_svg(_svg(tmp_path, RING), target_size=32, supersample=0)
