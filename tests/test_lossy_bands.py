"""A thin band of a real colour near a similar one stays a colour in a lossy source.

Art drawn at 2x (supersampled), area-reduced, saved as a q50 JPEG or a q60 WebP: a red disc inside
a white ring 2-4 px wide on light grey (208). White is 16.5 delta E from the grey, inside the lossy
merge threshold (20): before ``_banded_colours`` the band had no palette entry of its own and drew
as grey and red.
"""

import cv2
import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf.plugins.flatten import _to_lab, flatten_colours
from mcdf.plugins.quality_metrics import psnr

RED, WHITE, GREY = (210, 46, 36), (255, 255, 255), (208, 208, 208)
SIZE = 256


def _coverage(inside, size, supersample=4):
    yy, xx = np.mgrid[: size * supersample, : size * supersample]
    mask = inside((yy + 0.5) / supersample, (xx + 0.5) / supersample)
    return mask.reshape(size, supersample, size, supersample).mean(axis=(1, 3))


def _ring_art(width: float, inner=RED, colour=WHITE, ground=GREY):
    """(rgb, band coverage) at SIZE: drawn at 2x, area-reduced."""
    big = 2 * SIZE
    radius = lambda y, x: np.hypot(y - big / 2, x - big / 2)  # noqa: E731
    disc = _coverage(lambda y, x: radius(y, x) < 0.3 * big, big)[..., None]
    ring = _coverage(lambda y, x: radius(y, x) < 0.3 * big + 2 * width, big)[..., None]
    rgb = np.array(ground, float) * (1 - ring) + np.array(colour, float) * ring
    rgb = rgb * (1 - disc) + np.array(inner, float) * disc
    band = (ring - disc)[..., 0]

    def reduce(a):
        return a.reshape(SIZE, 2, SIZE, 2, *a.shape[2:]).mean(axis=(1, 3))

    return (reduce(rgb) + 0.5).astype(np.uint8), reduce(band)


def _saved(rgb, tmp_path, fmt, quality):
    path = tmp_path / f"ring.{fmt.lower()}"
    extra = {"method": 4} if fmt == "WEBP" else {}
    Image.fromarray(rgb).save(path, fmt, quality=quality, **extra)
    return path


def _key(rgb):
    return np.array([0xFF000000 | rgb[0] << 16 | rgb[1] << 8 | rgb[2]], np.int64)


@pytest.mark.parametrize("width, fmt, quality, colours", [
    (2.0, "JPEG", 50, (RED, WHITE, GREY)), (4.0, "JPEG", 50, (RED, WHITE, GREY)), (2.0, "WEBP", 60, (RED, WHITE, GREY)),
    (2.6, "JPEG", 75, (RED, WHITE, GREY)),
    # white beside a lighter grey (10.6 delta E): the 4 px band has flat pixels, a peak of its own, and
    # was dropped as a codec's colour (near the grey end of the line from grey to blue)
    (4.0, "JPEG", 90, ((40, 90, 200), WHITE, (225, 225, 225))), (4.0, "WEBP", 60, ((40, 90, 200), WHITE, (225, 225, 225)))])
def test_a_thin_white_band_beside_light_grey_stays_a_colour(tmp_path, width, fmt, quality, colours):
    inner, colour, ground = colours
    rgb, band = _ring_art(width, inner, colour, ground)
    lossy = _saved(rgb, tmp_path, fmt, quality)
    png = tmp_path / "ring.png"
    Image.fromarray(rgb).save(png)
    flat = flatten_colours(np.array(Image.open(lossy).convert("RGBA")))
    assert flat.settings  # judged lossy
    # the palette has an entry for the band, nearer its colour than the ground's
    lab = _to_lab(flat.palette.astype(np.int64) @ np.array([1 << 16, 1 << 8, 1, 1 << 24], np.int64))
    to_band, to_ground = (np.linalg.norm(lab - _to_lab(_key(c))[0], axis=1) for c in (colour, ground))
    ours = int(np.argmin(to_band))
    assert to_band[ours] < 10 and to_band[ours] < to_ground[ours] / 2, flat.palette.tolist()
    # and it labels most of the band's pixels that are at least half its colour
    assert np.mean(flat.labels[band >= 0.5] == ours) > 0.6
    # encoded: the colour is in the LUT and regions carry it
    image = mcdf.encode_file(lossy, size=128)
    lut_band = np.flatnonzero(np.abs(image.lut[:, :3].astype(int) - colour).max(axis=1) <= 24)
    assert lut_band.size, image.lut.tolist()
    assert np.isin(image.region_indices, lut_band).any()
    # rendered (128 fields), near the band it is within 5 dB of the PNG's render and over 27 dB against
    # the raster. Measured: 28.4-38.9 dB; before, 20.1-24.1, drawn in the colours beside the band. The
    # PNG path scores 32.9 (2 px), 35.8 (2.6 px), 38.6-39.7 (4 px) since it draws a thin band in its own
    # colour alone (_mixes_of_others; it took the band's blends with red for colours of their own and
    # scored 23-25 on the thinner bands): the lossy sources are 0.8-2.3 dB behind it, the q60 WebP's
    # 2 px band 4.5.
    near = cv2.dilate((band > 0.02).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    scores = []
    for path in (png, lossy):
        render = mcdf.render(mcdf.encode_file(path, size=128), width=SIZE, background=(255, 255, 255, 255))[..., :3]
        scores.append(psnr(rgb[near][None], render[near][None]))
    assert scores[1] > scores[0] - 5.0 and scores[1] > 27.0, scores
