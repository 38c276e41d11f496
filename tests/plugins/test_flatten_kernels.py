"""flatten's kernels give the same results as the (n, P, 4) / whole-image formulations they replace.

Real inputs: the bundled OpenMoji rasterised at 256, as they are, over white, and as a q50 JPEG
(the lossy path's ``present`` colours); plus random cases for the corners (repeated palette
colours, ties, long runs of one key).
"""

import io
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

import mcdf

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "openmoji"


def reference_unmix(observed, nearest, palette, *, tolerance=0.06, present=None):
    """_unmix as (n, P, 4) arrays: the mixing lines from each pixel's A to every B at once."""
    a = palette[nearest]
    towards = palette[None, :, :] - a[:, None, :]
    norm2 = np.einsum("npk,npk->np", towards, towards)
    offset = observed - a
    alpha = np.clip(np.einsum("nk,npk->np", offset, towards) / np.maximum(norm2, 1e-12), 0.0, 1.0)
    residual = np.linalg.norm(offset[:, None, :] - alpha[..., None] * towards, axis=2)
    np.copyto(residual, np.linalg.norm(offset, axis=1)[:, None], where=norm2 < 1e-6)
    best = np.argmin(residual, axis=1)
    rows = np.arange(len(observed))
    if present is not None:
        near = np.where(present, residual, np.inf)
        best_near = np.argmin(near, axis=1)
        # the best near colour where it explains the pixel, or where no colour does
        best = np.where((near[rows, best_near] <= tolerance) | (residual[rows, best] > tolerance), best_near, best)
    labels = np.where(alpha[rows, best] > 0.5, best, nearest).astype(nearest.dtype)  # the labels keep A's type
    return labels, residual[rows, best] <= tolerance


def _rasters():
    for name in ("1F335", "1F3BB", "1F6D1"):
        rgba = mcdf.load_image(EXAMPLES / f"{name}.svg", input_size=256)
        a = rgba[..., 3:4].astype(np.float32) / 255
        white = np.dstack([(rgba[..., :3] * a + 255 * (1 - a) + 0.5).astype(np.uint8), np.full(rgba.shape[:2], 255, np.uint8)])
        buffer = io.BytesIO()
        Image.fromarray(white[..., :3]).save(buffer, "JPEG", quality=50)
        jpeg = np.array(Image.open(io.BytesIO(buffer.getvalue())).convert("RGBA"))
        yield from ((name, "png", rgba), (name, "white", white), (name, "jpeg", jpeg))


@pytest.fixture(scope="module")
def blend_cases():
    """(observed, nearest, palette, present) of each raster's blend pixels, as flatten_colours builds them."""
    from mcdf.distance import premultiplied
    from mcdf.plugins import flatten

    cases = []
    for name, kind, rgba in _rasters():
        spread = cv2.morphologyEx(rgba, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
        tolerance = 24 if kind == "jpeg" else 10
        is_flat = cv2.threshold(spread, tolerance, 255, cv2.THRESH_BINARY)[1].view(np.uint32)[..., 0] == 0
        key = cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA).view("<u4")[..., 0].astype(np.uint32)
        colours, counts, rank = flatten._by_frequency(key[is_flat])
        colours = flatten._palette_keys(colours)
        representatives, palette_id = flatten._merge_colours(colours, counts, 8.0, 8, 256)
        seeds = np.full(key.shape, -1, np.int32)
        seeds[is_flat] = palette_id[rank]
        blends, nearest = flatten._nearest_seeds(seeds)
        palette = premultiplied(flatten._palette_rgba(colours[representatives]))
        k = np.ones((9, 9), np.uint8)
        present = np.stack([cv2.dilate((seeds == p).view(np.uint8), k).ravel()[blends] for p in range(len(palette))],
                           axis=1).astype(bool)
        observed = premultiplied(rgba).reshape(-1, 4)[blends]
        cases.append((f"{name} {kind}", seeds, observed, nearest, palette, present))
    return cases


