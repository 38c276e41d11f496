"""Outlines of several colours (paper section 5): each outline pixel keeps its palette colour,
the encoder adds the outline colours to the LUT after the region colours and names the
nearest stroke's colour at every texel (``outline_indices``); ``line_colours='thin'`` takes
thin strokes of any colour as outline."""

import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.errors import StageError
from mcdf.pluginmanager import build_registry, make_plugin_manager
from mcdf.plugins.flatten import flatten_colours
from mcdf.plugins.outline import extract_outline, luminance
from mcdf.geometry import texel_centres
from mcdf.stages import FlatImage, Outline

ORANGE = (242, 143, 59, 255)
BROWN = (60, 35, 20, 255)  # dark: relative luminance 0.018, an outline colour by default
RED = (210, 47, 39, 255)
GREEN = testing.GREEN
PURPLE = (140, 60, 200, 255)

# 160x96: a black ring (6 px) round an orange disc on the left, a dark-brown ring (4 px) round
# a yellow disc on the right.
LEFT, RIGHT = (44, 48, 32), (118, 48, 28)


def two_rings():
    return testing.draw((160, 96), [
        testing.disc(*LEFT, ORANGE), testing.disc(*LEFT, testing.BLACK, thickness=6),
        testing.disc(*RIGHT, testing.YELLOW), testing.disc(*RIGHT, BROWN, thickness=4),
    ])


def lut_index(image, colour):
    rows = [i for i, c in enumerate(image.lut.tolist()) if tuple(c) == tuple(colour)]
    assert len(rows) == 1, f"{colour} appears {len(rows)} times in the LUT {image.lut.tolist()}"
    return rows[0]


def texel_pixels(image):
    """Centre pixel (x, y) of every texel, as (H, W) arrays, the way the encoder samples."""
    w, h = image.source_size
    return np.meshgrid(texel_centres(w, image.width), texel_centres(h, image.height))


def on_ring(x, y, ring, tolerance):
    cx, cy, r = ring
    return np.abs(np.hypot(x + 0.5 - cx, y + 0.5 - cy) - r) <= tolerance


def test_brown_and_black_outlines_get_two_lut_colours_and_the_right_one_near_each_stroke():
    assert luminance(BROWN[:3]) <= 0.02
    image = mcdf.encode(two_rings(), size=64)
    assert image.info["outline_colours"] == 2
    black, brown = lut_index(image, testing.BLACK), lut_index(image, BROWN)
    assert set(image.outline_colours().tolist()) == {black, brown}
    assert image.params.outline_colour == testing.BLACK  # the most common: what a 1.0 reader draws
    x, y = texel_pixels(image)
    assert (image.outline_indices[on_ring(x, y, LEFT, 2)] == black).all()
    assert (image.outline_indices[on_ring(x, y, RIGHT, 1.5)] == brown).all()
    # the nearest stroke decides, everywhere: left of the two rings black, right of them brown
    assert (image.outline_indices[x < 78] == black).all()
    assert (image.outline_indices[x > 89] == brown).all()


def test_region_colours_come_first_in_the_lut():
    image = mcdf.encode(two_rings(), size=64)
    regions = {(0, 0, 0, 0), ORANGE, testing.YELLOW}
    assert {tuple(c) for c in image.lut[:3].tolist()} == regions
    assert [tuple(c) for c in image.lut[3:].tolist()] == [testing.BLACK, BROWN]  # by pixel count
    assert int(image.region_indices.max()) < 3
    assert len({tuple(c) for c in image.lut.tolist()}) == len(image.lut)


def test_several_outline_colours_survive_the_file(tmp_path):
    image = mcdf.encode(two_rings(), size=64)
    mcdf.write_mcdf(image, tmp_path / "rings.mcdf")
    again = mcdf.read_mcdf(tmp_path / "rings.mcdf")
    assert np.array_equal(again.outline_indices, image.outline_indices)
    assert np.array_equal(again.lut, image.lut) and again.info["outline_colours"] == 2


# --------------------------------------------------------------------------- thin strokes of any colour

