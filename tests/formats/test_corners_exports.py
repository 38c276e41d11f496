"""Corner channels (``cRNR``, spec/mcdf-v1.md#chunk-crnr) in the texture exports (spec/exports.md#corners).

Every format carries K1, K2 of a file that has them, in every layout: ``mcdf_corners`` (RG8,
linear; a grey + alpha PNG, a ``VK_FORMAT_R8G8_UNORM`` KTX2) last among a folder's textures,
``corners.R`` / ``corners.G`` FLOAT channels in OpenEXR; such an export has ``format_version`` 2
and the uniform ``mcdf_has_corners``, and an export of a file without corners is what it was.
The round trips themselves (every image, format and layout) are in the formats' own tests,
which include the corner images of ``conftest.py``.
"""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import OpenEXR
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf.cli import cli
from mcdf.errors import McdfFormatError
from mcdf.formats import ktx2, openexr, png_set, sidecar
from mcdf.formats.mcdf_container import encode_bytes


@pytest.fixture
def corners(export_images) -> mcdf.McdfImage:
    return export_images["corners-u8"]


def _with_outline_indices(image: mcdf.McdfImage) -> mcdf.McdfImage:
    """A copy with an oIDX channel (stripes of CLUT indices)."""
    h, w = image.height, image.width
    stripes = (np.arange(w)[None, :] // 3 + np.arange(h)[:, None] // 5) % len(image.lut)
    return dataclasses.replace(image, outline_indices=stripes.astype(np.uint8), info=dict(image.info))


def read_back(path) -> mcdf.McdfImage:
    return mcdf.import_image(path)


@pytest.mark.parametrize("layout", ("separate", "packed"))
def test_png_set_holds_k1_in_grey_and_k2_in_alpha_last_in_every_layout(corners, layout, tmp_path):
    """(The paper layout of a file without oIDX holds them in mcdf_outline: test_stroke_corners.py.)"""
    png_set.write_png_set(corners, tmp_path / "s", layout=layout)
    meta = json.loads((tmp_path / "s" / "mcdf.json").read_text())
    # format_version 3: the file's outline metric is 5, so its corner channels hold outline corners
    assert meta["format_version"] == 3 and meta["uniforms"]["mcdf_has_corners"] is True
    entry = meta["textures"][-1]
    assert entry == {"sampler": "mcdf_corners", "file": "mcdf_corners.png", "format": "RG8", "filter": "linear",
                     "width": corners.width, "height": corners.height, "channels": ["K1", "K2"]}
    png = Image.open(tmp_path / "s" / "mcdf_corners.png")
    assert png.mode == "LA"  # colour type 4, 8 bits
    assert np.array_equal(np.moveaxis(np.asarray(png), -1, 0), corners.corners)
    assert encode_bytes(read_back(tmp_path / "s")) == encode_bytes(corners)


def test_png_set_default_layout_is_packed_with_corners_and_separate_when_packed_cannot_hold_it(export_images,
                                                                                               tmp_path):
    png_set.write_png_set(export_images["corners-u8"], tmp_path / "a")
    assert json.loads((tmp_path / "a" / "mcdf.json").read_text())["layout"] == "packed"
    wide = export_images["corners-u16-indices"]  # 16-bit: neither packed nor paper holds it
    png_set.write_png_set(wide, tmp_path / "b")
    meta = json.loads((tmp_path / "b" / "mcdf.json").read_text())
    assert meta["layout"] == "separate" and [t["sampler"] for t in meta["textures"]][-1] == "mcdf_corners"
    assert encode_bytes(read_back(tmp_path / "b")) == encode_bytes(wide)
    png_set.write_png_set(export_images["relsdf-u8"], tmp_path / "c")  # no corners: as before
    meta = json.loads((tmp_path / "c" / "mcdf.json").read_text())
    assert meta["layout"] == "paper" and meta["format_version"] == 1 and "mcdf_has_corners" not in meta["uniforms"]


def test_the_exports_gpu_bytes_a_texel_with_corners(export_images):
    """spec/exports.md#corners: separate 12, packed 10, paper 12 without oIDX (in mcdf_outline B, A)
    and 14 with it (8-bit, with an outline)."""
    plain = export_images["corners-u8"]
    indexed = _with_outline_indices(plain)
    for image, want in ((plain, {"separate": 12, "packed": 10, "paper": 12}),
                        (indexed, {"separate": 12, "packed": 10, "paper": 14})):
        texels = image.width * image.height
        for layout, per_texel in want.items():
            textures = sidecar.pack(image, layout)
            lut_bytes = textures.textures["mcdf_lut"].nbytes if "mcdf_lut" in textures.textures else 0
            assert (textures.nbytes() - lut_bytes) / texels == per_texel, layout
            without = sidecar.pack(dataclasses.replace(image, corners=None), layout)
            assert textures.nbytes() - without.nbytes() == (per_texel - 12 if layout == "paper" else 2) * texels


def test_ktx2_corners_are_rg8_unorm_and_describe_themselves(corners, tmp_path):
    ktx2.write_ktx2(corners, tmp_path / "k")
    texture = ktx2.read_ktx2_texture(tmp_path / "k" / "mcdf_corners.ktx2")
    assert texture.vk_format == ktx2.VK_FORMAT_R8G8_UNORM
    assert texture.metadata["mcdf.sampler"] == b"mcdf_corners\0"
    assert texture.metadata["mcdf.sampling"] == b"linear\0"
    assert json.loads(texture.metadata["mcdf.channels"][:-1]) == ["K1", "K2"]
    assert np.array_equal(np.moveaxis(texture.pixels, -1, 0), corners.corners)
    assert encode_bytes(read_back(tmp_path / "k")) == encode_bytes(corners)


def test_exr_corner_channels_are_float_k_over_255(corners, tmp_path):
    path = tmp_path / "c.exr"
    openexr.write_exr(corners, path)
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        header = dict(exr.header())
        pixels = {name: c.pixels.copy() for name, c in exr.channels().items()}
    for k, name in enumerate(("corners.R", "corners.G")):
        assert pixels[name].dtype == np.float32
        assert np.array_equal(pixels[name], (corners.corners[k] / 255).astype(np.float32))
    assert json.loads(header["mcdf"])["format_version"] == 3  # outline metric 5: outline corners
    assert encode_bytes(read_back(path)) == encode_bytes(corners)
    openexr.write_exr(dataclasses.replace(corners, corners=None), tmp_path / "n.exr")
    with OpenEXR.File(str(tmp_path / "n.exr"), header_only=True) as exr:
        assert json.loads(exr.header()["mcdf"])["format_version"] == 1
        assert not any(c.name.startswith("corners.") for c in exr.header()["channels"])


def test_an_export_read_back_renders_its_corners(corners, tmp_path):
    """The file's corners survive: the export draws as the file, and not as the file without corners."""
    mcdf.export_image(corners, tmp_path / "s", format="png-set", layout="separate")
    again = read_back(tmp_path / "s")
    size = 8 * corners.width
    want = mcdf.render(corners, width=size)
    assert np.array_equal(mcdf.render(again, width=size), want)
    rounded = mcdf.render(dataclasses.replace(corners, corners=None), width=size)
    assert np.abs(rounded.astype(int) - want).max() > 64  # the corners show


# --------------------------------------------------------------------------- malformed exports


def edit(folder, change):
    path = folder / "mcdf.json"
    meta = json.loads(path.read_text())
    change(meta)
    path.write_text(json.dumps(meta))
    return path


def rejects(folder, match: str) -> None:
    with pytest.raises(McdfFormatError) as err:
        png_set.read_png_set(folder)
    message = str(err.value)
    assert message.startswith(f"{folder}") and "\n" not in message, message
    assert re.search(match, message), message


CASES = {
    "version 1": (lambda m: m.update(format_version=1), "mcdf_corners needs format_version 2"),
    "no uniform": (lambda m: m["uniforms"].pop("mcdf_has_corners"), "misses key 'mcdf_has_corners'"),
    "uniform false": (lambda m: m["uniforms"].update(mcdf_has_corners=False), "uniforms.mcdf_has_corners"),
    "wrong format": (lambda m: m["textures"][-1].update(format="RGBA8"), "format must be RG8"),
    "wrong filter": (lambda m: m["textures"][-1].update(filter="nearest"), "filter must be 'linear'"),
    "wrong channels": (lambda m: m["textures"][-1].update(channels=["P1", "P2"]), r"channels must be \['K1', 'K2'\]"),
    "not last": (lambda m: m["textures"].insert(0, m["textures"].pop()), "textures must be"),
}


@pytest.mark.parametrize("case", CASES)
def test_bad_corner_entries_are_one_line_errors(corners, case, tmp_path):
    png_set.write_png_set(corners, tmp_path / "s", layout="separate")
    change, match = CASES[case]
    edit(tmp_path / "s", change)
    rejects(tmp_path / "s", match)


def test_a_uniform_without_the_texture_and_a_wrong_sized_texture(export_images, corners, tmp_path):
    png_set.write_png_set(export_images["relsdf-u8"], tmp_path / "a", layout="separate")
    edit(tmp_path / "a", lambda m: m["uniforms"].update(mcdf_has_corners=True))
    rejects(tmp_path / "a", "unknown key 'mcdf_has_corners'")
    png_set.write_png_set(corners, tmp_path / "b", layout="packed")
    Image.fromarray(np.zeros((3, 5, 2), np.uint8), "LA").save(tmp_path / "b" / "mcdf_corners.png")
    rejects(tmp_path / "b", "PNG is 5x3")
    (tmp_path / "b" / "mcdf_corners.png").unlink()
    rejects(tmp_path / "b", "mcdf_corners.png: no such file")


def test_exr_with_one_corner_channel_or_version_1_is_refused(corners, tmp_path):
    path = tmp_path / "c.exr"
    openexr.write_exr(corners, path)
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        header = dict(exr.header())
        channels = {name: c.pixels.copy() for name, c in exr.channels().items()}
    keep = {k: header[k] for k in ("compression", "type", "mcdf")}
    one = {k: v for k, v in channels.items() if k != "corners.G"}
    with OpenEXR.File(keep, one) as exr:
        exr.write(str(tmp_path / "one.exr"))
    with pytest.raises(McdfFormatError, match="missing channel corners.G"):
        openexr.read_exr(tmp_path / "one.exr")
    meta = json.loads(keep["mcdf"])
    meta["format_version"] = 1
    with OpenEXR.File({**keep, "mcdf": json.dumps(meta)}, channels) as exr:
        exr.write(str(tmp_path / "v1.exr"))
    with pytest.raises(McdfFormatError, match="corner channels need format_version 2"):
        openexr.read_exr(tmp_path / "v1.exr")


def test_mcdf_export_says_the_layout_it_chose_and_import_gives_the_file_back(corners, tmp_path):
    mcdf.write_mcdf(corners, tmp_path / "c.mcdf")
    runner = CliRunner()
    result = runner.invoke(cli, ["export", str(tmp_path / "c.mcdf"), "--format", "png-set", "-o", str(tmp_path / "x")])
    assert result.exit_code == 0, result.output
    assert "layout packed, corner channels" in result.output
    for fmt, target in (("ktx2", tmp_path / "k"), ("exr", tmp_path / "c.exr")):
        assert runner.invoke(cli, ["export", str(tmp_path / "c.mcdf"), "--format", fmt, "-o", str(target)]).exit_code == 0
    for i, target in enumerate((tmp_path / "x", tmp_path / "k", tmp_path / "c.exr")):
        result = runner.invoke(cli, ["import", str(target), "-o", str(tmp_path / f"back{i}.mcdf")])
        assert result.exit_code == 0, result.output
        assert (tmp_path / f"back{i}.mcdf").read_bytes() == (tmp_path / "c.mcdf").read_bytes()
