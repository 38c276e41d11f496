"""Fills that reach the outline's drawn edge (mcdf.fills, issue 13's 16x specks).

The input reproduces OpenMoji 1F39A's straight edge: a light grey fill (#D0CFCE) under a black
stroke whose edge lies 0.75 into a row of pixels, which resvg draws as 156 grey, a quarter black.
The image also holds a mid grey (#9B9B9A, 155) disc, so the flatten stage labels that row as
the mid grey: a strip one pixel thick between the fill and the line.
"""

from __future__ import annotations

from pathlib import Path

import mcdf
import numpy as np
import pytest
from mcdf.evaluation.metrics import render_region
from mcdf.fills import edge_mix_fills, with_edge_fills

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "openmoji"

STRIP_SVG = """<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512" viewBox="0 0 512 512">
  <rect x="88" y="88" width="336" height="232" fill="#D0CFCE"/>
  <rect x="80" y="304.75" width="352" height="24" fill="#000000"/>
  <rect x="80" y="72" width="352" height="24" fill="#000000"/>
  <rect x="72" y="72" width="24" height="256" fill="#000000"/>
  <rect x="416" y="72" width="24" height="256" fill="#000000"/>
  <circle cx="256" cy="420" r="60" fill="#9B9B9A" stroke="#000000" stroke-width="16"/>
</svg>
"""


@pytest.fixture(scope="module")
def strip(tmp_path_factory):
    path = tmp_path_factory.mktemp("fills") / "strip.svg"
    path.write_text(STRIP_SVG)
    rgba = mcdf.load_image(path, input_size=512)
    flat = mcdf.stage("flatten", "default")(rgba)
    return rgba, flat, mcdf.stage("outline", "dark")(flat)


def _label(flat, colour):
    return int(np.flatnonzero((flat.palette == colour).all(axis=1))[0])


def test_the_flatten_labels_the_edge_row_as_the_other_grey(strip):
    rgba, flat, found = strip
    # the premise: row 304 is 156 grey (a quarter black), labelled as the disc's 155 grey
    assert tuple(rgba[304, 200, :3]) == (156, 156, 155)
    assert flat.labels[304, 200] == _label(flat, (155, 155, 154, 255))
    assert not found.mask[304, 200] and found.mask[305, 200]


def test_the_strip_is_found_as_a_mix_of_the_fill_and_the_outline(strip):
    _, flat, found = strip
    pixels, fill, share = edge_mix_fills(flat, found.mask)
    rows, cols = np.divmod(pixels, flat.labels.shape[1])
    assert set(rows.tolist()) == {304}
    assert cols.min() <= 100 and cols.max() >= 410  # the whole edge inside the frame
    assert set(fill.tolist()) == {_label(flat, (208, 207, 206, 255))}
    assert np.allclose(share, 0.75, atol=0.01)
    # the disc, a region of its own against the outline, keeps every pixel
    assert not ((rows > 340) & (rows < 500)).any()


def test_the_outline_edge_lies_where_the_strip_says(strip):
    _, flat, found = strip
    edged = with_edge_fills(flat, found.mask)
    before = flat.signed_distance(found.mask)[302:307, 200]
    after = edged.signed_distance(found.mask)[302:307, 200]
    # the black starts at y = 304.75: row 304's centre (304.5) lies 0.25 px outside it
    assert np.allclose(after, [-2.25, -1.25, -0.25, 0.75, 1.75], atol=0.01), after
    assert np.allclose(before, [-2.5, -1.5, -0.5, 0.5, 1.5]), before  # binary: the mid grey is no mix
    assert edged.labels[304, 200] == _label(flat, (208, 207, 206, 255))
    assert np.array_equal(edged.labels[:300], flat.labels[:300])  # nothing else moves
    assert np.array_equal(edged.labels[306:], flat.labels[306:])


def test_the_outline_stage_draws_its_edge_inside_the_strip_row(strip):
    # extract_outline measures its distance on with_edge_fills' result (the row's mix, as above)
    _, _, found = strip
    for x in (120, 200, 380):
        assert np.allclose(found.signed_distance[302:307, x], [-2.25, -1.25, -0.25, 0.75, 1.75], atol=0.01), x


def test_the_outline_stage_runs_the_fill_up_to_the_edge_and_beneath_the_line(strip):
    _, flat, found = strip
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
def test_no_mid_grey_shows_between_the_fill_and_the_line_at_16x(strip, cutoff):
    rgba, _, _ = strip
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


def test_images_without_strips_are_left_alone():
    for name in ("1F335", "1F604", "1F6D1"):
        rgba = mcdf.load_image(EXAMPLES / f"{name}.svg", input_size=512)
        flat = mcdf.stage("flatten", "default")(rgba)
        found = mcdf.stage("outline", "dark")(flat)
        assert edge_mix_fills(flat, found.mask)[0].size == 0, name
        assert with_edge_fills(flat, found.mask) is flat


WEDGE_SVG = """<svg xmlns="http://www.w3.org/2000/svg" width="256" height="256" viewBox="0 0 256 256">
  <rect x="40" y="40" width="176" height="150" fill="#D0CFCE"/>
  <polygon points="100,60 160,60 131,181 129,181" fill="#9B9B9A"/>
  <rect x="30" y="180.75" width="196" height="16" fill="#000000"/>
</svg>"""


@pytest.mark.parametrize("reach", [2, 0])
def test_a_region_that_tapers_to_the_line_keeps_its_tip(monkeypatch, reach):
    # A mid grey wedge ends at the line, in a light grey fill whose edge row is a mid grey strip
    # as above. The wedge's last pixels (row 180, x 129-130) are as much a light grey and black
    # mix as the strip's, but the wedge goes on behind them: they stay the wedge's, as does the
    # strip within STRIP_REACH of it; the rest of the strip is the fill's. (With no reach, as a
    # check that the rule is what keeps them, the tip would go.)
    from mcdf import fills
    from mcdf.plugins.sources import load_svg

    monkeypatch.setattr(fills, "STRIP_REACH", reach)
    rgba = load_svg(Path("wedge.svg"), target_size=256, data=WEDGE_SVG.encode())
    flat = mcdf.stage("flatten", "default")(rgba)
    found = mcdf.stage("outline", "dark")(flat)
    rows, cols = np.divmod(edge_mix_fills(flat, found.mask)[0], 256)
    assert set(rows.tolist()) == {180}
    strip = set(cols.tolist())
    assert set(range(41, 120)) <= strip and set(range(141, 214)) <= strip
    tip = {129, 130}  # the two 117 pixels (mid grey, a quarter black) at the wedge's end
    assert (strip & tip == set()) if reach == 2 else tip <= strip
