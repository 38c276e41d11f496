"""Render effects (spec #effects): outline colour, palette swaps through the LUT, drop shadow and
glow, in the CPU reference renderer, through mcdf.render and the command line.

The GL renderer draws the same effects; tests/plugins/test_render_gl.py holds it to these.
"""

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.cli import cli
from mcdf.errors import StageError
from mcdf.model import McdfImage, RenderParameters
from mcdf.plugins import render_cpu
from mcdf.plugins.render_cpu import outline_distance, resolve_effects
from mcdf.stages import StageRegistry

WHITE = (255, 255, 255, 255)


def half_plane(size=16, spread=4.0) -> McdfImage:
    """16-bit fields: left half opaque red (LUT 1), right half transparent (LUT 0); boundary at x = size / 2.

    Both fields are linear in x within ``spread`` texels of the boundary, as RegSDF says.
    """
    d = np.arange(size) + 0.5 - size / 2  # signed distance to the boundary, positive right
    right = np.clip(0.5 + d / (2 * spread), 0, 1)
    fields = np.zeros((4, 4, size), np.uint16)
    fields[0] = np.round((1 - right) * 65535)[None, :]
    fields[1] = np.round(right * 65535)[None, :]
    indices = np.zeros((4, 4, size), np.uint8)
    indices[0], indices[1] = 1, 0
    lut = np.array([[0, 0, 0, 0], [255, 0, 0, 255]], np.uint8)
    return McdfImage(fields, indices, lut, RenderParameters(outline_metric="none", region_spread=spread),
                     source_size=(size, 4))


def centres(width: int, texels: int) -> np.ndarray:
    """Texel-space x of the output pixel centres."""
    return (np.arange(width) + 0.5) * texels / width


@pytest.fixture(scope="module")
def smiley_image():
    return mcdf.encode(testing.smiley(128), size=64)


# --------------------------------------------------------------------------- shadow and glow


@pytest.mark.parametrize("dx,softness", [(2.0, 2.0), (3.0, 4.0), (-2.5, 1.0)])
def test_shadow_is_the_sprite_shifted_with_a_ramp_of_the_softness(dx, softness):
    image = half_plane()
    out = mcdf.render(image, width=128, height=8, shadow=(dx, 0, softness, (0, 0, 0, 255)))
    u = centres(128, 16)
    expected = np.clip(0.5 - (u - dx - 8) / softness, 0, 1)  # the boundary moved by dx, ramped
    sprite = mcdf.render(image, width=128, height=8)[4, :, 3] / 255
    outside = sprite == 0
    assert outside.sum() > 40
    alpha = out[4, :, 3] / 255
    assert alpha[outside] == pytest.approx(expected[outside], abs=1.5 / 255)
    assert (out[4, outside & (alpha > 0), :3] == 0).all()  # the shadow's own colour, black
    inside = sprite == 1
    assert (out[4, inside] == mcdf.render(image, width=128, height=8)[4, inside]).all()  # under the sprite


def test_glow_at_offset_zero_ramps_outwards_from_the_edge():
    image = half_plane()
    out = mcdf.render(image, width=128, height=8, shadow=(0, 0, 4, "#ffcc00"), background=(0, 0, 64, 255))
    u = centres(128, 16)
    # shadow alpha 0.5 - (u - 8) / 4: a quarter one texel beyond the edge, nothing past two
    x = int(np.argmin(np.abs(u - 9.0625)))
    glow = np.clip(0.5 - (u[x] - 8) / 4, 0, 1)
    want = np.array([255, 204, 0]) * glow + np.array([0, 0, 64]) * (1 - glow)
    assert out[2, x, :3] == pytest.approx(want, abs=1.5)
    assert tuple(out[2, -1]) == (0, 0, 64, 255)
    assert tuple(out[2, 0]) == (255, 0, 0, 255)


def test_shadow_softness_below_a_pixel_still_antialiases():
    image = half_plane()
    out = mcdf.render(image, width=64, height=16, shadow=(2, 0, 0, (0, 0, 0, 255)))
    alpha = out[5, :, 3] / 255
    u = centres(64, 16)
    beyond = u > 9
    # 4 pixels per texel: softness 0 means a ramp one pixel (a quarter texel) wide at u = 10
    assert alpha[beyond] == pytest.approx(np.clip(0.5 - (u[beyond] - 10) / 0.25, 0, 1), abs=1.5 / 255)
    assert ((alpha[beyond] > 0) & (alpha[beyond] < 1)).sum() <= 2


