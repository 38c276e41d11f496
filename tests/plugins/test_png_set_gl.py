"""Exported PNG sets drawn by the shipped GLSL shader, loaded as an engine would load them.

The test plays the engine: it reads ``mcdf.json``, loads every PNG it lists with an ordinary
image loader, binds each to the sampler the sidecar names, compiles the shader with the
sidecar's ``layout_code`` as ``MCDF_LAYOUT`` and sets the uniforms from the sidecar. No mcdf
decoding code runs. The render must be the image the ``.mcdf`` file gives.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf import layouts, testing
from mcdf.formats import sidecar
from mcdf.model import RenderParameters
from mcdf.plugins import render_gl
from mcdf.plugins.render_cpu import render_cpu

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "openmoji"
CORNER_ART = Path(__file__).resolve().parents[2] / "benchmarks" / "data" / "corners"


def with_two_outline_colours(image):
    lut = np.vstack([image.lut, [(150, 75, 20, 255), (0, 0, 0, 255)]]).astype(np.uint8)
    indices = np.full((image.height, image.width), len(lut) - 1, np.uint8)
    indices[: image.height // 2] = len(lut) - 2
    return dataclasses.replace(image, lut=lut, outline_indices=indices)


@pytest.fixture(scope="module")
def files():
    smiley = mcdf.encode(testing.smiley(128), size=64)
    return {
        "1F604": mcdf.encode(mcdf.load_image(EXAMPLES / "1F604.svg", input_size=256), size=128),
        "smiley-brown-and-black": with_two_outline_colours(smiley),
        "no-outline": mcdf.encode(testing.smiley(128), size=64, outline_metric="none"),
        "u16": mcdf.encode(testing.smiley(128), size=64, bits=16),
        "corners": mcdf.encode_file(CORNER_ART / "star-on-square.svg", size=64, corners="polygon"),
    }


def load_png(path: Path, texture_format: str) -> np.ndarray:
    """An engine's PNG loader: the samples as they are, (H, W, C)."""
    if texture_format.endswith("16"):
        decoded = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        channels = len(texture_format) - 2
        order = {1: [0], 2: [0, 3], 4: [2, 1, 0, 3]}[channels]  # OpenCV: grey, BGRA (grey + alpha as BGRA)
        return np.ascontiguousarray(decoded.reshape(*decoded.shape[:2], -1)[..., order])
    with Image.open(path) as png:
        pixels = np.asarray(png)
    return pixels.reshape(*pixels.shape[:2], -1)


def load_as_engine(folder: Path) -> layouts.TextureSet:
    sidecar = json.loads((folder / "mcdf.json").read_text())
    layout = {code: name for name, code in layouts.LAYOUT_CODES.items()}[sidecar["layout_code"]]
    textures = {t["sampler"]: load_png(folder / t["file"], t["format"]) for t in sidecar["textures"]}
    uniforms = sidecar["uniforms"]
    params = RenderParameters(**{**sidecar["params"], "outline_colour": tuple(sidecar["params"]["outline_colour"])})
    assert uniforms["mcdf_cutoff"] == pytest.approx(params.cutoff)
    return layouts.TextureSet(layout, textures, params, sidecar["lut_size"],
                              outline_from_lut=uniforms["mcdf_outline_from_lut"],
                              corners_in_outline=uniforms.get("mcdf_corners_in_outline", False))


CASES = [(name, layout) for name in ("1F604", "smiley-brown-and-black", "no-outline") for layout in layouts.LAYOUTS]
CASES.append(("u16", "separate"))
CASES += [("corners", layout) for layout in layouts.LAYOUTS]  # mcdf_corners, bound as the sidecar names it


@pytest.mark.parametrize("name, layout", CASES)
def test_the_shipped_shader_draws_an_exported_png_set_as_the_file(gl, files, tmp_path, name, layout):
    image = files[name]
    folder = tmp_path / "set"
    mcdf.export_image(image, folder, format="png-set", layout=layout)
    textures = load_as_engine(folder)
    for view in (dict(width=512, height=512), dict(width=300, height=170, cutoff=0.6, background=(255, 255, 255, 255)),
                 dict(width=64, height=64)):
        from_pngs = render_gl.render_texture_set(textures, **view)
        gl_layout = layout  # paper: the corners in mcdf_outline B, A (no oIDX)
        np.testing.assert_array_equal(from_pngs, render_gl.render_gl(image, layout=gl_layout, **view),
                                      err_msg=f"{name} {layout}")
        cpu = render_cpu(image, **view)
        difference = np.abs(from_pngs.astype(int) - cpu.astype(int)).max(axis=-1)
        assert (difference <= 1).mean() > 0.999 and difference.max() <= 8, (name, layout, view)


@pytest.mark.parametrize("name", ["smiley-brown-and-black", "corners"])
def test_engine_loaded_textures_are_the_layout_exactly(files, tmp_path, name):
    image = files[name]
    for layout in layouts.LAYOUTS:
        folder = tmp_path / layout
        mcdf.export_image(image, folder, format="png-set", layout=layout)
        loaded = load_as_engine(folder).textures
        packed = sidecar.pack(image, layout).textures
        assert loaded.keys() == packed.keys()
        for sampler, texture in packed.items():
            np.testing.assert_array_equal(loaded[sampler], texture, err_msg=f"{layout} {sampler}")
