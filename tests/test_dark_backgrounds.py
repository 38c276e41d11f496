"""Sprites over a dark background: the outline takes every dark colour (paper section 5), but a
dark *area* beside dark lines (a night sky behind black strokes) is a region, because two
outline colours meet along a boundary that no field stores (the outline's colour is a
nearest-texel index) and that boundary would render as texel-sized steps."""

import numpy as np

import mcdf
from mcdf.plugins.flatten import flatten_colours
from mcdf.plugins.outline import extract_outline, thick_colours
from mcdf.plugins.quality_metrics import psnr

NIGHT = (32, 42, 54)  # relative luminance 0.018: dark, an outline colour by the paper's rule

# A night sky behind three fills with black strokes (1.5 in a 72-unit view box, 10.7 px at 512).
SVG = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 72 72" width="72" height="72">
<rect width="72" height="72" fill="#202a36"/>
<circle cx="30" cy="40" r="18" fill="#2a9d8f" stroke="#000" stroke-width="1.5"/>
<polygon points="50,8 54,20 66,20 56,28 60,40 50,32 40,40 44,28 34,20 46,20" fill="#ffca3a" stroke="#000"
 stroke-width="1.5" stroke-linejoin="round"/>
<rect x="14" y="58" width="44" height="8" rx="3" fill="#e63946" stroke="#000" stroke-width="1.5"/></svg>"""


def night_svg(tmp_path):
    path = tmp_path / "night.svg"
    path.write_text(SVG)
    return path


def palette_index(flat, colour):
    return int(np.flatnonzero((flat.palette[:, :3] == colour).all(axis=1))[0])


def test_dark_background_is_thick_and_black_strokes_are_not(tmp_path):
    flat = flatten_colours(mcdf.load_image(night_svg(tmp_path), input_size=512))
    night, black = palette_index(flat, NIGHT), palette_index(flat, (0, 0, 0))
    thick = thick_colours(flat, np.array([night, black]))
    assert thick[night] and not thick[black]
    outline = extract_outline(flat)
    assert not outline.mask[flat.labels == night].any()
    assert outline.mask[flat.labels == black].all()
    assert outline.colour == (0, 0, 0, 255)


def test_one_dark_colour_always_stays_in_the_outline(tmp_path):
    flat = flatten_colours(mcdf.load_image(night_svg(tmp_path), input_size=512))
    night, black = palette_index(flat, NIGHT), palette_index(flat, (0, 0, 0))
    assert not thick_colours(flat, np.array([night])).any()  # the only dark colour: the paper's outline
    both = thick_colours(flat, np.array([black, night]))  # (order does not matter)
    assert both.sum() == 1 and both[night]


def test_night_sky_sprite_renders_its_stroke_edges_smoothly(tmp_path):
    # With the sky in the outline the sky-stroke boundary came from the nearest outline-colour
    # texel: 38.3 dB against the vector truth at 1024 (4x). As a region: 47.5 dB.
    svg = night_svg(tmp_path)
    image = mcdf.encode_file(svg, size=256, input_size=512)
    assert tuple(image.params.outline_colour) == (0, 0, 0, 255)
    truth = mcdf.load_image(svg, input_size=1024)[..., :3]
    ours = mcdf.render(image, width=1024, background=(255, 255, 255, 255))[..., :3]
    assert psnr(truth, ours) > 45.0