def test_shadow_follows_the_outline_too(smiley_image):
    # the outline ring's outer edge casts the shadow: just outside the ring, shifted by the offset
    plain = mcdf.render(smiley_image, width=256)
    shadowed = mcdf.render(smiley_image, width=256, shadow=(4, 0, 0.5, (0, 0, 255, 255)))
    row = plain[128, :, 3]
    ring_outer = int(np.nonzero(row)[0].max())  # the face's right edge (outline ring) at this row
    assert plain[128, ring_outer + 4, 3] == 0 and shadowed[128, ring_outer + 4, 3] == 255
    assert tuple(shadowed[128, ring_outer + 4, :3]) == (0, 0, 255)
    assert shadowed[128, ring_outer + 20, 3] == 0  # beyond offset + outline: nothing


def test_transparent_shadow_changes_nothing(smiley_image):
    plain = mcdf.render(smiley_image, width=100)
    assert np.array_equal(mcdf.render(smiley_image, width=100, shadow=(3, 3, 2, (0, 0, 0, 0))), plain)


@pytest.mark.parametrize("bad", [(1, 2, 3), (1, 2, -1, "#000000"), (float("nan"), 0, 1, "#000"),
                                 (1, 2, 3, "nope"), "1,2,3,#000000"])
def test_bad_shadow_is_a_value_error(smiley_image, bad):
    with pytest.raises(ValueError, match="shadow"):
        mcdf.render(smiley_image, width=32, shadow=bad)


def test_outline_distance_is_in_texels():
    sdf = RenderParameters(outline_metric="sdf", outline_spread=4.0)
    o = np.float32([0.5, 0.625, 0.25])  # 0, +1, -2 texels from the edge at cutoff 0.5
    assert outline_distance(o, sdf, 0.5) == pytest.approx([0, 1, -2], abs=1e-6)
    rel = RenderParameters(outline_metric="relsdf", relsdf_base=2.0, relsdf_rate=10.0)
    # f / w = 2^(10 (0.5 - o)): o = 0.4 is twice the half thickness from the centre, 1 w beyond the edge
    assert outline_distance(np.float32([0.5, 0.4, 0.6]), rel, 0.5) == pytest.approx([0, -1, 0.5], abs=1e-5)


# --------------------------------------------------------------------------- outline colour and palette


def test_outline_colour_override(smiley_image):
    plain = mcdf.render(smiley_image, width=512, background=WHITE)
    red = mcdf.render(smiley_image, width=512, background=WHITE, outline_colour=(255, 0, 0))
    assert tuple(plain[256, 60, :3]) == (0, 0, 0) and tuple(red[256, 60, :3]) == (255, 0, 0)  # on the ring
    away = (plain[..., :3] != 0).all(axis=-1) & (np.abs(plain[..., :3].astype(int) - (252, 234, 43)).sum(-1) == 0)
    assert away.sum() > 10000 and np.array_equal(plain[away], red[away])  # pure face colour: untouched
    # translucent ink: over the transparent background beneath the ring's outer half it stays itself
    half = mcdf.render(smiley_image, width=512, outline_colour="#0000ff80")
    assert tuple(half[256, 60]) == (0, 0, 255, 128)


def test_palette_swaps_by_colour_and_by_index(smiley_image):
    lut = [tuple(c) for c in smiley_image.lut.tolist()]
    yellow, red = lut.index(testing.YELLOW), lut.index(testing.RED)
    out = mcdf.render(smiley_image, width=512, background=WHITE,
                      palette={"#fcea2b": (0, 0, 255, 255), red: "#00ff00"})
    assert tuple(out[200, 256, :3]) == (0, 0, 255)  # face centre
    assert tuple(out[336, 256, :3]) == (0, 255, 0)  # mouth
    assert tuple(out[5, 5, :3]) == (255, 255, 255)
    assert tuple(out[256, 60, :3]) == (0, 0, 0)
    assert [tuple(c) for c in smiley_image.lut.tolist()] == lut  # no re-encode, the image is untouched
    same = mcdf.render(smiley_image, width=512, background=WHITE, palette={yellow: (0, 0, 255)})
    assert tuple(same[200, 256, :3]) == (0, 0, 255)


def test_palette_can_make_a_region_transparent(smiley_image):
    out = mcdf.render(smiley_image, width=256, palette={"#fcea2bff": (0, 0, 0, 0)})
    assert out[100, 128, 3] == 0  # face: now transparent
    assert out[168, 128, 3] == 255  # mouth: still red
    assert tuple(out[168, 128, :3]) == testing.RED[:3]


