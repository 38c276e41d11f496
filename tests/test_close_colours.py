"""Clean art with close colours: a cel shade a few levels darker than its fill, black strokes on
a near-black sky. Both are drawn colours (exactly flat over many pixels) that the merge threshold
(8 delta E) would join, and their antialiased edges spread over fewer levels than an edge, which
the compression-noise measure read as a codec's wobble (merge threshold 20)."""

import io

import cv2
import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf.plugins.flatten import EDGE_NOISE_LEVEL, EDGE_NOISE_REACH, QUIET_SPREAD, compression_noise, flatten_colours

# A disc with a shade 16 levels darker clipped inside it, twice, and a black-stroked disc on a
# near-black sky (black against #101018: 6 delta E).
CEL = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 72 72" width="72" height="72">
<circle cx="26" cy="30" r="18" fill="rgb(90,140,220)"/>
<clipPath id="a"><circle cx="26" cy="30" r="17.2"/></clipPath>
<circle clip-path="url(#a)" cx="34" cy="36" r="14" fill="rgb(74,124,204)"/>
<circle cx="48" cy="46" r="16" fill="rgb(200,90,90)"/>
<clipPath id="b"><circle cx="48" cy="46" r="15.2"/></clipPath>
<circle clip-path="url(#b)" cx="55" cy="52" r="12" fill="rgb(188,78,78)"/></svg>"""
NIGHT = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 72 72" width="72" height="72">
<rect width="72" height="72" fill="#101018"/>
<circle cx="36" cy="36" r="20" fill="#ffb703" stroke="#000" stroke-width="2"/></svg>"""
CEL_COLOURS = {(90, 140, 220), (74, 124, 204), (200, 90, 90), (188, 78, 78)}


def raster(tmp_path, svg, name="art.svg", size=512):
    path = tmp_path / name
    path.write_text(svg)
    return path, mcdf.load_image(path, input_size=size)


def opaque_colours(flat):
    return {tuple(int(v) for v in c[:3]) for c in flat.palette if c[3] == 255}


def near_edge_noise(rgba, image=True):
    spread = cv2.morphologyEx(rgba, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
    return compression_noise(spread, within=EDGE_NOISE_REACH, wobble=QUIET_SPREAD, image=rgba if image else None)


def test_cel_shades_are_colours_of_their_own(tmp_path):
    _, rgba = raster(tmp_path, CEL)
    flat = flatten_colours(rgba)
    assert flat.settings == {}  # clean art, not a lossy source
    assert CEL_COLOURS <= opaque_colours(flat)
    # An explicit merge threshold is used as it is: the shades join their fills.
    merged = opaque_colours(flatten_colours(rgba, merge_threshold=8.0))
    assert len(CEL_COLOURS & merged) == 2


def test_black_strokes_on_a_near_black_sky_stay(tmp_path):
    path, rgba = raster(tmp_path, NIGHT)
    flat = flatten_colours(rgba)
    assert {(0, 0, 0), (16, 16, 24), (255, 183, 3)} <= opaque_colours(flat)
    image = mcdf.encode_file(path, size=256, input_size=512)
    assert tuple(image.params.outline_colour) == (0, 0, 0, 255)
    ours = mcdf.render(image, width=512)[..., :3].astype(np.float64)
    truth = rgba[..., :3].astype(np.float64)
    ring = (np.abs(np.hypot(*np.mgrid[:512, :512] - 255.5) - 20 * 512 / 72) < 3)  # on the stroke
    assert np.abs(ours - truth)[ring].mean() < 8  # the stroke is drawn black, not sky


def test_low_contrast_clean_edges_are_no_compression_noise(tmp_path):
    _, rgba = raster(tmp_path, CEL)
    assert near_edge_noise(rgba, image=False) > EDGE_NOISE_LEVEL  # the edges' ramps wobble by the spread alone
    assert near_edge_noise(rgba) < EDGE_NOISE_LEVEL / 4


@pytest.mark.parametrize("quality, subsampling", [(50, 2), (90, 2), (75, 0), (95, 0)])
def test_jpegs_of_the_cel_art_are_still_lossy(tmp_path, quality, subsampling):
    _, rgba = raster(tmp_path, CEL)
    white = (rgba[..., :3] * (rgba[..., 3:] / 255.0) + 255 * (1 - rgba[..., 3:] / 255.0) + 0.5).astype(np.uint8)
    data = io.BytesIO()
    Image.fromarray(white).save(data, "JPEG", quality=quality, subsampling=subsampling)
    jpeg = np.dstack([np.asarray(Image.open(data).convert("RGB")), np.full(white.shape[:2], 255, np.uint8)])
    assert flatten_colours(np.ascontiguousarray(jpeg)).settings != {}
