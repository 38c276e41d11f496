"""Fast kernels give the same results as the slow, obvious ones they replace."""

import cv2
import numpy as np
import pytest

from mcdf import testing
from mcdf.plugins.outline import zhang_suen_thinning


def opencv_thinning(mask: np.ndarray) -> np.ndarray:
    return cv2.ximgproc.thinning(mask.view(np.uint8) * 255, thinningType=cv2.ximgproc.THINNING_ZHANGSUEN) > 0


def random_masks(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for i in range(count):
        h, w = (int(v) for v in rng.integers(1, 80, 2))
        mask = rng.random((h, w)) < rng.uniform(0.2, 0.95)
        if i % 2:  # blobs: thick shapes take many sub-iterations
            mask = cv2.dilate(mask.view(np.uint8), np.ones((3, 3), np.uint8), iterations=int(rng.integers(1, 4)))
            mask = mask.view(bool)
        yield mask


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_zhang_suen_thinning_is_opencvs(seed):
    for mask in random_masks(seed, 120):
        assert np.array_equal(zhang_suen_thinning(mask), opencv_thinning(mask))


def test_zhang_suen_thinning_of_drawn_lines_and_blobs_is_opencvs():
    shapes = [testing.line((10, 20), (240, 200), 9, testing.BLACK), testing.line((30, 230), (220, 15), 3, testing.BLACK),
              testing.line((5, 128), (250, 128), 14, testing.BLACK)]
    rgba = testing.draw((256, 256), shapes, background=testing.WHITE)
    mask = rgba[..., 0] < 128
    mask[100:160, 0:60] = True  # a blob touching the image border
    for m in (mask, ~mask, np.ones((40, 50), bool), np.zeros((40, 50), bool)):
        assert np.array_equal(zhang_suen_thinning(m), opencv_thinning(m))


def reference_skeleton(mask: np.ndarray) -> np.ndarray:
    """The skeleton as first written: OpenCV's thinning, the medial-axis test on whole arrays."""
    from mcdf.distance import nearest_source

    if not mask.any():
        return np.zeros_like(mask)
    thin = opencv_thinning(mask)
    if mask.all():
        return thin
    h, w = mask.shape
    fy, fx = np.divmod(nearest_source(~mask), w)
    yy, xx = np.mgrid[0:h, 0:w]
    vy, vx = (fy - yy).astype(np.float32), (fx - xx).astype(np.float32)
    medial = np.zeros_like(mask)
    for dy, dx in ((0, 1), (1, 0)):
        a = (slice(0, h - dy), slice(0, w - dx))
        b = (slice(dy, h), slice(dx, w))
        far = mask[a] & mask[b] & (vy[a] * vy[b] + vx[a] * vx[b] < 0)
        medial[a] |= far
        medial[b] |= far
    return thin | (medial & ~cv2.dilate(thin.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool))


def test_skeleton_is_the_whole_array_one():
    from mcdf.plugins.outline import zhang_suen_skeleton

    for mask in random_masks(4, 80):
        assert np.array_equal(zhang_suen_skeleton(mask), reference_skeleton(mask))


def test_colour_frequencies_are_np_uniques():
    from mcdf.plugins.flatten import _by_frequency

    rng = np.random.default_rng(5)
    signed = [k.astype(np.int32) for k in (rng.integers(-1, 6, 5000) * 7919, rng.integers(-1, 1 << 24, 5000),
                                           rng.choice(rng.integers(-1, 1 << 24, 300), 9000), np.array([3]),
                                           np.array([-1, -1, 65521 * 3 - 1, 5]))]
    runs = [k.astype(np.uint32) for k in (np.repeat(rng.integers(0, 1 << 24, 60), rng.integers(1, 500, 60)),  # long runs
                                          np.repeat(rng.integers(0, 5, 300), rng.integers(1, 9, 300)),  # short, few keys
                                          np.repeat(rng.integers(0, 1 << 31, 5000), 6),  # more keys than the hash takes
                                          np.array([7, 7, 7, 7, 7]))]
    for keys in signed + runs:
        unique, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
        order = np.lexsort((unique, -counts))
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        for a, b in zip(_by_frequency(keys), (unique[order], counts[order], rank[inverse.ravel()])):
            assert a.dtype == b.dtype and np.array_equal(a, b)


def test_limited_signed_distance_gives_the_same_saturated_field():
    from mcdf.plugins.flatten import flatten_colours

    shapes = [testing.disc(60, 60, 30, (200, 40, 40, 255)), testing.disc(150, 90, 45, (40, 160, 40, 255)),
              testing.line((10, 180), (230, 200), 7, testing.BLACK)]
    flat = flatten_colours(testing.draw((240, 240), shapes, background=testing.WHITE))
    for label in range(len(flat.palette)):
        mask = flat.labels == label
        if mask.any() and not mask.all():
            for spread in (2.0, 8.0):
                full = np.clip(0.5 + flat.signed_distance(mask) / (2 * spread), 0, 1)
                limited = np.clip(0.5 + flat.signed_distance(mask, limit=spread) / (2 * spread), 0, 1)
                assert np.array_equal(full, limited)


@pytest.mark.parametrize("kind", ["u64", "f32"])
def test_first_two_is_the_tournament(kind):
    """The integer-key selection of the two largest numerators is the comparison tournament, ties included."""
    from mcdf.plugins.render_cpu import _first_two, _packed, top_two

    rng = np.random.default_rng(6)
    # few distinct values: many ties, which go to the lower slot
    values = rng.integers(0, 4, (4, 37, 41))
    values[1, :5] = 3
    numerators = values.astype(np.uint64) if kind == "u64" else (values / 4).astype(np.float32)
    indices = rng.integers(0, 256, (4, 37, 41)).astype(np.uint8)
    slots = np.arange(4, dtype=np.uint8)[:, None, None] + 0 * indices
    (f1, i1, id1), (f2, i2, id2) = top_two(numerators.astype(np.float64), indices, slots)
    gap, j1, j2, first_lower, unit = _first_two(numerators.copy(), _packed(indices))
    assert np.array_equal(gap.astype(np.float64), f1 - f2)  # in the numerators' own scale
    assert float(unit) == (1.0 if kind == "u64" else 2.0**-24)  # one numerator unit in that scale
    assert np.array_equal(i1, j1) and np.array_equal(i2, j2) and np.array_equal(id1 < id2, first_lower)


@pytest.mark.parametrize("shape", [(1, 1), (3, 5), (33, 7), (64, 10), (65, 9)])
def test_planar_straight_conversion_is_to_straight_rgba8(shape):
    from mcdf.plugins.render_cpu import _straight_rgba8_planar, to_straight_rgba8

    rng = np.random.default_rng(7)
    colour = rng.random((*shape, 4)).astype(np.float32)
    colour[..., 3] = np.where(rng.random(shape) < 0.2, 0, colour[..., 3])
    colour[..., :3] *= colour[..., 3:4]
    for image in (colour, np.concatenate([colour[..., :3], np.ones((*shape, 1), np.float32)], axis=2)):
        planar = np.moveaxis(image, -1, 0).copy()  # the conversion overwrites it
        assert np.array_equal(_straight_rgba8_planar(planar), to_straight_rgba8(image))
