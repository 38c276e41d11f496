"""Lossy sources (issue 11, item 3): compression noise is measured and the merge threshold chosen from it.

Inputs are the bundled OpenMoji, rasterised at 256 here and saved as PNG, q50 JPEG (over white)
and q60 lossy WebP.
"""

import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf.plugins.flatten import NOISE_LEVEL, compression_noise, flatten_colours

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "openmoji"


def _over_white(rgba):
    a = rgba[..., 3:4].astype(np.float32) / 255
    return (rgba[..., :3] * a + 255 * (1 - a) + 0.5).astype(np.uint8)


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lossy")
    rgba = mcdf.load_image(EXAMPLES / "1F335.svg", input_size=256)
    white = _over_white(rgba)
    files = {"png": folder / "cactus.png", "png white": folder / "cactus-white.png",
             "jpeg": folder / "cactus.jpg", "webp": folder / "cactus.webp"}
    Image.fromarray(rgba).save(files["png"])
    Image.fromarray(white).save(files["png white"])
    Image.fromarray(white).save(files["jpeg"], quality=50)
    Image.fromarray(rgba).save(files["webp"], quality=60)
    return files


def _noise(path):
    import cv2

    rgba = mcdf.load_image(path, input_size=None)
    return compression_noise(cv2.morphologyEx(rgba, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)))


def test_clean_art_measures_no_noise_and_lossy_files_do(variants):
    assert _noise(variants["png"]) < NOISE_LEVEL / 3 and _noise(variants["png white"]) < NOISE_LEVEL / 3
    assert _noise(variants["jpeg"]) > 2 * NOISE_LEVEL and _noise(variants["webp"]) > 2 * NOISE_LEVEL


def test_clean_art_keeps_the_default_settings(variants):
    flat = flatten_colours(mcdf.load_image(variants["png"], input_size=None))
    assert flat.settings == {}
    image = mcdf.encode_file(variants["png"], size=128)
    assert not any("lossy" in w for w in image.info["warnings"])


@pytest.mark.parametrize("lossy, clean", [("jpeg", "png white"), ("webp", "png")])
def test_a_lossy_file_gets_the_pngs_colours(variants, lossy, clean):
    reference = mcdf.encode_file(variants[clean], size=128)
    image = mcdf.encode_file(variants[lossy], size=128)
    assert len(image.lut) == len(reference.lut)
    assert image.info["regions"] <= 4 * reference.info["regions"] + 40  # not hundreds of islands of ringing
    assert any(w.startswith("lossy source") and "merge_threshold" in w for w in image.info["warnings"])


def test_an_explicit_merge_threshold_is_used_as_it_is(variants):
    rgba = mcdf.load_image(variants["jpeg"], input_size=None)
    assert flatten_colours(rgba, merge_threshold=8.0).settings == {}
    assert flatten_colours(rgba).settings["merge_threshold"] == 20.0
    image = mcdf.encode_file(variants["jpeg"], size=128, merge_threshold=8.0)
    assert not any("lossy" in w for w in image.info["warnings"])


def _jpeg(rgba, quality, folder, name):
    path = folder / f"{name}.jpg"
    Image.fromarray(_over_white(rgba)).save(path, quality=quality)
    return path


def test_a_light_colour_beside_white_stays_a_colour(tmp_path):
    # Light grey is 17 delta E from white, inside the lossy merge threshold, but it is a peak of
    # the colour histogram of its own: noise spreads white's pixels, it does not make a second
    # flat colour of thousands of pixels.
    rgba = np.full((256, 256, 4), 255, np.uint8)
    yy, xx = np.mgrid[:256, :256]
    rgba[(yy - 128) ** 2 + (xx - 128) ** 2 < 90 ** 2] = (0, 0, 0, 255)
    rgba[(yy - 128) ** 2 + (xx - 128) ** 2 < 80 ** 2] = (208, 207, 206, 255)
    rgba[60:100, 100:156] = (155, 155, 154, 255)
    flat = flatten_colours(np.array(Image.open(_jpeg(rgba, 50, tmp_path, "grey")).convert("RGBA")))
    assert flat.settings  # judged lossy
    assert len(flat.palette) == 4
    assert np.abs(flat.palette.astype(int) - (208, 207, 206, 255)).max(axis=1).min() <= 3


