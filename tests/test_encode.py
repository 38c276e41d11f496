"""The encoder end to end: determinism, round trips, parameters, and odd inputs."""

import subprocess
import sys

import numpy as np
import pytest

import mcdf
from mcdf import testing
from mcdf.formats import decode_bytes, encode_bytes

SCRIPT = """
import sys, hashlib, mcdf
from mcdf import testing
from mcdf.formats import encode_bytes
print(hashlib.sha256(encode_bytes(mcdf.encode(testing.smiley(96), size=48))).hexdigest())
"""


def test_encoding_is_byte_identical_across_processes_and_hash_seeds():
    digests = {
        subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True,
                       env={"PYTHONHASHSEED": seed, "PATH": ""}).stdout
        for seed in ("0", "1", "12345")
    }
    assert len(digests) == 1


def test_encode_write_read_render_is_identical(smiley, tmp_path):
    image = mcdf.encode(smiley, size=64)
    mcdf.write_mcdf(image, tmp_path / "a.mcdf")
    again = mcdf.read_mcdf(tmp_path / "a.mcdf")
    assert np.array_equal(mcdf.render(image, width=200), mcdf.render(again, width=200))
    assert again.params == image.params and again.source_size == (128, 128)


def test_field_sizes_follow_the_aspect_ratio():
    wide = testing.draw((200, 50), [testing.line((20, 25), (180, 25), 8, testing.BLACK)], background=testing.WHITE)
    image = mcdf.encode(wide, size=64)
    assert (image.width, image.height) == (64, 16)
    assert mcdf.render(image).shape == (50, 200, 4)  # default render size: the source's


def test_sixteen_bit_samples(smiley):
    image = mcdf.encode(smiley, size=32, bits=16)
    assert image.region_fields.dtype == np.uint16 and image.outline.dtype == np.uint16
    assert decode_bytes(encode_bytes(image)).region_fields.dtype == np.uint16


def test_fields_are_linear_distances_not_srgb():
    # a 32 px black bar on white, SDF at full resolution: values step by 1 / (2 * spread) per pixel
    rgba = np.full((64, 64, 4), 255, np.uint8)
    rgba[:, 16:48, :3] = 0
    image = mcdf.encode(rgba, size=64, outline_metric="sdf", spread=8.0, bits=16)
    row = image.outline[32].astype(np.float64) / 65535
    assert np.diff(row[10:22]) == pytest.approx(np.full(11, 1 / 16), abs=1e-4)
    assert row[15] == pytest.approx(0.5 - 0.5 / 16, abs=1e-4)  # the pixel just outside the edge


@pytest.mark.parametrize("kwargs,message", [
    ({"size": 0}, "size"),
    ({"outline_metric": "msdf"}, "outline_metric"),
    ({"bits": 12}, "bits"),
    ({"relsdf_base": 1.0}, "relsdf_base"),
    ({"cutoff": 1.5}, "cutoff"),
])
def test_bad_parameters_are_refused(smiley, kwargs, message):
    with pytest.raises(ValueError, match=message):
        mcdf.encode(smiley, **kwargs)


def test_not_an_rgba_image_is_refused():
    with pytest.raises(mcdf.InputImageError, match="uint8"):
        mcdf.encode(np.zeros((8, 8, 3), np.float32))


@pytest.mark.parametrize("name,rgba", [
    ("1x1", np.array([[[10, 200, 30, 255]]], np.uint8)),
    ("transparent", np.zeros((32, 32, 4), np.uint8)),
    ("single colour", np.full((32, 32, 4), (40, 90, 200, 255), np.uint8)),
    ("outline only", testing.draw(64, [testing.line((8, 8), (56, 56), 6, testing.BLACK)])),
])
def test_odd_inputs_encode_and_render_correctly(name, rgba):
    image = mcdf.encode(rgba, size=16)
    out = mcdf.render(image, width=rgba.shape[1], height=rgba.shape[0])
    centre = tuple(rgba[rgba.shape[0] // 2, rgba.shape[1] // 2])
    assert tuple(out[rgba.shape[0] // 2, rgba.shape[1] // 2]) == pytest.approx(centre, abs=2), name
    assert out[0, 0, 3] == rgba[0, 0, 3]


# --------------------------------------------------------------------------- outline colours (format 1.1)

def _format_version(data: bytes) -> tuple[int, int]:
    head = data.index(b"HEAD") + 4  # the HEAD chunk's body: major, minor, ...
    return data[head], data[head + 1]


def _legacy_outline(flat):
    """An outline stage written before outlines had several colours: no colour_labels."""
    from mcdf.plugins.outline import extract_outline

    found = extract_outline(flat)
    found.colour_labels = None
    return found


@pytest.mark.parametrize("metric", ["relsdf1", "sdf"])  # metric 3 and 2: format 1.0 (the default, 5, is 1.6)
def test_one_outline_colour_encodes_format_1_0_exactly_as_an_outline_stage_without_colours(smiley, metric):
    from mcdf.pluginmanager import build_registry, make_plugin_manager

    registry = build_registry(make_plugin_manager())
    registry.register_from("test-plugin")("outline", "legacy", _legacy_outline)
    image = mcdf.encode(smiley, size=48, outline_metric=metric)
    legacy = mcdf.encode(smiley, size=48, outline_metric=metric, outline="legacy", registry=registry)
    assert image.outline_indices is None and "outline_colours" not in image.info
    assert legacy.info["stages"]["outline"] == "legacy"
    legacy.info["stages"]["outline"] = "dark"  # the iNFO chunk names the stage
    data = encode_bytes(image)
    assert data == encode_bytes(legacy)
    assert _format_version(data) == (1, 0)


def test_several_outline_colours_encode_format_1_1():
    brown = (60, 35, 20, 255)  # dark enough to be an outline colour
    rgba = testing.draw(96, [
        testing.disc(48, 48, 36, testing.YELLOW), testing.disc(48, 48, 36, testing.BLACK, thickness=5),
        testing.line((30, 60), (66, 60), 4, brown),
    ])
    image = mcdf.encode(rgba, size=48, outline_metric="relsdf1")  # metric 3: oIDX alone makes it 1.1
    assert image.info["outline_colours"] == 2 and image.params.outline_colour == testing.BLACK
    data = encode_bytes(image)
    assert _format_version(data) == (1, 1)
    assert _format_version(encode_bytes(mcdf.encode(rgba, size=48))) == (1, 6)  # the default, RelSDF 3
    again = decode_bytes(data)
    assert np.array_equal(again.outline_indices, image.outline_indices) and np.array_equal(again.lut, image.lut)


def test_an_image_that_is_all_dark():
    rgba = np.zeros((32, 32, 4), np.uint8)
    rgba[..., 3] = 255
    image = mcdf.encode(rgba, size=16)  # all outline: the colour layer is transparent background
    assert image.params.outline_colour == testing.BLACK
    assert tuple(mcdf.render(image, width=32, background=testing.WHITE)[16, 16, :3]) == pytest.approx((0, 0, 0), abs=2)
    rgba[:, 16:, :3] = (60, 35, 20)  # black left half, dark brown right half: two areas, not lines
    image = mcdf.encode(rgba, size=16)
    assert "outline_colours" not in image.info  # one of them is a region (plugins.outline.thick_colours)
    out = mcdf.render(image, width=32, background=testing.WHITE)
    assert tuple(out[16, 4, :3]) == pytest.approx((0, 0, 0), abs=2)
    assert tuple(out[16, 28, :3]) == pytest.approx((60, 35, 20), abs=2)
