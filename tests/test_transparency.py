"""Semi-transparent flat colours keep their alpha in the LUT (issue 11, item 2).

The inputs are SVGs with ``opacity`` and ``fill-opacity`` written here and rasterised by resvg
(antialiased edges), measured over black, where a colour whose alpha was lost shows most.
"""

import numpy as np
import pytest

import mcdf
from mcdf import testing
from mcdf.plugins.flatten import flatten_colours
from mcdf.plugins.quality_metrics import psnr

DISC = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
  <circle cx="50" cy="50" r="38" fill="#dc2828" fill-opacity=".4"/></svg>"""
BUTTERFLY = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
  <g opacity=".5"><ellipse cx="30" cy="40" rx="24" ry="30" fill="#2850dc"/>
  <ellipse cx="70" cy="40" rx="24" ry="30" fill="#2850dc"/></g>
  <ellipse cx="50" cy="55" rx="9" ry="34" fill="#6a3d1e"/></svg>"""


def _load(tmp_path, text, size, name="sprite"):
    path = tmp_path / f"{name}.svg"
    path.write_text(text)
    return mcdf.load_image(path, input_size=size)


def _over(rgba, background):
    a = rgba[..., 3:4].astype(np.float32) / 255
    return (rgba[..., :3] * a + np.float32(background) * (1 - a) + 0.5).astype(np.uint8)


def test_a_semi_transparent_disc_keeps_its_alpha(tmp_path):
    rgba = _load(tmp_path, DISC, 128)
    flat = flatten_colours(rgba)
    colours = {tuple(int(c) for c in entry) for entry in flat.palette}
    assert colours == {(0, 0, 0, 0), (220, 40, 40, 102)}
    # The edge against transparency is unmixed on premultiplied colour: the disc's area is
    # where its coverage crosses one half, pi r^2 (r = 38 of 100 at 128 pixels).
    disc = flat.palette[flat.labels][..., 3] > 0
    assert disc.sum() == pytest.approx(np.pi * (0.38 * 128) ** 2, rel=0.02)


def test_wings_at_half_opacity_over_an_opaque_body(tmp_path):
    rgba = _load(tmp_path, BUTTERFLY, 128)
    flat = flatten_colours(rgba)
    alphas = sorted({int(a) for a in flat.palette[:, 3]})
    assert alphas == [0, 128, 255]  # background, wings, body (the body covers the wings)
    wing = flat.palette[flat.palette[:, 3] == 128][0]
    assert np.abs(wing[:3].astype(int) - (40, 80, 220)).max() <= 2


def test_opaque_sprites_get_only_opaque_colours():
    flat = flatten_colours(testing.smiley(128))
    assert set(flat.palette[:, 3].tolist()) == {0, 255}  # edge coverage never becomes a colour's alpha


@pytest.mark.parametrize("svg", [DISC, BUTTERFLY], ids=["disc40", "butterfly"])
def test_renders_match_the_raster_over_black_and_white(tmp_path, svg):
    """mcdf from 128 fields of the 256 raster, rendered at 512, within 2 dB of the raster magnified."""
    import cv2

    truth = _load(tmp_path, svg, 512, "truth")
    source = _load(tmp_path, svg, 256)
    image = mcdf.encode(source, size=128)
    ours = mcdf.render(image, width=512)
    a = source[..., 3:4].astype(np.float32) / 255
    pm = cv2.resize(np.concatenate([source[..., :3] * a, a * 255], axis=2), (512, 512), interpolation=cv2.INTER_LINEAR)
    rgb = np.where(pm[..., 3:] > 0, pm[..., :3] * 255 / np.maximum(pm[..., 3:], 1e-6), 0)
    raster = np.clip(np.concatenate([rgb, pm[..., 3:]], axis=2) + 0.5, 0, 255).astype(np.uint8)
    for background in ((0, 0, 0), (255, 255, 255)):
        reference = _over(truth, background)
        assert psnr(reference, _over(ours, background)) >= psnr(reference, _over(raster, background)) - 2


def test_encoded_lut_holds_the_alpha_and_renders_it_over_black(tmp_path):
    image = mcdf.encode(_load(tmp_path, DISC, 128), size=64)
    assert [int(a) for a in image.lut[:, 3]] == [0, 102]
    centre = mcdf.render(image, width=128, background=(0, 0, 0, 255))[64, 64]
    assert np.abs(centre[:3].astype(int) - np.rint(np.array([220, 40, 40]) * 0.4)).max() <= 1
    assert centre[3] == 255
    transparent = mcdf.render(image, width=128)[64, 64]
    assert abs(int(transparent[3]) - 102) <= 1 and np.abs(transparent[:3].astype(int) - (220, 40, 40)).max() <= 2
