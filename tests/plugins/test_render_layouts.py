"""Both renderers draw every texture layout (spec #layouts) and per-texel outline colours (#chunk-oidx).

The layouts hold a file's samples exactly, so the renders must be the same image: the CPU
renderer bit for bit, the GL shader's layout variants bit for bit against its own default
layout (its parity with the CPU reference is tests/plugins/test_render_gl.py's business).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import mcdf
from mcdf import layouts, testing
from mcdf.formats.mcdf_container import decode_bytes, encode_bytes
from mcdf.plugins import render_gl
from mcdf.plugins.render_cpu import render_cpu

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "openmoji"
RED, BLACK = (200, 0, 0, 255), (0, 0, 0, 255)


def two_outline_colours(image: mcdf.McdfImage, *, ink_alpha: int = 255) -> mcdf.McdfImage:
    """``image`` with its outline black on the left half and red on the right, from the LUT."""
    lut = np.vstack([image.lut, [RED[:3] + (ink_alpha,), BLACK[:3] + (ink_alpha,)]]).astype(np.uint8)
    indices = np.full((image.height, image.width), len(lut) - 1, np.uint8)
    indices[:, image.width // 2:] = len(lut) - 2
    return dataclasses.replace(image, lut=lut, outline_indices=indices)


@pytest.fixture(scope="module")
def images():
    smiley = mcdf.encode(testing.smiley(128), size=64)
    return {
        "dragon": mcdf.encode(mcdf.load_image(EXAMPLES / "1F409.svg", input_size=256), size=128),
        "smiley": smiley,
        "smiley-two-inks": two_outline_colours(smiley),
        "smiley-translucent-inks": two_outline_colours(smiley, ink_alpha=140),
        "none": mcdf.encode(testing.smiley(128), size=64, outline_metric="none"),
    }


VIEWS = [dict(width=256, height=256), dict(width=200, height=120, cutoff=0.6, background=(255, 255, 255, 255)),
         dict(width=40, height=40)]


@pytest.mark.parametrize("layout", layouts.LAYOUTS)
@pytest.mark.parametrize("name", ["dragon", "smiley-two-inks", "none"])
def test_cpu_renders_every_layout_identically(images, name, layout):
    image = images[name]
    for view in VIEWS:
        np.testing.assert_array_equal(render_cpu(image, layout=layout, **view), render_cpu(image, **view))


@pytest.mark.parametrize("texture_bits", [16, 8])
@pytest.mark.parametrize("layout", ["paper", "packed"])
@pytest.mark.parametrize("name", ["dragon", "smiley-two-inks", "smiley-translucent-inks", "none"])
def test_gl_renders_every_layout_identically(gl, images, name, layout, texture_bits):
    image = images[name]
    for view in VIEWS:
        want = render_gl.render_gl(image, texture_bits=texture_bits, **view)
        got = render_gl.render_gl(image, layout=layout, texture_bits=texture_bits, **view)
        np.testing.assert_array_equal(got, want, err_msg=f"{name} {layout} {view}")


def test_a_layout_that_cannot_hold_the_file_is_a_clear_error(images):
    sixteen = mcdf.encode(testing.smiley(128), size=32, bits=16)
    with pytest.raises(ValueError, match="16-bit"):
        mcdf.render(sixteen, width=64, layout="packed")


# --------------------------------------------------------------------------- outline colours


def stroke_pixels(image, render, side):
    """Pixels of the render on the smiley's ring (the outline), on one side of the middle."""
    ring = render_cpu(dataclasses.replace(image, outline_indices=None), width=256, height=256,
                      outline_colour=(255, 0, 255, 255))
    on_ring = (ring == (255, 0, 255, 255)).all(axis=-1)
    half = np.zeros_like(on_ring)
    if side == "left":
        half[:, :120] = True
    else:
        half[:, 136:] = True
    return render[on_ring & half]


@pytest.mark.parametrize("renderer", ["cpu", "gl"])
def test_outlines_take_their_colours_from_the_lut(images, renderer, request):
    if renderer == "gl":
        request.getfixturevalue("gl")
    image = images["smiley-two-inks"]
    out = mcdf.render(image, width=256, height=256, renderer=renderer)
    left, right = stroke_pixels(image, out, "left"), stroke_pixels(image, out, "right")
    assert len(left) > 200 and len(right) > 200
    assert (left == BLACK).all() and (right == RED).all()


@pytest.mark.parametrize("renderer", ["cpu", "gl"])
def test_an_outline_colour_override_and_palette_swaps_still_apply(images, renderer, request):
    if renderer == "gl":
        request.getfixturevalue("gl")
    image = images["smiley-two-inks"]
    magenta = mcdf.render(image, width=256, height=256, renderer=renderer, outline_colour="#ff00ff")
    assert (stroke_pixels(image, magenta, "left") == (255, 0, 255, 255)).all()
    assert (stroke_pixels(image, magenta, "right") == (255, 0, 255, 255)).all()
    red_entry = len(image.lut) - 2
    swapped = mcdf.render(image, width=256, height=256, renderer=renderer, palette={red_entry: (0, 90, 255, 255)})
    assert (stroke_pixels(image, swapped, "right") == (0, 90, 255, 255)).all()
    assert (stroke_pixels(image, swapped, "left") == BLACK).all()


def test_gl_draws_outline_colours_and_their_shadow_as_the_cpu(gl, images):
    image = images["smiley-translucent-inks"]
    for effects in ({}, {"shadow": (3, 2, 2, (0, 0, 255, 160))}, {"shadow": (0, 0, 3, "#ffcc00")}):
        cpu = render_cpu(image, width=256, height=256, **effects)
        out = render_gl.render_gl(image, width=256, height=256, **effects)
        diff = np.abs(cpu.astype(int) - out.astype(int))
        assert diff.max() <= 2, (effects, diff.max())
        assert (diff.max(axis=-1) > 1).mean() < 0.001, effects


def test_outline_colours_survive_the_file(images, tmp_path):
    image = images["smiley-two-inks"]
    data = encode_bytes(image)
    assert data[9 + 8] == 1 and data[9 + 9] == 6  # HEAD: version 1.6 (RelSDF 3, the default; with metric 3 it is 1.1)
    back = decode_bytes(data)
    np.testing.assert_array_equal(back.outline_indices, image.outline_indices)
    np.testing.assert_array_equal(render_cpu(back, width=128, height=128), render_cpu(image, width=128, height=128))


def test_render_texture_set_draws_textures_as_they_are(gl, images):
    image = images["smiley-two-inks"]
    for layout in layouts.LAYOUTS:
        textures = layouts.pack(image, layout)
        np.testing.assert_array_equal(render_gl.render_texture_set(textures, width=128, height=128),
                                      render_gl.render_gl(image, width=128, height=128))
