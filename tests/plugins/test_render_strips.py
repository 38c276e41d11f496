"""CPU renderer: strips finished alone (compositing, 8-bit conversion, any strip height) are the whole image."""

from __future__ import annotations

import numpy as np
import pytest

import mcdf
from mcdf import testing
from mcdf.plugins import render_cpu
from mcdf.plugins.render_cpu import _strips, field_numerators


def whole_image_render(image, width, height, background=None):
    """The renderer's steps on whole (4, H, W) arrays, as before strips were finished alone."""
    p = image.params
    fields = field_numerators(image.region_fields, width, height)
    field_unit = np.float32((2.0**24 if fields.dtype == np.float32 else 1.0)
                            / (render_cpu.WEIGHT_ONE ** 2 * np.iinfo(image.region_fields.dtype).max))
    packed = render_cpu._sample_nearest(render_cpu._packed(image.region_indices), width, height)
    lut = image.lut.astype(np.float32) / 255.0
    lut[:, :3] *= lut[:, 3:4]
    tables = render_cpu._channel_tables(lut)
    ink = np.array(p.outline_colour, np.float32) / 255.0
    ink[:3] *= ink[3]
    level = render_cpu.outline_level(p, p.cutoff)
    o = None
    if image.outline is not None and p.outline_metric == "relsdf3":
        o, level = render_cpu.relsdf3_coverage_offset(image.outline, width, height, -level), None
    elif image.outline is not None:
        o = render_cpu.outline_samples(image.outline, p, width, height)
    colour = np.empty((4, height, width), np.float32)
    for rows in _strips(height):
        render_cpu._shade(colour[:, rows], fields[:, rows], packed[rows], tables, ink,
                          None if o is None else o[rows], level, None, field_unit, None)
    if background is not None:
        bg = np.array(background, np.float32) / 255.0
        bg[:3] *= bg[3]
        render_cpu._over(colour, bg)
    return render_cpu._straight_rgba8_planar(colour)


@pytest.mark.parametrize("metric", ["relsdf", "relsdf1", "sdf", "none"])
@pytest.mark.parametrize("size", [(512, 512), (1024, 1024), (300, 200), (512, 97), (128, 128), (64, 301)])
@pytest.mark.parametrize("background", [None, (255, 255, 255, 255), (10, 20, 30, 128)])
def test_strips_finished_alone_are_the_whole_render(metric, size, background):
    rgba = testing.smiley(128)
    rgba[:20, :20] = (200, 40, 40, 90)  # a translucent corner: strips of both kinds
    image = mcdf.encode(rgba, size=128, outline_metric=metric)
    ours = mcdf.render(image, width=size[0], height=size[1], background=background)
    assert np.array_equal(ours, whole_image_render(image, *size, background))


@pytest.mark.parametrize("size", [(128, 128), (512, 512), (1024, 512), (512, 97), (300, 200)])
def test_numerator_blocks_are_the_whole_images(size):
    """Numerators filtered block by block (the texels under a block and one more around it) are
    the whole image's, bit for bit, for any block, at every size (exact or sliced)."""
    image = mcdf.encode(testing.smiley(128), size=128)
    width, height = size
    whole = field_numerators(image.region_fields, width, height)
    blocks = render_cpu.field_numerator_rows(image.region_fields, width, height)
    assert blocks.dtype == whole.dtype
    for rows, cols in [(slice(0, 2), slice(None)), (slice(30, 62), slice(6, width - 10)),
                       (slice(height - 3, height), slice(0, 4)), (slice(0, height), slice(0, width))]:
        assert np.array_equal(blocks(rows, cols), whole[:, rows, cols])


@pytest.mark.parametrize("cutoff", [0.35, 0.5, 0.65])
def test_faint_outline_texels_have_no_coverage(cutoff):
    """Every pixel of a texel that the clear margins take as too faint for its RelSDF 3 outline has
    a coverage below 1e-6 (its alpha then rounds to 0), and those texels include the far ones."""
    rgba = testing.smiley(128)
    image = mcdf.encode(rgba, size=64)
    k = -render_cpu.outline_level(image.params, cutoff)
    for width, height in [(64, 64), (256, 256), (200, 150)]:
        faint = render_cpu._faint_relsdf3(image.outline, width, height, k)
        assert faint.any() and not faint.all()
        assert not (render_cpu.relsdf3_far_texels(image.outline) & ~faint).any()
        coverage = render_cpu.relsdf3_coverage_offset(image.outline, width, height, k) + np.float32(0.5)
        h, w = image.outline.shape
        rows = np.minimum(render_cpu._grid_position(height, h) // 256, h - 1)
        cols = np.minimum(render_cpu._grid_position(width, w) // 256, w - 1)
        at_pixels = faint[rows][:, cols]
        assert coverage[at_pixels].max() < 1e-6
        assert coverage[~at_pixels].max() > 0.5  # the outline is drawn elsewhere


@pytest.mark.parametrize("metric", ["df", "sdf", "relsdf1"])
def test_faint_linear_outline_texels_have_no_coverage(metric):
    """Every pixel of a texel that the clear margins take as outside a bilinear outline (DF, SDF,
    RelSDF) has a coverage of exactly 0 there, at the file's cutoff and at others."""
    image = mcdf.encode(testing.smiley(128), size=64, outline_metric=metric)
    for cutoff in (image.params.cutoff, 0.3, 0.7):
        for width, height in [(64, 64), (256, 256), (200, 150)]:
            faint = render_cpu._faint_linear(image.outline, width, height, cutoff)
            assert faint.any() and not faint.all()
            o = render_cpu.outline_samples(image.outline, image.params, width, height)
            coverage = np.clip(0.5 + (o - np.float32(cutoff)) / np.maximum(render_cpu.fwidth(o), np.float32(1e-6)), 0, 1)
            h, w = image.outline.shape
            rows = np.minimum(render_cpu._grid_position(height, h) // 256, h - 1)
            cols = np.minimum(render_cpu._grid_position(width, w) // 256, w - 1)
            assert np.all(coverage[faint[rows][:, cols]] == 0)


@pytest.mark.parametrize("metric", ["relsdf", "sdf", "none"])
@pytest.mark.parametrize("size", [(128, 128), (256, 256), (1024, 1024), (512, 301), (256, 255), (1000, 1000)])
@pytest.mark.parametrize("background", [None, (255, 255, 255, 255)])
def test_clear_rows_of_strips_are_the_whole_render(metric, size, background):
    """A small sprite in a large transparent canvas: the clear margins skip whole rows of the
    strips above, below and across its edges (starting on even rows, a lone last row with its
    pair), and the short row spans left are shaded as in the whole image, bit for bit."""
    import cv2

    rgba = np.zeros((128, 128, 4), np.uint8)
    cv2.circle(rgba, (72, 62), 26, (220, 180, 40, 255), -1, cv2.LINE_8)
    cv2.circle(rgba, (72, 62), 26, (0, 0, 0, 255), 3, cv2.LINE_8)  # one outline colour
    rgba[100:103, 10:118] = (40, 90, 200, 255)  # a thin bar: a few rows of colour below it
    image = mcdf.encode(rgba, size=128, outline_metric=metric)
    assert image.outline_indices is None  # one outline colour: whole_image_render's
    ours = mcdf.render(image, width=size[0], height=size[1], background=background)
    assert np.array_equal(ours, whole_image_render(image, *size, background))