def red_ring_round_orange(*extra):
    """128x128: a 4 px red ring round an orange disc, a black bar on the right, and ``extra`` shapes."""
    return testing.draw(128, [
        testing.disc(50, 60, 30, ORANGE), testing.disc(50, 60, 30, RED, thickness=4),
        testing.line((108, 15), (108, 110), 4, testing.BLACK), *extra,
    ])


def test_a_red_line_round_an_orange_region_is_a_red_outline_with_thin_strokes():
    rgba = red_ring_round_orange()
    flat = flatten_colours(rgba)
    yy, xx = np.mgrid[0:128, 0:128]
    ring = on_ring(xx, yy, (50, 60, 30), 1)
    dark = extract_outline(flat)
    assert not dark.mask[ring].any()  # by default red stays a colour region
    thin = extract_outline(flat, line_colours="thin")
    assert thin.mask[ring].all()
    red = [i for i, c in enumerate(flat.palette.tolist()) if tuple(c) == RED]
    assert (thin.colour_labels[ring] == red[0]).all()
    assert (thin.colour_labels[~thin.mask] == -1).all()

    image = mcdf.encode(rgba, size=64, outline_options={"line_colours": "thin"})
    assert image.info["outline_colours"] == 2
    red_entry, black = lut_index(image, RED), lut_index(image, testing.BLACK)
    x, y = texel_pixels(image)
    assert (image.outline_indices[on_ring(x, y, (50, 60, 30), 1.5)] == red_entry).all()
    assert (image.outline_indices[x > 100] == black).all()
    assert red_entry not in image.region_indices  # the ring's pixels went to the colours either side


def test_an_outline_colour_equal_to_a_region_colour_reuses_its_lut_entry():
    # a wide red square is a region; the thin red ring is an outline; one LUT entry for both
    rgba = red_ring_round_orange(testing.polygon([(8, 100), (30, 100), (30, 122), (8, 122)], RED))
    image = mcdf.encode(rgba, size=64, outline_options={"line_colours": "thin"})
    red = lut_index(image, RED)
    assert red in image.region_indices and red in image.outline_colours()
    assert red < len(image.lut) - 1  # a region colour, not appended after them: only black is
    assert tuple(image.lut[-1]) == testing.BLACK


def test_dots_short_dashes_and_wide_fills_are_not_thin_strokes():
    rgba = testing.draw(160, [
        testing.disc(40, 40, 25, GREEN),                          # a wide fill
        testing.disc(110, 30, 2.5, RED),                          # a dot
        testing.line((100, 80), (104, 80), 6, testing.BLUE),      # a dash about as long as wide
        testing.line((20, 130), (140, 130), 4, PURPLE),           # a long thin line (rows 128-131)
    ])
    flat = flatten_colours(rgba)
    outline = extract_outline(flat, line_colours="thin")
    colour_at = {tuple(c): flat.labels == i for i, c in enumerate(flat.palette.tolist())}
    assert colour_at[PURPLE].any() and outline.mask[colour_at[PURPLE]].all()
    for colour in (GREEN, RED, testing.BLUE):
        assert colour_at[colour].any() and not outline.mask[colour_at[colour]].any(), colour
    assert outline.colour == PURPLE
    # the limits are parameters: a half width of 1 px or an elongation of 100 rejects the 2 px (half) wide line
    assert not extract_outline(flat, line_colours="thin", max_line_half_width=1.0).mask.any()
    assert not extract_outline(flat, line_colours="thin", min_line_elongation=100).mask.any()


def test_a_band_along_a_black_outline_stays_a_region():
    # a red rim inside a black ring (a stop sign's): where two outline colours meet, the colour
    # switches at the nearest texel, so such a band is left to the region fields
    rgba = testing.draw(128, [
        testing.disc(64, 64, 40, ORANGE), testing.disc(64, 64, 37, RED, thickness=4),
        testing.disc(64, 64, 41, testing.BLACK, thickness=4),
    ])
    flat = flatten_colours(rgba)
    red = flat.labels == [i for i, c in enumerate(flat.palette.tolist()) if tuple(c) == RED][0]
    assert red.sum() > 500
    assert not extract_outline(flat, line_colours="thin").mask[red].any()
    assert extract_outline(flat, line_colours="thin", max_line_contact=1.0).mask[red].all()


