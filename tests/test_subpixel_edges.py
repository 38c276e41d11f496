"""Sub-pixel edges against transparency survive a third colour mixed into the edge pixels.

SVG rasterisers antialias each shape on its own, so where a fill and a stroke end at the same
edge over transparency (an outline around a hole), the edge pixels mix three colours: the
stroke, a tint of the fill, and nothing. Their colours fit no two-colour mix, but their alpha
still says how much of the pixel the opaque side covers.
"""

from __future__ import annotations

import numpy as np

from mcdf.distance import premultiplied, subpixel_signed_distance


def _edge_image(tint: float):
    """A vertical edge 0.7 into column 5 of 12: transparent left, black right, the edge pixel's
    alpha 0.7 with ``tint`` of a green fill in its colour."""
    palette = np.array([[0, 0, 0, 0], [0, 0, 0, 255]], np.uint8)
    labels = np.zeros((6, 12), np.int64)
    labels[:, 5:] = 1
    rgba = np.zeros((6, 12, 4), np.float32)
    rgba[:, 6:] = (0, 0, 0, 1)
    rgba[:, 5] = (0.2 * tint, 0.25 * tint, 0.05 * tint, 0.7)  # premultiplied
    return labels == 1, rgba.reshape(-1, 4), labels, premultiplied(palette)


def test_edge_against_transparency_is_placed_by_alpha_whatever_colour_mixes_in():
    for tint in (0.0, 0.6):  # a clean two-colour edge and a conflated one
        mask, observed, labels, palette = _edge_image(tint)
        sd = subpixel_signed_distance(mask, observed, labels, palette)
        # the edge lies 0.2 px to the left of column 5's centre (coverage 0.7), positive inside
        assert np.allclose(sd[:, 5], 0.2, atol=0.01), (tint, sd[0, 3:9])
        assert np.allclose(sd[:, 8], 3.2, atol=0.01) and np.allclose(sd[:, 3], -1.8, atol=0.01)


def test_a_third_colour_between_two_opaque_ones_is_still_binary():
    mask, observed, labels, palette = _edge_image(0.6)
    palette = premultiplied(np.array([[255, 255, 255, 255], [0, 0, 0, 255]], np.uint8))
    observed = observed.reshape(6, 12, 4).copy()
    observed[:, :5] = (1, 1, 1, 1)
    observed[:, 5] = (0.2, 0.9, 0.1, 1.0)  # green: no mix of white and black
    sd = subpixel_signed_distance(mask, observed.reshape(-1, 4), labels, palette)
    assert np.allclose(sd[:, 5], 0.5)  # the binary edge, on the pixel boundary


def _junction_outline(tmp_path, fills: str, supersample: int):
    """The outline stage on a black bar (bottom edge 0.4 into row 44) over the fills, drawn by resvg."""
    import mcdf
    from mcdf.plugins.outline import extract_outline
    from mcdf.plugins.sources import load_svg

    svg = tmp_path / "junction.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 96 96" width="96" height="96">'
                   f'{fills}<rect x="0" y="20" width="96" height="24.4" fill="#000"/></svg>')
    rgba = load_svg(svg, target_size=96, supersample=supersample)
    return extract_outline(mcdf.stage("flatten", "default")(rgba))


def test_a_fill_boundary_ending_at_a_line_leaves_the_line_straight(tmp_path):
    # A green fill ends at x = 30.3 beneath the bar: beside it transparency, or a white fill. The
    # pixels at the junction hold ink, green and transparency (or white); read as two-colour mixes
    # they put the bar's edge 0.13-0.23 px out on that row (a notch at 8x).
    green = '<rect x="0" y="40" width="30.3" height="56" fill="#b1cc33"/>'
    for below in ("", '<rect x="0" y="40" width="96" height="56" fill="#ffffff"/>'):
        for supersample, atol in ((1, 0.12), (2, 0.05), (4, 0.05)):
            sd = _junction_outline(tmp_path, below + green, supersample).signed_distance
            # row 44's centre lies 0.1 px outside the edge, on every column
            err = np.abs(sd[44, 2:94] + 0.1)
            assert err.max() <= atol, (bool(below), supersample, int(np.argmax(err)) + 2, float(err.max()))
