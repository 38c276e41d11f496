"""A thin band of one colour between two others flattens to that colour, from a clean raster.

Art drawn with resvg (``mcdf.load_image`` of an SVG): a disc split by a band 1.6-2.6 px wide, colour
A on one side and B on the other, with or without a black outline. The band has no flat pixel, and
its edge pixels are mixes of its colour and the fill beside it, a run of values each far from the
others: before ``_mixes_of_others`` every such mix was a palette colour of its own (4-9 colours for
one band) and the encode drew the band as a ragged line, 19-25 dB near it at 2x.
"""

import math

import cv2
import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf.plugins.flatten import MERGE_THRESHOLD, _to_lab, flatten_colours

SIZE = 256
RED, BLUE, WHITE, BLACK = "#e53935", "#1e88e5", "#ffffff", "#000000"


def _svg(a: str, b: str, band: str, width: float, angle: float, outline: bool, band_only: bool = False) -> str:
    """A disc of radius 90 split by a band ``width`` px wide through its centre, ``angle`` degrees from vertical."""
    t = math.radians(angle)
    along, across = (math.sin(t), -math.cos(t)), (math.cos(t), math.sin(t))
    centre = SIZE / 2

    def strip(offset: float, half_width: float) -> str:
        cx, cy = centre + offset * across[0], centre + offset * across[1]
        return " ".join(f"{cx + s * 300 * along[0] + u * half_width * across[0]:.4f},"
                        f"{cy + s * 300 * along[1] + u * half_width * across[1]:.4f}"
                        for s, u in ((-1, -1), (1, -1), (1, 1), (-1, 1)))

    inner = 90 - (4 if outline else 0)
    band_polygon = f'<polygon points="{strip(0.3, width / 2)}" fill="{BLACK if band_only else band}"/>'
    body = band_polygon if band_only else (
        f'<circle cx="{centre}" cy="{centre}" r="90" fill="{a}"/>'
        f'<polygon points="{strip(0.3 + 250, 250)}" fill="{b}"/>' + band_polygon)
    drawn = f'<g clip-path="url(#c)">{body}</g>'
    if outline and not band_only:
        drawn += f'<circle cx="{centre}" cy="{centre}" r="86" fill="none" stroke="#000" stroke-width="8"/>'
    return (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {SIZE} {SIZE}" width="{SIZE}" height="{SIZE}">'
            f'<defs><clipPath id="c"><circle cx="{centre}" cy="{centre}" r="{inner}"/></clipPath></defs>{drawn}</svg>')


def _drawn(tmp_path, text: str, size: int = SIZE) -> np.ndarray:
    path = tmp_path / "art.svg"
    path.write_text(text)
    return mcdf.load_image(path, input_size=size)


def _rgb(hex_colour: str) -> tuple:
    return tuple(int(hex_colour[i : i + 2], 16) for i in (1, 3, 5))


def _colours(flat) -> set:
    return {tuple(int(c) for c in p[:3]) for p in flat.palette if p[3] == 255}


@pytest.mark.parametrize("width, angle", [(1.6, 0), (2.0, 20), (2.6, 20), (2.0, 45)])
@pytest.mark.parametrize("outline", [False, True])
def test_a_thin_light_band_is_one_colour(tmp_path, width, angle, outline):
    rgba = _drawn(tmp_path, _svg(RED, BLUE, WHITE, width, angle, outline))
    flat = flatten_colours(rgba)
    expected = {_rgb(RED), _rgb(BLUE), _rgb(WHITE)} | ({_rgb(BLACK)} if outline else set())
    assert _colours(flat) == expected
    # The pixels more than half band are the band's colour.
    band = _drawn(tmp_path, _svg(RED, BLUE, WHITE, width, angle, outline, band_only=True))[..., 3] > 127
    white = (flat.palette[flat.labels][..., :3] == 255).all(axis=2)
    assert white[band].mean() > 0.9