def test_thin_strokes_leave_an_image_without_them_unchanged(smiley):
    # the smiley's red mouth is a fill: both options encode the same bytes
    from mcdf.formats import encode_bytes

    thin = mcdf.encode(smiley, size=48, outline_options={"line_colours": "thin"})
    assert encode_bytes(thin) == encode_bytes(mcdf.encode(smiley, size=48))


def test_bad_line_colours_are_refused(smiley):
    with pytest.raises(ValueError, match="line_colours"):
        mcdf.encode(smiley, size=32, outline_options={"line_colours": "rainbow"})
    with pytest.raises(ValueError, match="max_line_half_width"):
        mcdf.encode(smiley, size=32, outline_options={"line_colours": "thin", "max_line_half_width": 0})


# --------------------------------------------------------------------------- one colour, limits, third-party stages

def test_a_single_outline_colour_needs_no_outline_indices(smiley):
    image = mcdf.encode(smiley, size=48)
    assert image.outline_indices is None and "outline_colours" not in image.info
    assert image.params.outline_colour == testing.BLACK


def _registry_with(name, function):
    registry = build_registry(make_plugin_manager())
    registry.register_from("test-plugin")("outline", name, function)
    return registry


def _many_colours(count):
    """An outline stage giving the smiley's outline ``count`` colours of its own."""
    def stage(flat: FlatImage) -> Outline:
        found = extract_outline(flat)
        extra = np.zeros((count, 4), np.uint8)
        extra[:, 0], extra[:, 1], extra[:, 2], extra[:, 3] = np.arange(count) % 256, np.arange(count) // 256, 7, 255
        palette = np.concatenate([found.regions.palette, extra])
        labels = np.full(flat.labels.shape, -1, np.int32)
        on = np.flatnonzero(found.mask.ravel())
        labels.ravel()[on] = len(found.regions.palette) + np.arange(len(on)) % count
        regions = FlatImage(labels=found.regions.labels, palette=palette, source=flat.source)
        return Outline(found.mask, found.skeleton, found.signed_distance, found.half_width, found.colour, regions,
                       colour_labels=labels)
    return stage


def test_the_lut_holds_at_most_256_colours(smiley):
    def encode(count):
        return mcdf.encode(smiley, size=32, outline="many", registry=_registry_with("many", _many_colours(count)))

    regions = len(encode(2).lut) - 2  # transparent, yellow, red: the eyes and ring are outline
    image = encode(256 - regions)
    assert len(image.lut) == 256 and image.info["outline_colours"] == 256 - regions
    assert int(image.outline_indices.max()) == 255
    with pytest.raises(StageError, match="at most 256"):
        encode(257 - regions)


def test_bad_colour_labels_from_an_outline_stage_are_refused(smiley):
    def stage(flat):
        found = extract_outline(flat)
        found.colour_labels = np.full(flat.labels.shape, len(found.regions.palette), np.int32)
        return found

    with pytest.raises(StageError, match="colour_labels"):
        mcdf.encode(smiley, size=32, outline="bad", registry=_registry_with("bad", stage))


# --------------------------------------------------------------------------- rendering

def test_render_draws_each_stroke_in_its_own_colour():
    image = mcdf.encode(two_rings(), size=64)
    pixels = mcdf.render(image, scale=4, background=testing.WHITE)[..., :3].astype(int)
    for (cx, cy, r), colour in ((LEFT, testing.BLACK), (RIGHT, BROWN)):
        for angle in np.linspace(0, 2 * np.pi, 24, endpoint=False):
            x, y = int(4 * (cx + r * np.cos(angle))), int(4 * (cy + r * np.sin(angle)))
            assert np.abs(pixels[y, x] - colour[:3]).max() <= 24, (colour, angle, pixels[y, x])



