"""Both renderers composite semi-transparent LUT colours premultiplied (issue 11, item 2)."""

import numpy as np
import pytest

from mcdf.model import McdfImage, RenderParameters
from mcdf.plugins.render_cpu import render_cpu
from mcdf.plugins.render_gl import render_gl


def _two_halves() -> McdfImage:
    """Left half LUT 1 (red at alpha 102), right half LUT 2 (blue at alpha 200), 32x32 texels."""
    h = w = 32
    fields = np.zeros((4, h, w), np.uint8)
    x = np.arange(w)
    fields[0] = np.clip(np.rint((0.5 + (15.5 - x) / 8) * 255), 0, 255).astype(np.uint8)[None]
    fields[1] = np.clip(np.rint((0.5 + (x - 15.5) / 8) * 255), 0, 255).astype(np.uint8)[None]
    indices = np.zeros((4, h, w), np.uint8)
    indices[0], indices[1] = 1, 2
    lut = np.array([[0, 0, 0, 0], [220, 40, 40, 102], [40, 80, 220, 200]], np.uint8)
    return McdfImage(region_fields=fields, region_indices=indices, lut=lut,
                     params=RenderParameters(outline_metric="none"), source_size=(w, h))


def _expected(colour, background):
    a = colour[3] / 255
    return np.rint(np.array(colour[:3]) * a + np.array(background[:3]) * (1 - a))


@pytest.mark.parametrize("background", [(0, 0, 0, 255), (255, 255, 255, 255)])
def test_cpu_composites_semi_transparent_colours(background):
    out = render_cpu(_two_halves(), width=64, height=64, background=background)
    assert np.abs(out[32, 8, :3] - _expected((220, 40, 40, 102), background)).max() <= 1
    assert np.abs(out[32, 56, :3] - _expected((40, 80, 220, 200), background)).max() <= 1
    alone = render_cpu(_two_halves(), width=64, height=64)
    assert abs(int(alone[32, 8, 3]) - 102) <= 1 and abs(int(alone[32, 56, 3]) - 200) <= 1
    # Across the boundary the premultiplied blend never darkens: over black, each channel lies
    # between the two sides' values (straight-alpha blending would dip towards black).
    row = out[32, :, :3].astype(int)
    lo, hi = np.minimum(row[8], row[56]), np.maximum(row[8], row[56])
    assert ((row >= lo - 1) & (row <= hi + 1)).all()


@pytest.mark.parametrize("background", [(0, 0, 0, 255), None])
def test_gl_matches_cpu_on_semi_transparent_colours(gl, background):
    image = _two_halves()
    cpu = render_cpu(image, width=64, height=64, background=background).astype(int)
    ours = render_gl(image, width=64, height=64, background=background).astype(int)
    visible = cpu[..., 3] > 0
    assert np.abs(cpu[..., 3] - ours[..., 3]).max() <= 1
    assert np.abs(cpu - ours)[visible].max() <= 2