def test_nearest_seeds_are_nearest_sources(blend_cases):
    from mcdf.distance import nearest_source
    from mcdf.plugins.flatten import _nearest_seeds

    for name, seeds, *_ in blend_cases:
        blends, nearest = _nearest_seeds(seeds)
        assert np.array_equal(blends, np.flatnonzero(seeds < 0)), name
        assert np.array_equal(nearest, seeds.ravel()[nearest_source(seeds >= 0).ravel()[blends]]), name


@pytest.mark.parametrize("tolerance", [0.06, 0.12])
def test_unmix_is_the_whole_array_one_on_real_blends(blend_cases, tolerance):
    from mcdf.plugins.flatten import _unmix

    for name, _, observed, nearest, palette, present in blend_cases:
        for near in (None, present):
            ours = _unmix(observed, nearest, palette, tolerance=tolerance, present=near)
            reference = reference_unmix(observed, nearest, palette, tolerance=tolerance, present=near)
            for a, b in zip(ours, reference):
                assert a.dtype == b.dtype and np.array_equal(a, b), name


def test_unmix_is_the_whole_array_one_on_random_palettes():
    from mcdf.plugins.flatten import _unmix

    rng = np.random.default_rng(12)
    for n, p, chunk in ((1, 1, 1 << 16), (300, 3, 64), (5000, 20, 1 << 16), (4000, 6, 1000)):
        palette = rng.random((p, 4)).astype(np.float32)
        if p > 2:
            palette[2] = palette[0]  # a repeated colour: a zero-length line
            palette[1] = palette[0] + np.float32(1e-4)  # and one shorter than 1e-3
        nearest = rng.integers(0, p, n)
        mix = rng.random((n, 1)).astype(np.float32)
        observed = (mix * palette[nearest] + (1 - mix) * palette[rng.integers(0, p, n)]
                    + rng.normal(0, 0.03, (n, 4))).astype(np.float32)
        present = rng.random((n, p)) < 0.5
        for near in (None, present):
            for a, b in zip(_unmix(observed, nearest, palette, chunk=chunk, present=near),
                            reference_unmix(observed, nearest, palette, present=near)):
                assert a.dtype == b.dtype and np.array_equal(a, b)


def test_first_minimum_is_argmin_with_ties_and_infinities():
    from mcdf.plugins.flatten import _first_minimum

    rng = np.random.default_rng(13)
    planes = rng.integers(0, 4, (5, 2000)).astype(np.float32)  # many ties
    planes[rng.random(planes.shape) < 0.3] = np.inf
    planes[:, :10] = np.inf  # columns of nothing but infinity
    best, value = _first_minimum(planes)
    assert np.array_equal(best, np.argmin(planes, axis=0)) and np.array_equal(value, planes.min(axis=0))


def test_compression_noise_is_the_channel_maximum_one():
    from mcdf.plugins.flatten import QUIET_SPREAD, WOBBLE, compression_noise

    def reference(spread, within=None, wobble=WOBBLE):
        widest = spread.max(axis=2)
        edges = (widest > QUIET_SPREAD).view(np.uint8)
        away = cv2.dilate(edges, np.ones((5, 5), np.uint8)) == 0
        if within is not None:
            away &= cv2.dilate(edges, np.ones((2 * within + 1, 2 * within + 1), np.uint8)) > 0
        quiet = np.count_nonzero(away)
        return 100.0 * np.count_nonzero(away & (widest >= 1) & (widest <= wobble)) / quiet if quiet else 0.0

    rng = np.random.default_rng(15)
    spreads = [cv2.morphologyEx(rgba, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) for _, _, rgba in _rasters()]
    spreads.append(rng.integers(0, 40, (90, 70, 4)).astype(np.uint8))
    for spread in spreads:
        alpha = np.zeros_like(spread)
        alpha[..., 3] = spread[..., 3]
        for s in (spread, alpha):
            for args in ((), (8, QUIET_SPREAD), (None, 1), (3, 30)):
                assert compression_noise(s, *args) == reference(s, *args)