@pytest.mark.parametrize("name", ["1F604", "1F409"])
def test_colours_the_codec_made_are_not_palette_colours(tmp_path, name):
    # Chroma ringing inside black strokes beside yellow or red (blue-black, dark red): thin bands
    # near another colour in luma, which the PNG of the same art does not have. The dragon's red
    # (234, 90, 71: two shapes of 40 and 200 pixels between black strokes) has no flat pixel the
    # codec's blur left alone: their median is (193, 100, 87), 41 levels off, the blur-model fit
    # (_fitted_colours) is (234, 89, 74).
    rgba = mcdf.load_image(EXAMPLES / f"{name}.svg", input_size=512)
    png = flatten_colours(np.dstack([_over_white(rgba), np.full(rgba.shape[:2], 255, np.uint8)]))
    lossy = flatten_colours(np.array(Image.open(_jpeg(rgba, 50, tmp_path, name)).convert("RGBA")))
    assert lossy.settings and len(lossy.palette) == len(png.palette)
    assert np.abs(lossy.palette.astype(int)[:, None] - png.palette.astype(int)[None]).max(axis=2).min(axis=1).max() <= 8


def test_the_edges_of_a_lossy_source_are_placed_from_its_flat_colours(tmp_path):
    # The colours the sub-pixel distances read are two-colour mixes of palette colours (no
    # ringing, no chroma smear), nearer to the clean source's than the JPEG's own pixels are.
    from mcdf.distance import premultiplied

    rgba = mcdf.load_image(EXAMPLES / "1F6D1.svg", input_size=256)
    clean = premultiplied(np.dstack([_over_white(rgba), np.full(rgba.shape[:2], 255, np.uint8)])).reshape(-1, 4)
    jpeg = np.array(Image.open(_jpeg(rgba, 50, tmp_path, "stop")).convert("RGBA"))
    flat = flatten_colours(jpeg)
    raw_error = np.square(premultiplied(jpeg).reshape(-1, 4) - clean).mean()
    assert np.square(flat.observed - clean).mean() < raw_error / 3
    # and the JPEG's render is near the PNG's (128 fields from 256 pixels, 8x8 JPEG blocks large
    # against the art: -2.0 dB; -3.7 when the edges were unmixed pixel by pixel; against the PNG
    # path of the SVG drawn at 2x -2.89, and -3.13 since edges are smoothed along their length
    # (session 9: the STOP letters' small curves; the 48 OpenMoji at 512 gain 0.27 dB on average))
    png_path = tmp_path / "stop.png"
    Image.fromarray(_over_white(rgba)).save(png_path)
    truth = _over_white(mcdf.load_image(EXAMPLES / "1F6D1.svg", input_size=512))
    from mcdf.plugins.quality_metrics import psnr

    scores = [psnr(truth, mcdf.render(mcdf.encode_file(p, size=128), width=512, background=(255, 255, 255, 255))[..., :3])
              for p in (png_path, tmp_path / "stop.jpg")]
    assert scores[1] > scores[0] - 3.25


def test_clean_art_is_flattened_as_it_always_was():
    # No lossy step for clean art: the colours the distances read are the source's own.
    from mcdf.distance import premultiplied

    rgba = mcdf.load_image(EXAMPLES / "1F604.svg", input_size=256)
    flat = flatten_colours(rgba)
    assert flat.settings == {}
    assert np.array_equal(flat.observed, premultiplied(rgba).reshape(-1, 4))


def test_box_coverage_inverts_the_edge_offset():
    from mcdf.distance import _edge_offset
    from mcdf.plugins.flatten import _box_coverage

    rng = np.random.default_rng(3)
    angle = rng.uniform(0, 2 * np.pi, 2000)
    ux, uy = np.cos(angle), np.sin(angle)
    a = rng.uniform(0.01, 0.99, 2000)
    inside = -_edge_offset(ux, uy, a)
    assert np.abs(_box_coverage(inside, ux, uy) - a).max() < 1e-4


def _shapes_jpeg(rgb, quality=50):
    """A JPEG (decoded, RGBA) of ``rgb``: large flat areas, which a codec keeps nearly exact."""
    import io

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, "JPEG", quality=quality)
    buf.seek(0)
    return np.array(Image.open(buf).convert("RGBA"))