@pytest.mark.parametrize("palette,message", [
    ({"#123456": (0, 0, 0)}, "no LUT entry is '#123456'"),
    ({99: (0, 0, 0)}, "out of range"),
    ({"yellowish": (0, 0, 0)}, "not a colour"),
    ({0: (300, 0, 0)}, "0-255"),
])
def test_bad_palette_is_a_value_error(smiley_image, palette, message):
    with pytest.raises(ValueError, match=message):
        mcdf.render(smiley_image, width=32, palette=palette)


def test_resolve_effects_normalises():
    image = half_plane()
    fx = resolve_effects(image, outline_colour="#ff000080", shadow=(1, 2, 3, (1, 2, 3)), palette={1: "#00ff00"})
    assert fx.outline_colour == (255, 0, 0, 128)
    assert fx.shadow == (1.0, 2.0, 3.0, (1, 2, 3, 255))
    assert fx.lut.tolist() == [[0, 0, 0, 0], [0, 255, 0, 255]]
    assert image.lut.tolist() == [[0, 0, 0, 0], [255, 0, 0, 255]]


def test_default_path_runs_no_effect_code(smiley_image, monkeypatch):
    expected = mcdf.render(smiley_image, width=64)

    def boom(*args, **kwargs):
        raise AssertionError("effect code on the default path")

    monkeypatch.setattr(render_cpu, "resolve_effects", boom)
    monkeypatch.setattr(render_cpu, "_sprite_alpha", boom)
    assert np.array_equal(mcdf.render(smiley_image, width=64), expected)


# --------------------------------------------------------------------------- API and command line


def test_renderer_without_effects_is_told_so(smiley_image):
    registry = StageRegistry()

    def plain_renderer(image, *, width, height, cutoff, background):
        return np.zeros((height, width, 4), np.uint8)

    registry.register_from("test-plugin")("renderer", "plain", plain_renderer)
    assert mcdf.render(smiley_image, width=8, renderer="plain", registry=registry).shape == (8, 8, 4)
    with pytest.raises(StageError, match="does not support shadow"):
        mcdf.render(smiley_image, width=8, renderer="plain", registry=registry, shadow=(1, 1, 1, "#000"))


def test_cli_effects(tmp_path, smiley_image):
    source = tmp_path / "smiley.mcdf"
    mcdf.write_mcdf(smiley_image, source)
    out = tmp_path / "fx.png"
    result = CliRunner().invoke(cli, [
        "render", str(source), "-o", str(out), "--width", "512", "--background", "white",
        "--recolour", "#fcea2b=#0000ff", "--recolour", "#ea5a47=lime", "--outline-colour", "255,0,255",
        "--shadow", "3,0,0,#000000",
    ])
    assert result.exit_code == 0, result.output
    pixels = np.array(Image.open(out))
    assert tuple(pixels[200, 256, :3]) == (0, 0, 255)
    assert tuple(pixels[336, 256, :3]) == (0, 255, 0)
    assert tuple(pixels[256, 60, :3]) == (255, 0, 255)
    ring = mcdf.render(smiley_image, width=512)[256, :, 3]
    right = int(np.nonzero(ring)[0].max())
    assert tuple(pixels[256, right + 6, :3]) == (0, 0, 0)  # the shadow, 3 texels = 24 px to the right
    assert tuple(pixels[256, right + 30, :3]) == (255, 255, 255)


@pytest.mark.parametrize("args,message", [
    (["--shadow", "1,2"], "--shadow: '1,2' is not DX,DY,SOFTNESS,COLOUR"),
    (["--shadow", "1,2,3,bogus"], "--shadow: 'bogus' is not a colour"),
    (["--recolour", "#fcea2b"], "--recolour: '#fcea2b' is not OLD=NEW"),
    (["--recolour", "#010203=red"], "no LUT entry is '#010203ff'"),
    (["--outline-colour", "blurple"], "--outline-colour:"),
])
def test_cli_bad_effects_are_one_line_errors(tmp_path, smiley_image, args, message):
    source = tmp_path / "s.mcdf"
    mcdf.write_mcdf(smiley_image, source)
    result = CliRunner().invoke(cli, ["render", str(source), "-o", str(tmp_path / "o.png"), *args])
    assert result.exit_code == 2
    assert message in result.output and result.output.count("\n") == 1
