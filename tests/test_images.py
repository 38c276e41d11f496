"""Writing renders: the PNG writer (OpenCV, fast settings) gives back exactly the pixels it was given."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mcdf.images import encode_png, save_image


@pytest.mark.parametrize("shape", [(1, 1), (1, 1, 3), (1, 1, 4), (5, 7), (5, 7, 3), (3, 2, 4), (64, 33, 4)])
def test_png_round_trip(shape):
    rng = np.random.default_rng(sum(shape))
    pixels = rng.integers(0, 256, shape, dtype=np.uint8)
    decoded = np.asarray(Image.open(io.BytesIO(encode_png(pixels))))
    assert decoded.shape == pixels.shape and decoded.dtype == np.uint8
    assert np.array_equal(decoded, pixels)


def test_png_of_a_render_round_trips_and_stays_small(tmp_path):
    import mcdf

    svg = sorted((Path(__file__).resolve().parent.parent / "examples" / "openmoji").glob("*.svg"))[0]
    image = mcdf.encode(mcdf.load_image(svg, input_size=128), size=64)
    pixels = mcdf.render(image, width=300, height=300, background=(255, 255, 255, 255))
    save_image(pixels, tmp_path / "r.png")
    with Image.open(tmp_path / "r.png") as png:
        assert png.format == "PNG" and png.mode == "RGBA"
        assert np.array_equal(np.asarray(png), pixels)
    pillow = io.BytesIO()
    Image.fromarray(pixels).save(pillow, format="PNG")
    assert (tmp_path / "r.png").stat().st_size <= 1.5 * len(pillow.getvalue())


def test_png_refuses_what_it_cannot_hold():
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((2, 2), np.uint16))
    with pytest.raises(ValueError, match="uint8"):
        encode_png(np.zeros((2, 2, 2), np.uint8))
    with pytest.raises(ValueError, match="holds nothing"):
        encode_png(np.zeros((0, 3, 4), np.uint8))


def test_other_formats_still_go_through_pillow(tmp_path):
    pixels = np.full((4, 4, 4), 200, np.uint8)
    save_image(pixels, tmp_path / "r.webp")
    with Image.open(tmp_path / "r.webp") as webp:
        assert webp.format == "WEBP" and np.array_equal(np.asarray(webp.convert("RGBA")), pixels)