def _antialiased(inside, shape, supersample=8):
    yy, xx = np.mgrid[: shape[0] * supersample, : shape[1] * supersample]
    mask = inside((yy + 0.5) / supersample, (xx + 0.5) / supersample)
    return mask.reshape(shape[0], supersample, shape[1], supersample).mean(axis=(1, 3))


def test_a_jpeg_of_a_few_flat_shapes_is_judged_lossy_by_the_noise_near_its_edges():
    # Over all its flat pixels a q50 JPEG of large flat shapes wobbles as little as clean art
    # (0.3 %, under NOISE_LEVEL); near its edges it rings. The grey disc's ringing beside black
    # (20 delta E from white, 7 from the grey) stays grey, and a blend beside black on grey is
    # no mix of black and white.
    yy, xx = np.mgrid[:256, :256]
    r = np.hypot(yy - 128, xx - 128)
    rgb = np.full((256, 256, 3), 255, np.uint8)
    rgb[r < 60] = 0
    rgb[r < 45] = (208, 207, 206)
    flat = flatten_colours(_shapes_jpeg(rgb))
    assert flat.noise < NOISE_LEVEL and flat.settings
    grey = np.abs(flat.palette[:, :3].astype(int) - (208, 207, 206)).sum(axis=1).argmin()
    assert np.count_nonzero(flat.labels[r < 43] != grey) == 0

    rgb = np.full((256, 256, 3), 255, np.uint8)
    rgb[40:216, 40:216] = (155, 155, 154)
    disc = _antialiased(lambda y, x: np.hypot(y - 128, x - 128) < 50.3, (256, 256))
    rgb = (rgb * (1 - disc[..., None]) + 0.5).astype(np.uint8)
    flat = flatten_colours(_shapes_jpeg(rgb))
    assert flat.settings
    white = np.abs(flat.palette[:, :3].astype(int) - 255).sum(axis=1).argmin()
    assert np.count_nonzero(flat.labels[46:210, 46:210] == white) == 0


@pytest.mark.parametrize("name", ["curved-leaf-on-square", "chevrons"])
def test_a_444_jpeg_of_large_flat_shapes_is_judged_lossy(name):
    # A 4:4:4 JPEG of a few large flat shapes rings least (1.6 % and 0.45 % of the pixels near
    # their edges wobble at q50, under the 2 % this took before; clean rasters measure at most
    # 0.23): they went the clean way, 18 colours and 361 regions, 9 and 314, where the PNG gives 3.
    import io

    corners = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "corners"
    white = _over_white(mcdf.load_image(corners / f"{name}.svg", input_size=512))
    buf = io.BytesIO()
    Image.fromarray(white).save(buf, "JPEG", quality=50, subsampling=0)
    buf.seek(0)
    flat = flatten_colours(np.array(Image.open(buf).convert("RGBA")))
    assert flat.settings and len(flat.palette) == 3


