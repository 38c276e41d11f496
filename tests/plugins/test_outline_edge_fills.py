"""The outline stage's distance and colour layer from ``mcdf.fills.with_edge_fills`` (issue 13's 16x specks).

The input has OpenMoji 1F39A's straight edge: a light grey fill (#D0CFCE) under a black line
whose edge lies 0.75 into row 304, which resvg draws as 156 grey (a quarter black); the image
also holds a mid grey (#9B9B9A) disc, so the flatten labels that row as the mid grey, a strip
one pixel thick between the fill and the line. The outline stage should place the line's edge
inside that row, where its mix says, and run the fill beneath the line, not the mid grey.
"""

from __future__ import annotations

from pathlib import Path

import mcdf
import numpy as np
import pytest
from mcdf.evaluation.metrics import render_region
from mcdf.plugins.sources import load_svg

SVG = """<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512" viewBox="0 0 512 512">
  <rect x="88" y="88" width="336" height="232" fill="#D0CFCE"/>
  <rect x="80" y="304.75" width="352" height="24" fill="#000000"/>
  <rect x="80" y="72" width="352" height="24" fill="#000000"/>
  <rect x="72" y="72" width="24" height="256" fill="#000000"/>
  <rect x="416" y="72" width="24" height="256" fill="#000000"/>
  <circle cx="256" cy="420" r="60" fill="#9B9B9A" stroke="#000000" stroke-width="16"/>
</svg>
"""


@pytest.fixture(scope="module")
def edge():
    rgba = load_svg(Path("edge.svg"), target_size=512, data=SVG.encode())
    flat = mcdf.stage("flatten", "default")(rgba)
    return rgba, flat, mcdf.stage("outline", "dark")(flat)


def _label(flat, colour):
    return int(np.flatnonzero((flat.palette == colour).all(axis=1))[0])


def test_the_premise_the_edge_row_is_labelled_the_other_grey(edge):
    rgba, flat, found = edge
    assert tuple(rgba[304, 200, :3]) == (156, 156, 155)
    assert flat.labels[304, 200] == _label(flat, (155, 155, 154, 255))
    assert not found.mask[304, 200] and found.mask[305, 200]


def test_the_line_edge_lies_inside_the_strip_row(edge):
    _, _, found = edge
    # the black starts at y = 304.75: row 304's centre lies 0.25 px outside the line (was 0.5:
    # the strip read as a colour of its own, the edge on its far side, the line 0.25 px too thin)
    for x in (120, 200, 380):
        assert np.allclose(found.signed_distance[302:307, x], [-2.25, -1.25, -0.25, 0.75, 1.75], atol=0.01), x


def test_the_fill_runs_up_to_the_edge_and_beneath_the_line(edge):
    _, flat, found = edge
    fill, grey = _label(flat, (208, 207, 206, 255)), _label(flat, (155, 155, 154, 255))
    layer = found.regions.labels
    # the strip row and the line's pixels down to its centre (316.75) take the fill
    assert (layer[304:317, 100:410] == fill).all()
    assert (layer[:340] != grey).all()
    # the disc, a region of its own against its outline, keeps its pixels and its half of the line
    disc = (flat.labels == grey) & ~found.mask
    disc[:340] = False  # the strip row is labelled grey too
    assert (layer[disc] == grey).all()
    assert (layer[362:368, 256] == grey).all()  # the inner half of its line (352-368 at x = 256)


@pytest.mark.parametrize("cutoff", [None, 0.7])
def test_no_mid_grey_shows_between_the_fill_and_the_line_at_16x(edge, cutoff):
    rgba, _, _ = edge
    image = mcdf.encode(rgba, size=256)
    options = {} if cutoff is None else {"cutoff": cutoff}
    # 16 x 16 input pixels across the edge (y = 304.75 is row 38 of the window), over black
    window = render_region(image, 4096, 4096, (1500, 2400, 128, 128), background=(0, 0, 0, 255), **options)
    green = window[..., 1].astype(int)
    assert (green[:30] >= 200).all() and (green[-40:] == 0).all()
    # from the fill to the line, each column passes the mid grey in one antialiased pixel at most
    # (before the outline stage took its layer from with_edge_fills: 8 rows at the file's
    # cutoff, 56 at 0.7, the mid grey showing through)
    assert ((np.abs(green - 155) < 25).sum(axis=0) <= 1).all()