def test_encode_command_takes_thin_strokes_of_any_colour_on_request(tmp_path):
    from click.testing import CliRunner

    from mcdf.cli import cli

    dark_red, orange = (150, 0, 0, 255), (250, 150, 40, 255)
    corners = [(40, 30), (200, 30), (200, 220), (40, 220)]
    sprite = testing.draw(256, [testing.polygon(corners, orange)]
                          + [testing.line(p, q, 5, dark_red) for p, q in zip(corners, corners[1:] + corners[:1])]
                          + [testing.line((20, 240), (240, 240), 4, testing.BLACK)], background=testing.WHITE)
    source = tmp_path / "inks.png"
    Image.fromarray(sprite).save(source)
    result = CliRunner().invoke(cli, ["encode", str(source), "-o", str(tmp_path / "thin.mcdf"), "--size", "128",
                                      "--line-colours", "thin"])
    assert result.exit_code == 0, result.output
    assert "2 outline colours" in result.output
    image = mcdf.read_mcdf(tmp_path / "thin.mcdf")
    inks = {tuple(int(c) for c in image.lut[i]) for i in image.outline_colours()}
    assert inks == {dark_red, testing.BLACK}
    dark = CliRunner().invoke(cli, ["encode", str(source), "-o", str(tmp_path / "dark.mcdf"), "--size", "128"])
    assert dark.exit_code == 0 and "outline colours" not in dark.output
    assert mcdf.read_mcdf(tmp_path / "dark.mcdf").outline_indices is None


def test_the_colour_layer_continues_a_grey_boundary_that_meets_a_black_line():
    # A light and a mid grey meet along a slanted boundary that ends at a black line (its edge 0.47
    # into row 21), drawn with exact area coverage. Black and the two greys lie on one line in
    # colour space, so the flatten reads the junction's ink and light grey mixes as mid grey; the
    # colour layer beneath the line took their label and the mid grey reached 2-5 px into the
    # light one under the line (OpenMoji 1F6F8's 16x specks). The mix is read against the colour
    # beyond it now, and the light grey reaches the boundary's meeting point within 1.6 px.
    s, h, w = 16, 64, 64
    ys, xs = (np.mgrid[0 : h * s, 0 : w * s] + 0.5) / s
    for slope in (0.3, 0.6):
        for x0 in (30.2, 30.5, 30.8):
            light = xs < x0 - slope * (ys - 21.47)
            colour = np.where(light[..., None], np.array([208.0, 207, 206]), np.array([155.0, 155, 154]))
            colour[ys < 21.47] = 0.0
            rgb = np.round(colour.reshape(h, s, w, s, 3).mean(axis=(1, 3)))
            rgba = np.concatenate([rgb, np.full((h, w, 1), 255.0)], axis=2).astype(np.uint8)
            flat = mcdf.stage("flatten", "default")(rgba)
            found = extract_outline(flat)
            light_label = int(np.argmin(np.abs(flat.palette[:, 0].astype(int) - 208)))
            for row in (14, 18):  # beneath the line
                reach = int((found.regions.labels[row] == light_label).sum())
                assert abs(reach - x0) <= 1.6, (slope, x0, row, reach)


def test_extract_outline_leaves_the_flat_image_it_is_given_as_it_was():
    # The junction reading writes colours into a premultiplied copy of the source for the distance:
    # a copy of its own, not the caller's FlatImage (which the regions stage reads after it).
    from pathlib import Path

    svg = Path(__file__).resolve().parent.parent / "examples" / "openmoji" / "1F335.svg"
    import dataclasses

    flat = flatten_colours(mcdf.load_image(svg, input_size=256))
    for given in (flat, dataclasses.replace(flat, observed=None)):  # a flatten may leave observed to the distance
        observed = None if given.observed is None else given.observed.copy()
        labels = given.labels.copy()
        extract_outline(given)
        assert np.array_equal(given.labels, labels)
        assert (given.observed is None) if observed is None else np.array_equal(given.observed, observed)