def test_clean_art_measures_no_noise_near_its_edges():
    import cv2

    from mcdf.plugins.flatten import EDGE_NOISE_LEVEL, EDGE_NOISE_REACH, QUIET_SPREAD

    for name in ("1F6D1", "1F604", "1F409"):
        rgba = mcdf.load_image(EXAMPLES / f"{name}.svg", input_size=512)
        for image in (rgba, np.dstack([_over_white(rgba), np.full(rgba.shape[:2], 255, np.uint8)])):
            spread = cv2.morphologyEx(image, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
            assert compression_noise(spread, within=EDGE_NOISE_REACH, wobble=QUIET_SPREAD) < EDGE_NOISE_LEVEL / 5
            assert flatten_colours(image).settings == {}


def _black_edge_in_a_jpeg(inside, quality: int) -> np.ndarray:
    """Where a black edge (``inside(y, x)`` black, antialiased) on white crosses rows 20-235, as the
    lossy flatten unmixes it from a JPEG: the sum of each row's black coverage over x = 20-179."""
    coverage = _antialiased(inside, (256, 256))
    rgb = np.repeat((255 * (1 - coverage) + 0.5).astype(np.uint8)[..., None], 3, axis=2)
    rgb[:, 200:] = 255
    rgb[:, :20] = 0
    flat = flatten_colours(_shapes_jpeg(rgb, quality))
    assert flat.settings
    black = 1 - flat.observed.reshape(256, 256, 4)[..., 1]
    return black[20:236, 20:180].sum(axis=1) + 20


@pytest.mark.parametrize("quality", [50, 75])
def test_a_lossy_straight_edge_keeps_its_sub_pixel_position(quality):
    # A tilted black edge at x = 100.3 + 0.05 (y - 128): the sum of each row's edge colours
    # (black's coverage) is where the edge crosses the row. Reading the distance off the smoothed
    # coverage itself drew edges towards the pixel grid (0.09 px off on average at q75).
    found = _black_edge_in_a_jpeg(lambda y, x: x < 100.3 + 0.05 * (y - 128), quality)
    truth = 100.3 + 0.05 * (np.arange(20, 236) + 0.5 - 128)
    assert np.abs(found - truth).mean() < 0.05


def _colour_edge_in_a_jpeg(inside, quality: int, colour) -> np.ndarray:
    """Where an edge between black (``inside(y, x)``, antialiased) and a saturated ``colour`` crosses
    rows 20-235 of a 4:2:0 JPEG, as the lossy flatten unmixes it (the sum of each row's black)."""
    coverage = _antialiased(inside, (256, 256))
    rgb = (np.array(colour, np.float64) * (1 - coverage[..., None]) + 0.5).astype(np.uint8)
    rgb[:, 200:], rgb[:, :20] = colour, 0
    rgb[:10], rgb[-10:] = 255, 255
    flat = flatten_colours(_shapes_jpeg(rgb, quality))
    assert flat.settings
    c = int(np.argmax(colour))
    found = flat.palette[np.abs(flat.palette[:, :3].astype(int) - colour).sum(axis=1).argmin()]
    black = 1 - flat.observed.reshape(256, 256, 4)[..., c] / (found[c] / 255)
    return black[20:236, 20:180].sum(axis=1) + 20


@pytest.mark.parametrize("quality, limit", [(50, 0.048), (75, 0.03)])
def test_a_saturated_edge_against_black_is_placed_by_its_luma(quality, limit):
    # 4:2:0 chroma smears an edge between black and orange, red, green or blue over 2 pixels while
    # the codec keeps its luma edge sharp; the unmixed coverage (luma and chroma) is then no clean
    # mix, and the smoothed logit drew the edge towards the pixel grid: 0.053 px off on average at
    # q50, 0.040 at q75 before (tilted edges at x = 100.25 and 100.75 + 0.05 (y - 128)); 0.042 and
    # 0.024 with the pixels whose luma alone says the same as the smoothed estimate.
    errors = []
    for colour in ((244, 170, 65), (210, 47, 39), (92, 158, 49), (97, 178, 228)):
        for offset in (0.25, 0.75):
            found = _colour_edge_in_a_jpeg(lambda y, x: x < 100 + offset + 0.05 * (y - 128), quality, colour)
            truth = 100 + offset + 0.05 * (np.arange(20, 236) + 0.5 - 128)
            errors.append(np.abs(found - truth).mean())
    assert np.mean(errors) < limit


def test_a_small_region_near_a_larger_colour_keeps_its_colour():
    # A blue disc (800 px) 17 delta E from the light blue around it: noise scatters its values so
    # that none is a peak of the histogram, and within the lossy merge threshold it joined the
    # light blue. Its flat pixels are one connected part whose median is its colour.
    yy, xx = np.mgrid[:256, :256]
    rgb = np.full((256, 256, 3), 255, np.uint8)
    rgb[30:226, 30:226] = 0
    rgb[36:220, 36:220] = (146, 211, 245)
    r = np.hypot(yy - 128, xx - 128)
    rgb[r < 22] = 0
    rgb[r < 16] = (97, 178, 228)
    flat = flatten_colours(_shapes_jpeg(rgb))
    assert flat.settings and len(flat.palette) == 4
    assert np.abs(flat.palette[:, :3].astype(int) - (97, 178, 228)).max(axis=1).min() <= 6
    blue = np.abs(flat.palette[:, :3].astype(int) - (97, 178, 228)).max(axis=1).argmin()
    assert np.count_nonzero(flat.labels[r < 14] != blue) == 0


def test_a_small_fill_inside_a_stroke_keeps_its_colour():
    # Orange eyebrows (9 px wide, in 3-px black strokes) on a yellow face (as OpenMoji 1F92F's):
    # a q50 JPEG leaves them few flat pixels, a thin band near the yellow-black line, which the
    # codec-colour test took for a blurred edge between yellow and black; the blends it explains
    # make it as thick as it is drawn, and it stays.
    def capsule(cy, cx, half_length, radius):
        return lambda y, x: np.hypot(y - cy, x - cx - np.clip(x - cx, -half_length, half_length)) < radius

    layers = [((0, 0, 0), lambda y, x: np.hypot(y - 128, x - 128) < 110),
              ((252, 234, 43), lambda y, x: np.hypot(y - 128, x - 128) < 104)]
    for cx in (90, 166):
        layers += [((0, 0, 0), capsule(80, cx, 16, 7.5)), ((241, 179, 28), capsule(80, cx, 16, 4.5))]
    rgb = np.full((256, 256, 3), 255.0)
    for colour, inside in layers:
        a = _antialiased(inside, (256, 256))[..., None]
        rgb = rgb * (1 - a) + np.array(colour, float) * a
    flat = flatten_colours(_shapes_jpeg((rgb + 0.5).astype(np.uint8)))
    assert flat.settings and len(flat.palette) == 4
    orange = np.abs(flat.palette[:, :3].astype(int) - (241, 179, 28)).max(axis=1)
    assert orange.min() <= 12
    inside = capsule(80, 90, 16, 3)(*np.mgrid[:256, :256]) | capsule(80, 166, 16, 3)(*np.mgrid[:256, :256])
    assert np.all(flat.labels[inside] == orange.argmin())


def _webp(rgba, quality=60):
    import io

    buf = io.BytesIO()
    Image.fromarray(rgba).save(buf, "WEBP", quality=quality)
    buf.seek(0)
    return np.array(Image.open(buf).convert("RGBA"))


def test_a_lossy_webps_edges_against_transparency_keep_its_exact_alpha():
    # A lossy WebP keeps alpha losslessly: against transparency the alpha is the coverage, exact
    # where the colours smear (an orange disc in a black ring, on transparency).
    rgba = np.zeros((256, 256, 4))
    for colour, radius in (((0, 0, 0), 100), ((244, 170, 65), 94)):
        a = _antialiased(lambda y, x, radius=radius: np.hypot(y - 128, x - 128) < radius, (256, 256))[..., None]
        rgba[..., :3] = rgba[..., :3] * (1 - a) + np.array(colour) * a
        rgba[..., 3:] = np.maximum(rgba[..., 3:], 255 * a)
    source = (rgba + 0.5).astype(np.uint8)
    webp = _webp(source)
    assert np.array_equal(webp[..., 3], source[..., 3])
    flat = flatten_colours(webp)
    assert flat.settings  # judged lossy
    edge = (source[..., 3] > 0) & (source[..., 3] < 255)
    # (unmixed from the colours, smoothed, its alpha was 0.013 off on average, up to 0.04)
    assert np.abs(flat.observed.reshape(256, 256, 4)[..., 3] - source[..., 3] / 255)[edge].max() < 1e-3


@pytest.mark.parametrize("quality", [75, 90])
def test_a_lossy_sharp_edge_keeps_its_own_coverage(quality):
    # Vertical black edges at x = 100.25, 100.4, 100.75: a codec keeps most of such a luma edge
    # sharp, and the pixel's own coverage is exact where the smoothed logit drew it up to 0.04 px
    # towards the pixel grid (0.031-0.036 px off on average at q75-q90 before).
    errors = []
    for offset in (0.25, 0.4, 0.75):
        errors.append(np.abs(_black_edge_in_a_jpeg(lambda y, x: x < 100 + offset, quality) - (100 + offset)).mean())
    assert np.mean(errors) < 0.02


def test_near_lossy_colours_of_one_region_merge():
    # Noise gave one brown (165, 121, 57; OpenMoji 1F528) two peaks of the histogram; their medians
    # are 6.5 delta E apart, within clean art's merge threshold: one colour, the median of both.
    # A colour 9 delta E away (a second green beside 92, 158, 49) stays.
    from mcdf.plugins.flatten import _merge_near_colours

    keyed = np.full((64, 96, 4), 255, np.uint8)
    keyed[:, 32:48, :3], keyed[:, 48:64, :3] = (160, 122, 62), (168, 120, 53)
    keyed[:, 64:80, :3], keyed[:, 80:, :3] = (97, 155, 55), (87, 161, 43)
    labels = np.repeat(np.repeat(np.arange(6, dtype=np.int32)[None], 16, axis=1), 64, axis=0)
    labels[:, :32] = 0
    labels = np.where(labels > 0, labels - 1, 0)  # white, two browns, two greens
    def key(r, g, b):
        return 255 << 24 | r << 16 | g << 8 | b

    keys = np.array([key(255, 255, 255), key(160, 122, 62), key(168, 120, 53), key(97, 155, 55), key(87, 161, 43)])
    seeds, merged, out = _merge_near_colours(keyed, labels.copy(), labels, keys)
    assert len(out) == 4
    assert np.array_equal(merged[:, 32:64], np.full((64, 32), merged[0, 32]))
    brown = out[merged[0, 32]]
    assert abs(((brown >> 16) & 255) - 164) <= 4 and abs((brown & 255) - 57) <= 5


def test_a_colour_split_along_a_codecs_blocks_merges():
    # A q50 JPEG split OpenMoji 1F3DC's narrow green cactus (92, 158, 49) into stripes of two values
    # along its blocks (medians 97, 155, 55 and 87, 161, 43, 9.3 delta E apart, beyond clean art's
    # merge threshold): their flat pixels touch everywhere, which two real colours' do only along the
    # boundary between them. The two 16 px bands of greens as far apart beside it stay two colours.
    from mcdf.plugins.flatten import _merge_near_colours

    def key(r, g, b):
        return 255 << 24 | r << 16 | g << 8 | b

    keys = np.array([key(255, 255, 255), key(97, 155, 55), key(87, 161, 43)], np.int64)
    keyed = np.full((64, 64, 4), 255, np.uint8)
    labels = np.zeros((64, 64), np.int32)
    stripes = (np.arange(12) // 3) % 2  # 3 px stripes across a bar 12 px wide
    labels[:, 8:20] = 1 + stripes[None]
    keyed[:, 8:20, :3] = np.where(stripes[None, :, None] == 0, (97, 155, 55), (87, 161, 43))
    seeds, merged, out = _merge_near_colours(keyed, labels.copy(), labels, keys, 20.0)
    assert len(out) == 2 and len(np.unique(merged[:, 8:20])) == 1
    green = out[merged[0, 10]]
    assert abs(((green >> 8) & 255) - 158) <= 3
    # Without the lossy threshold (clean art's call) nothing beyond 8 delta E merges.
    assert len(_merge_near_colours(keyed, labels.copy(), labels, keys)[2]) == 3
    bands = np.zeros((64, 64), np.int32)
    bands[:, 16:32], bands[:, 32:48] = 1, 2
    keyed[:, 16:32, :3], keyed[:, 32:48, :3] = (97, 155, 55), (87, 161, 43)
    assert len(_merge_near_colours(keyed, bands.copy(), bands, keys, 20.0)[2]) == 3


def test_a_codec_colour_between_a_stroke_and_a_thin_colour_goes():
    # A dark red band (78, 0, 0) between black strokes and thin red ones (207, 48, 40), which have
    # no flat pixels and so come later in the palette (OpenMoji 1F4DA): a mix of black and red,
    # judged against the colours that label more pixels, not those found first.
    from mcdf.plugins.flatten import _drop_codec_colours

    def key(r, g, b):
        return 255 << 24 | r << 16 | g << 8 | b

    keys = np.array([key(255, 255, 255), key(0, 0, 0), key(78, 0, 0), key(207, 48, 40)], np.int64)
    labels = np.zeros((64, 64), np.int32)
    labels[:, 20:30] = 1
    labels[:, 30:32] = 2
    labels[:, 32:44] = 3
    seeds = np.where(np.isin(labels, (0, 1, 2)), labels, -1)  # the red has no flat pixels
    _, out_labels, out = _drop_codec_colours(seeds, labels, keys, 20.0, 0.24)
    assert list(out) == [keys[0], keys[1], keys[3]]
    assert np.all(out_labels[:, 30:32] == -1)


def _disc_on_square_jpeg(inside, outside, quality=50):
    from mcdf import testing

    clean = testing.draw((256, 256), [testing.polygon([(20, 20), (236, 20), (236, 236), (20, 236)], outside),
                                      testing.disc(128, 128, 80, inside)], background=testing.WHITE)
    buf = io.BytesIO()
    Image.fromarray(clean[..., :3]).save(buf, "JPEG", quality=quality, subsampling=2)  # 4:2:0 chroma
    return clean, np.array(Image.open(io.BytesIO(buf.getvalue())).convert("RGBA"))


@pytest.mark.parametrize("inside, outside", [((163, 230, 53, 255), (30, 58, 138, 255)),  # lime on navy
                                             ((245, 197, 24, 255), (21, 128, 61, 255)),  # yellow on green
                                             ((214, 40, 40, 255), (0, 0, 0, 255))])  # red on black
def test_a_saturated_edge_in_420_chroma_keeps_its_coverage(inside, outside):
    # 4:2:0 chroma smears the disc's edge over two pixels or more, where luma keeps it sharp: its
    # coverage is read from luma, and a smeared pixel (a bad fit of the two colours, which a mix
    # with the white far outside the square fits better) is no third colour (session 8: lime on
    # navy RMS 0.056 -> 0.028, largest error 0.99 -> 0.31; yellow on green 0.042 -> 0.031, red on
    # black 0.040 -> 0.034). (Orange on violet, a luma step under LUMA_STEP, stays at 0.060.)
    from mcdf.distance import premultiplied

    clean, jpeg = _disc_on_square_jpeg(inside, outside)
    flat = flatten_colours(jpeg)
    assert flat.settings and len(flat.palette) == 3

    a, b = (np.array(c[:3], np.float32) / 255 for c in (inside, outside))

    def coverage(observed):
        return np.clip(((observed.reshape(256, 256, 4)[..., :3] - b) @ (a - b)) / float((a - b) @ (a - b)), 0, 1)

    yy, xx = np.mgrid[:256, :256]
    ring = np.abs(np.hypot(yy + 0.5 - 128, xx + 0.5 - 128) - 80) < 3
    error = (coverage(flat.observed) - coverage(premultiplied(clean).reshape(-1, 4)))[ring]
    assert np.sqrt(np.mean(error ** 2)) < 0.037 and np.abs(error).max() < 0.4
    white = np.flatnonzero((flat.palette == 255).all(axis=1))
    assert not np.isin(flat.labels[30:226, 30:226], white).any()


def test_a_lossy_edge_is_smoothed_along_its_length(monkeypatch):
    # A q50 JPEG quantises each block's frequencies on its own: a stroke's edge pixels are off by a
    # few hundredths of coverage from pixel to pixel (a black chevron, 14 px wide, on white), and
    # the sharp-edge step keeps them. Averaged along the edge (each neighbour's distance moved to
    # the pixel along the mean normal), the edge colours are nearer the clean raster's.
    import cv2

    from mcdf.distance import premultiplied
    from mcdf.plugins import flatten

    def chevron(y, x):
        return (np.abs(np.abs(x - 128) * 0.87 - (y - 40) * 0.5) < 7.3) & (y > 30) & (y < 230)

    coverage = _antialiased(chevron, (256, 256))
    rgb = np.repeat((255 * (1 - coverage) + 0.5).astype(np.uint8)[..., None], 3, axis=2)
    clean = premultiplied(np.dstack([rgb, np.full((256, 256), 255, np.uint8)]))
    edge = cv2.morphologyEx(rgb, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)).max(axis=2) > 0
    jpeg = _shapes_jpeg(rgb, 50)

    def error():
        flat = flatten_colours(jpeg)
        assert flat.settings and len(flat.palette) == 2
        return float(np.sqrt(np.square(flat.observed.reshape(256, 256, 4) - clean)[edge].mean()))

    smoothed = error()
    monkeypatch.setattr(flatten, "ALONG_EDGE_REACH", 0)
    assert smoothed < 0.85 * error()


def test_a_small_shape_between_strokes_gets_its_colour_from_a_blur_model():
    # A red diamond of 240 px (13 px wide) inside black on white, as a q50 4:2:0 JPEG: chroma
    # smears its red into the black, so its flat pixels' median is pale, (198, 104, 89); the
    # blur-model fit gives (228, 89, 74).
    yy, xx = np.mgrid[:256, :256]
    rgb = np.full((256, 256, 3), 255, np.uint8)
    rgb[np.abs(yy - 128) + np.abs(xx - 128) < 40] = 0
    diamond = _antialiased(lambda y, x: np.abs(y - 128) / 3 + np.abs(x - 128) < 6.3, (256, 256))
    rgb = (rgb * (1 - diamond[..., None]) + np.array([234, 90, 71]) * diamond[..., None] + 0.5).astype(np.uint8)
    flat = flatten_colours(_shapes_jpeg(rgb, 50))
    assert flat.settings and len(flat.palette) == 3
    assert np.abs(flat.palette[:, :3].astype(int) - (234, 90, 71)).max(axis=1).min() <= 8


@pytest.mark.parametrize("colour, ground", [((241, 179, 28), (0, 0, 0)), ((0, 0, 0), (255, 255, 255)),
                                            ((234, 90, 71), (0, 0, 0)), ((255, 255, 255), (29, 78, 216))])
def test_a_lossy_sources_thin_tips_keep_their_coverage(monkeypatch, colour, ground):
    # Three acute wedges (0.18 px wider per px, tips at x = 60, one level, two tilted) in a q50 JPEG:
    # the smoothing and the logit model an edge with one side, so where a wedge is 1-2 px wide its
    # coverage faded below one half and its tip came out short. Its pixels keep their luma's coverage
    # there (THIN_DEPTH): the edge colours are nearer the clean raster's (RMS 10.1 -> 7.7 levels for
    # orange on black, 7.7 -> 5.5 black on white, 5.6 -> 5.05 red on black, 5.45 -> 4.6 white on blue).

    def wedges(y, x):
        found = np.zeros(np.broadcast(y, x).shape, bool)
        for centre, slope in ((60, 0.0), (128, 0.1), (196, -0.07)):
            found |= (x > 60) & (x < 200) & (np.abs(y - centre - slope * (x - 60)) < 0.09 * (x - 60))
        return found

    coverage = _antialiased(wedges, (256, 256))[..., None]
    rgb = (np.array(ground, float) * (1 - coverage) + np.array(colour, float) * coverage + 0.5).astype(np.uint8)
    rgb[:, :20] = 255 if ground == (0, 0, 0) else 0
    kept, smoothed = _edge_errors_with_and_without_the_thin_rule(rgb, monkeypatch)
    assert kept < 0.93 * smoothed


@pytest.mark.parametrize("width, gain", [(1.2, 0.8), (2.6, 1.05)])
@pytest.mark.parametrize("line, ground", [((0, 0, 0), (255, 255, 255)), ((255, 255, 255), (0, 0, 0))])
def test_a_lossy_thin_ring_keeps_its_coverage_and_a_wider_one_its_smoothing(monkeypatch, width, gain, line, ground):
    # A ring of radius 90 px, 1.2 or 2.6 px wide, in a q50 JPEG. The thin one's edge colours are
    # nearer the clean raster's with its pixels' own luma coverage (RMS 14.4 -> 10.2 levels black on
    # white, 23.0 -> 15.4 white on black); a ring 2.6 px wide is no thin part (its middle lies more than
    # THIN_DEPTH inside it) and keeps the smoothed edges (4.2 and 4.4 either way, within 2 %; taken as
    # thin, THIN_DEPTH 1.5, they were 8.3 and 8.4).

    def radius(y, x):
        return np.hypot(y - 128, x - 128)

    ring = _antialiased(lambda y, x: (radius(y, x) > 90) & (radius(y, x) < 90 + width), (256, 256))[..., None]
    rgb = (np.array(ground, float) * (1 - ring) + np.array(line, float) * ring + 0.5).astype(np.uint8)
    kept, smoothed = _edge_errors_with_and_without_the_thin_rule(rgb, monkeypatch)
    assert kept < gain * smoothed


def _edge_errors_with_and_without_the_thin_rule(rgb, monkeypatch):
    """RMS error of a q50 JPEG's flattened edge colours against the clean raster ``rgb``,
    with the thin-part rule and with THIN_DEPTH 0 (every edge smoothed)."""
    import cv2

    from mcdf.distance import premultiplied
    from mcdf.plugins import flatten

    clean = premultiplied(np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)]))
    edge = cv2.morphologyEx(rgb, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)).max(axis=2) > 0
    jpeg = _shapes_jpeg(rgb, 50)

    def error():
        flat = flatten_colours(jpeg)
        assert flat.settings
        return float(np.sqrt(np.square(flat.observed.reshape(*rgb.shape[:2], 4) - clean)[edge].mean()))

    kept = error()
    monkeypatch.setattr(flatten, "THIN_DEPTH", 0)
    return kept, error()