@pytest.mark.parametrize("a, b, band, outline", [
    ("#ffd54f", "#81d4fa", "#212121", False),  # a dark band between yellow and light blue
    ("#ffd54f", "#81d4fa", "#4a148c", True),  # a dark purple one inside a black outline
    ("#6d4c41", "#3949ab", "#fff59d", True),  # pale yellow between brown and indigo
    ("#43a047", "#43a047", "#ffffff", True),  # a white cut through one green shape
    ("#bdbdbd", "#1e88e5", "#ffffff", True),  # white beside a light grey, 17 delta E from it (and 6 from
    # its mix with the grey, 239, as frequent as white at 0 degrees: the purest member is the colour)
])
@pytest.mark.parametrize("angle", [0, 30])
def test_a_thin_band_keeps_its_own_colour(tmp_path, a, b, band, outline, angle):
    """(A dark grey band inside a black outline is drawn black: its mixes with the yellow lie within the
    unmixing tolerance of the line from yellow to black.)"""
    flat = flatten_colours(_drawn(tmp_path, _svg(a, b, band, 2.0, angle, outline)))
    assert _colours(flat) == {_rgb(a), _rgb(b), _rgb(band)} | ({_rgb(BLACK)} if outline else set())


def test_two_thin_strokes_beside_each_other_stay_two_colours(tmp_path):
    """A pale line beside a white one on red: neither is a mix of the other and red, both are the art's."""
    centre = SIZE / 2
    text = (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {SIZE} {SIZE}" width="{SIZE}" height="{SIZE}">'
            f'<rect x="40" y="40" width="176" height="176" fill="{RED}"/>'
            f'<line x1="60" y1="70" x2="196" y2="{centre}" stroke="#ffffff" stroke-width="2"/>'
            f'<line x1="60" y1="140" x2="196" y2="190" stroke="#fff176" stroke-width="2"/></svg>')
    flat = flatten_colours(_drawn(tmp_path, text))
    assert _colours(flat) == {_rgb(RED), (255, 255, 255), (255, 241, 118)}


def test_a_thin_band_renders_near_its_vector_truth(tmp_path):
    """Through the PNG path (``mcdf.encode_file``), rendered at 2x the fields: near the band as a whole region."""
    text = _svg(RED, BLUE, WHITE, 1.3, 20, True)  # drawn at 512: 2.6 px
    png = tmp_path / "art.png"
    Image.fromarray(_drawn(tmp_path, text, 512)).save(png)
    image = mcdf.encode_file(png)  # 256 fields from the 512 raster
    truth = _drawn(tmp_path, text, 512)
    band = _drawn(tmp_path, _svg(RED, BLUE, WHITE, 1.3, 20, True, band_only=True), 512)[..., 3] > 0
    near = cv2.dilate(band.view(np.uint8), np.ones((9, 9), np.uint8)) > 0
    ours = mcdf.render(image, width=512, background=(255, 255, 255, 255))[..., :3].astype(float)
    a = truth[..., 3:4] / 255.0
    reference = truth[..., :3] * a + 255 * (1 - a)
    mse = ((ours - reference) ** 2)[near].mean()
    assert 10 * math.log10(255**2 / mse) > 26.0


def test_thin_strokes_of_many_colours_stay_colours(tmp_path):
    """Twenty strokes 2 px wide in colours of their own, apart on one fill: some colours are near mixes of
    others and the fill, but no stroke's pixels lie with another's, so each stays a colour."""
    rng = np.random.default_rng(7)
    colours: list = []
    while len(colours) < 20:  # apart from each other and the fill by more than the merge threshold
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        lab = _to_lab(np.array([0xFF000000 | colour[0] << 16 | colour[1] << 8 | colour[2]], np.int64))[0]
        known = _to_lab(np.array([0xFF000000 | r << 16 | g << 8 | b for r, g, b in colours + [_rgb(RED)]], np.int64))
        if np.linalg.norm(known - lab, axis=1).min() > 2 * MERGE_THRESHOLD:
            colours.append(colour)
    lines = "".join(f'<line x1="{20 + 11 * k}" y1="30" x2="{26 + 11 * k}" y2="226" stroke="#{r:02x}{g:02x}{b:02x}" '
                    f'stroke-width="2"/>' for k, (r, g, b) in enumerate(colours))
    text = (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {SIZE} {SIZE}" width="{SIZE}" height="{SIZE}">'
            f'<rect x="10" y="10" width="236" height="236" fill="{RED}"/>{lines}</svg>')
    flat = flatten_colours(_drawn(tmp_path, text))
    assert _colours(flat) == {_rgb(RED)} | set(colours)
