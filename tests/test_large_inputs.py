"""Working resolution: large rasters are reduced (area filter, premultiplied) before encoding."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.errors import InputImageError
from mcdf.plugins.colouring import region_graph
from mcdf.plugins.sources import load_raster, reduce_rgba

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "openmoji"


def _png(path: Path, rgba: np.ndarray) -> Path:
    Image.fromarray(rgba).save(path)
    return path


def test_reduction_keeps_antialiasing_and_ignores_the_colour_of_transparent_pixels():
    rgba = np.zeros((80, 80, 4), np.uint8)
    rgba[...] = (0, 255, 0, 0)  # transparent, but green: must lend no colour to the edge
    rgba[:, :44] = (200, 20, 20, 255)  # an edge 4 px into the 8 px block of output column 5
    small = reduce_rgba(rgba, 10)
    assert small.shape == (10, 10, 4)
    assert (small[:, :5] == (200, 20, 20, 255)).all()
    assert abs(int(small[0, 5, 3]) - 128) <= 1  # half covered: the antialiasing is the coverage
    assert np.abs(small[0, 5, :3].astype(int) - (200, 20, 20)).max() <= 1  # red, no green
    assert (small[:, 6:, 3] == 0).all()


def test_a_large_raster_is_worked_at_twice_the_field_size(tmp_path):
    big = _png(tmp_path / "big.png", testing.smiley(1024))
    image = mcdf.encode_file(big, size=64)
    assert image.source_size == (128, 128)
    assert not image.info["warnings"]
    assert mcdf.load_image(big).shape == (512, 512, 4)  # load_image's default working size
    assert mcdf.load_image(big, input_size=None).shape == (1024, 1024, 4)


def test_an_explicit_input_size_applies_to_rasters(tmp_path):
    big = _png(tmp_path / "wide.png", testing.smiley(400)[:300])
    assert mcdf.encode_file(big, size=64, input_size=200).source_size == (200, 150)
    assert load_raster(big, target_size=100).shape == (75, 100, 4)


def test_an_input_size_larger_than_the_raster_is_not_ignored_silently(tmp_path):
    small = _png(tmp_path / "small.png", testing.smiley(96))
    image = mcdf.encode_file(small, size=64, input_size=512)
    assert image.source_size == (96, 96)
    assert any("input_size 512 is larger than the 96x96 input" in w for w in image.info["warnings"])


def test_the_memory_budget_counts_the_working_size_not_the_file(tmp_path):
    flat = np.zeros((4096, 4096, 4), np.uint8)
    flat[1024:3072, 1024:3072] = (250, 200, 0, 255)
    big = _png(tmp_path / "square.png", flat)
    with pytest.raises(InputImageError, match="square.png: a 4096x4096 input to encode needs"):
        load_raster(big)  # at full size it would need about 2 GiB
    assert load_raster(big, target_size=512).shape == (512, 512, 4)


def test_sampled_offsets_keep_every_pair_of_touching_and_near_regions():
    regions = np.zeros((200, 200), np.int32)
    regions[:, 100:] = 1  # touching 0
    regions[50:60, 20:30] = 2  # 10 px island inside 0, 70 px from region 1
    regions[150:160, 85:95] = 3  # 5 px from region 1
    colours = np.arange(4)
    full = region_graph(regions, colours, reach=7.9)
    sampled = region_graph(regions, colours, reach=32)
    assert {tuple(sorted(e)) for e in full.edges} <= {tuple(sorted(e)) for e in sampled.edges}
    assert sampled.has_edge(3, 1) and sampled.has_edge(0, 1) and sampled.has_edge(2, 0)
    assert not sampled.has_edge(2, 1)


def test_a_large_svg_raster_encodes_within_the_default_memory_budget(tmp_path):
    svg = EXAMPLES / "1F6D1.svg"
    png = _png(tmp_path / "stop.png", mcdf.load_image(svg, input_size=2048))
    image = mcdf.encode_file(png, size=64)
    assert image.source_size == (128, 128)


def _reference_reduction(rgba: np.ndarray, longest: int) -> np.ndarray:
    """The area filter on premultiplied colour, all at once (what reduce_rgba computed before it worked in strips)."""
    import cv2

    from mcdf.plugins.sources import reduced_shape

    size = reduced_shape(rgba.shape[1], rgba.shape[0], longest)
    alpha = np.ascontiguousarray(rgba[..., 3])
    premultiplied = cv2.multiply(rgba, cv2.merge([alpha, alpha, alpha, np.full_like(alpha, 255)]), scale=1 / 255)
    small = cv2.resize(premultiplied, size, interpolation=cv2.INTER_AREA).astype(np.float32)
    cover = small[..., 3:4]
    rgb = np.where(cover > 0, small[..., :3] * 255 / np.maximum(cover, 1), 0)
    return np.clip(np.concatenate([rgb, cover], axis=2) + 0.5, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("shape, longest", [((1024, 1024), 128), ((600, 1800), 256), ((1537, 1025), 700)])
def test_the_reduction_in_strips_and_the_direct_png_decoding_give_the_same_pixels(tmp_path, shape, longest):
    # A real drawing (edges, semi-transparent antialiasing) on a transparent background whose colour is not black.
    art = mcdf.load_image(EXAMPLES / "1F409.svg", input_size=max(shape))
    rgba = np.zeros((*shape, 4), np.uint8)
    rgba[...] = (0, 255, 0, 0)
    h, w = min(shape[0], art.shape[0]), min(shape[1], art.shape[1])
    rgba[:h, :w] = np.where(art[:h, :w, 3:] > 0, art[:h, :w], rgba[:h, :w])
    expected = _reference_reduction(rgba, longest)
    assert np.array_equal(reduce_rgba(rgba, longest), expected)
    # RGBA and opaque RGB PNGs decoded by OpenCV; a palette PNG (with transparency) by Pillow.
    assert np.array_equal(load_raster(_png(tmp_path / "rgba.png", rgba), target_size=longest), expected)
    opaque = np.dstack([rgba[..., :3], np.full(shape, 255, np.uint8)])
    Image.fromarray(rgba[..., :3]).save(tmp_path / "rgb.png")
    assert np.array_equal(load_raster(tmp_path / "rgb.png", target_size=longest), _reference_reduction(opaque, longest))
    palette = Image.fromarray(rgba).quantize(16)
    palette.save(tmp_path / "palette.png")
    paletted = np.array(Image.open(tmp_path / "palette.png").convert("RGBA"))
    assert np.array_equal(load_raster(tmp_path / "palette.png", target_size=longest),
                          _reference_reduction(paletted, longest))
