"""Lossy sources (issue 11, item 3): compression noise is measured and the merge threshold chosen from it.

Inputs are the bundled OpenMoji, rasterised at 256 here and saved as PNG, q50 JPEG (over white)
and q60 lossy WebP.
"""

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
