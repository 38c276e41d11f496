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
