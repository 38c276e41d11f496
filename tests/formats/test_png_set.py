"""The ``png-set`` export (``formats/png_set.py``, ``spec/exports.md#png-set``) and its sidecar.

Round trips are checked on the bytes of the ``.mcdf`` the image makes; every malformed folder
must raise McdfFormatError naming the file at fault; writing is atomic.
"""

from __future__ import annotations

import io
import json
import re
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf import layouts
from mcdf.errors import McdfError, McdfFormatError
from mcdf.formats import png_set, sidecar
from mcdf.formats.mcdf_container import encode_bytes
from mcdf.formats.png_set import read_png_set, write_png_set


@pytest.mark.parametrize("layout", layouts.LAYOUTS)
def test_every_image_round_trips_exactly_in_every_layout_that_holds_it(export_images, image_name, layout, tmp_path):
    image = export_images[image_name]
    target = tmp_path / "sprite"
    reason = layouts.unsupported_reason(image, layout)
    if reason:  # 16-bit samples in paper / packed: the one-line reason, and nothing written
        with pytest.raises(McdfError, match=re.escape(reason)):
            write_png_set(image, target, layout=layout)
        assert list(tmp_path.iterdir()) == []
        return
    write_png_set(image, target, layout=layout)
    in_outline = layout == "paper" and image.corners is not None and image.outline_indices is None
    specs = sidecar.export_specs(layout, has_outline=image.outline is not None, has_corners=image.corners is not None,
                                 corners_in_outline=in_outline)
    assert sorted(p.name for p in target.iterdir()) == sorted(["mcdf.json", *(s.name + ".png" for s in specs)])
    assert ("mcdf_corners.png" in {p.name for p in target.iterdir()}) == (image.corners is not None and not in_outline)
    assert png_set.accept(target)
    again = read_png_set(target)
    assert encode_bytes(again) == encode_bytes(image)
    assert again.info == image.info and again.source_size == image.source_size
    # and through the registry, as mcdf export / import do
    mcdf.export_image(image, tmp_path / "again", format="png-set", layout=layout)
    assert encode_bytes(mcdf.import_image(tmp_path / "again")) == encode_bytes(image)


def test_default_layout_is_the_papers_three_rgba8_textures(export_images, tmp_path):
    image = export_images["outline-indices-u8"]
    write_png_set(image, tmp_path / "s")
    meta = json.loads((tmp_path / "s" / "mcdf.json").read_text())
    assert meta["layout"] == "paper" and meta["layout_code"] == 1
    assert [t["file"] for t in meta["textures"]] == ["mcdf_outline.png", "mcdf_fields.png", "mcdf_indices.png"]
    outline = np.array(Image.open(tmp_path / "s" / "mcdf_outline.png"))
    assert Image.open(tmp_path / "s" / "mcdf_outline.png").mode == "RGBA"
    assert np.array_equal(outline[..., 0], image.outline)
    assert np.array_equal(outline[..., 2], image.outline_indices)
    assert (outline[..., 3] == 255).all()
    quarter = image.width * image.height // 4
    lut_channel = outline[..., 1].reshape(-1)
    for k in range(4):
        assert np.array_equal(lut_channel[k * quarter : k * quarter + len(image.lut)], image.lut[:, k])
    fields = np.array(Image.open(tmp_path / "s" / "mcdf_fields.png"))
    assert np.array_equal(np.moveaxis(fields, -1, 0), image.region_fields)
    indices = np.array(Image.open(tmp_path / "s" / "mcdf_indices.png"))
    assert np.array_equal(np.moveaxis(indices, -1, 0), image.region_indices)


def test_sidecar_says_what_each_texture_holds_and_the_shader_uniforms(export_images, tmp_path):
    image = export_images["relsdf-u8"]
    write_png_set(image, tmp_path / "s", layout="separate")
    meta = json.loads((tmp_path / "s" / "mcdf.json").read_text())
    assert set(meta) == {"format", "format_version", "writer", "layout", "layout_code", "width", "height",
                         "colour_space", "textures", "uniforms", "params", "lut_size", "source_size", "info"}
    assert meta["format"] == "png-set" and meta["format_version"] == 1 and meta["writer"] == f"mcdf {mcdf.__version__}"
    assert meta["colour_space"] == "linear data, never sRGB, no mipmaps, no compression"
    assert (meta["width"], meta["height"], meta["lut_size"]) == (image.width, image.height, len(image.lut))
    assert meta["source_size"] == list(image.source_size) and meta["info"] == image.info
    assert meta["params"] == image.params.to_dict()
    by_name = {t["sampler"]: t for t in meta["textures"]}
    assert by_name["mcdf_fields"] == {"sampler": "mcdf_fields", "file": "mcdf_fields.png", "format": "RGBA8",
                                      "filter": "linear", "width": image.width, "height": image.height,
                                      "channels": ["F1", "F2", "F3", "F4"]}
    assert by_name["mcdf_outline"]["format"] == "RG8"
    assert by_name["mcdf_outline"]["channels"] == ["outline", "outline index"]
    assert by_name["mcdf_indices"]["filter"] == "nearest"
    assert (by_name["mcdf_lut"]["width"], by_name["mcdf_lut"]["height"]) == (len(image.lut), 1)
    p = image.params
    assert meta["uniforms"] == {
        "mcdf_cutoff": p.cutoff, "mcdf_has_outline": True, "mcdf_outline_from_lut": False,
        "mcdf_outline_colour": [c / 255 for c in p.outline_colour], "mcdf_region_spread": p.region_spread,
        "mcdf_outline_spread": p.outline_spread, "mcdf_relsdf": [p.relsdf_base, p.relsdf_rate],
        **({"mcdf_relsdf3_range": 5.0} if p.outline_metric == "relsdf3" else {})}  # the default metric 5's R
    assert p.outline_metric == "relsdf3"


def test_16_bit_textures_are_16_bit_pngs_with_grey_alpha_for_two_channels(export_images, tmp_path):
    image = export_images["outline-indices-u16"]
    write_png_set(image, tmp_path / "s", layout="separate")
    colour_types = {}
    for name in ("mcdf_fields", "mcdf_outline", "mcdf_indices", "mcdf_lut"):
        data = (tmp_path / "s" / f"{name}.png").read_bytes()
        width, height, depth, colour_type = struct.unpack(">IIBB", data[16:26])
        colour_types[name] = (depth, colour_type)
    assert colour_types == {"mcdf_fields": (16, 6), "mcdf_outline": (16, 4), "mcdf_indices": (8, 6),
                            "mcdf_lut": (8, 6)}
    # any PNG decoder gets the samples: OpenCV (BGRA order; grey + alpha comes back as BGRA)
    fields = cv2.imread(str(tmp_path / "s" / "mcdf_fields.png"), cv2.IMREAD_UNCHANGED)
    assert fields.dtype == np.uint16 and np.array_equal(np.moveaxis(fields[..., [2, 1, 0, 3]], -1, 0),
                                                        image.region_fields)
    outline = cv2.imread(str(tmp_path / "s" / "mcdf_outline.png"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(outline[..., 0], image.outline)
    assert np.array_equal(outline[..., 3], image.outline_indices.astype(np.uint16) * 257)


def test_png16_encoder_matches_what_libpng_decodes():
    rng = np.random.default_rng(3)
    for channels in (1, 2, 3, 4):
        texture = rng.integers(0, 65536, (5, 7, channels)).astype(np.uint16)
        decoded = cv2.imdecode(np.frombuffer(png_set.png16_bytes(texture), np.uint8), cv2.IMREAD_UNCHANGED)
        decoded = decoded.reshape(5, 7, -1)
        order = {1: [0], 2: [0, 3], 3: [2, 1, 0], 4: [2, 1, 0, 3]}[channels]
        assert np.array_equal(decoded[..., order], texture)


def test_layouts_an_image_does_not_fit_fail_with_the_layouts_reason(export_images, tmp_path):
    image = export_images["relsdf-u8"]
    many = dict(vars(image))
    lut = np.vstack([image.lut, np.full((20, 4), 7, np.uint8)])
    indices = image.region_indices.copy()
    indices[0, 0, 0] = len(lut) - 1  # a region index of 16 or more: no 4-bit nibble holds it
    wide = mcdf.McdfImage(**{**many, "lut": lut, "region_indices": indices})
    with pytest.raises(McdfError) as err:
        write_png_set(wide, tmp_path / "p", layout="packed")
    assert str(err.value) == layouts.unsupported_reason(wide, "packed")
    with pytest.raises(McdfError, match="unknown texture layout 'tiled'"):
        write_png_set(image, tmp_path / "p", layout="tiled")
    with pytest.raises(McdfError, match="writes layout separate, paper, packed, not 'tiled'"):
        mcdf.export_image(image, tmp_path / "p", format="png-set", layout="tiled")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- malformed folders


@pytest.fixture
def good_set(export_images, tmp_path) -> Path:
    target = tmp_path / "sprite"
    write_png_set(export_images["outline-indices-u8"], target, layout="separate")
    return target


def edit_sidecar(folder: Path, change) -> Path:
    path = folder / "mcdf.json"
    meta = json.loads(path.read_text())
    change(meta)
    path.write_text(json.dumps(meta))
    return path


def rejects(folder: Path, *, names: Path, match: str) -> None:
    with pytest.raises(McdfFormatError) as err:
        read_png_set(folder)
    message = str(err.value)
    assert message.startswith(f"{names}: "), message
    assert re.search(match, message), message
    assert "\n" not in message


SIDECAR_CASES = {
    "extra key": (lambda m: m.update(comment="hi"), "unknown key 'comment'"),
    "missing key": (lambda m: m.pop("lut_size"), "misses key 'lut_size'"),
    "wrong type": (lambda m: m.update(width="64"), "width must be an integer"),
    "bool for int": (lambda m: m.update(lut_size=True), "lut_size must be an integer"),
    "other format": (lambda m: m.update(format="ktx2"), "format must be 'png-set'"),
    "newer version": (lambda m: m.update(format_version=4), "format_version 4 is newer"),
    "unknown layout": (lambda m: m.update(layout="tiled"), "layout must be one of"),
    "wrong layout code": (lambda m: m.update(layout_code=2), "layout_code must be 0"),
    "colour space": (lambda m: m.update(colour_space="sRGB"), "colour_space must be"),
    "huge": (lambda m: m.update(width=20000), "width must be an integer in 1..16384"),
    "too many texels": (lambda m: m.update(width=16384, height=16384), "exceeds the limit of 33554432 texels"),
    "texture order": (lambda m: m["textures"].reverse(), "textures must be mcdf_fields, mcdf_outline"),
    "texture missing": (lambda m: m["textures"].pop(), "textures must be"),
    "texture file": (lambda m: m["textures"][0].update(file="../x.png"), "file must be 'mcdf_fields.png'"),
    "texture format": (lambda m: m["textures"][2].update(format="RGBA16"), "format must be RGBA8"),
    "texture filter": (lambda m: m["textures"][2].update(filter="linear"), "filter must be 'nearest'"),
    "texture channels": (lambda m: m["textures"][0].update(channels=["R", "G", "B", "A"]), "channels must be"),
    "texture size": (lambda m: m["textures"][3].update(width=999), "size must be"),
    "texture extra key": (lambda m: m["textures"][1].update(srgb=False), "unknown key 'srgb'"),
    "uniform mismatch": (lambda m: m["uniforms"].update(mcdf_cutoff=0.9), "uniforms.mcdf_cutoff is 0.9"),
    "uniform type": (lambda m: m["uniforms"].update(mcdf_has_outline=1), "uniforms.mcdf_has_outline"),
    "bad params": (lambda m: m["params"].update(cutoff=2.0), "invalid params: cutoff must lie in"),
    "params metric": (lambda m: m["params"].update(outline_metric="msdf"), "params.outline_metric must be"),
    "params colour": (lambda m: m["params"].update(outline_colour=[0, 0, 0]), "params.outline_colour"),
    "source size": (lambda m: m.update(source_size=[-1, 3]), "source_size must be an integer"),
    "info type": (lambda m: m.update(info=[1]), "info must be a JSON object"),
}


@pytest.mark.parametrize("case", SIDECAR_CASES)
def test_bad_sidecars_are_one_line_errors_naming_mcdf_json(good_set, case):
    change, match = SIDECAR_CASES[case]
    path = edit_sidecar(good_set, change)
    rejects(good_set, names=path, match=match)


@pytest.mark.parametrize("text", [b"", b"{", b'{"format": NaN}', b"\xff\xfe", b"[1, 2]", b'{"a": 1e999}'])
def test_sidecars_that_are_not_json_objects(good_set, text):
    (good_set / "mcdf.json").write_bytes(text)
    rejects(good_set, names=good_set / "mcdf.json", match="not UTF-8 JSON|must be a JSON object")


def test_missing_sidecar_folder_and_texture(good_set, tmp_path):
    with pytest.raises(McdfFormatError, match="no such folder"):
        read_png_set(tmp_path / "nowhere")
    (good_set / "mcdf_lut.png").unlink()
    rejects(good_set, names=good_set / "mcdf_lut.png", match="no such file")
    (good_set / "mcdf.json").unlink()
    rejects(good_set, names=good_set / "mcdf.json", match="missing")


def replace_png(folder: Path, name: str, data: bytes) -> Path:
    path = folder / name
    path.write_bytes(data)
    return path


def test_truncated_and_corrupt_pngs(good_set):
    path = good_set / "mcdf_fields.png"
    data = path.read_bytes()
    for broken, match in [(data[: len(data) // 2], "truncated PNG|CRC mismatch"),
                          (data[:-12], "truncated PNG"),
                          (data[:60] + bytes([data[60] ^ 1]) + data[61:], "CRC mismatch in PNG IDAT"),
                          (data + b"junk", "trailing data"),
                          (b"GIF89a" + data[6:], "not a PNG file"),
                          (data[:8], "truncated PNG")]:
        replace_png(good_set, "mcdf_fields.png", broken)
        rejects(good_set, names=path, match=match)


def png_with_valid_crcs_but_garbage_pixels(width, height, depth, colour_type) -> bytes:
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(d, zlib.crc32(t)))

    return (png_set.PNG_SIGNATURE + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, depth, colour_type, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00" * 3)) + chunk(b"IEND", b""))


def test_png_headers_are_checked_before_decoding(good_set, export_images):
    image = export_images["outline-indices-u8"]
    w, h = image.width, image.height
    path = good_set / "mcdf_indices.png"
    # a 16384 x 16384 header: refused from the header alone (the data would not even decode)
    replace_png(good_set, "mcdf_indices.png", png_with_valid_crcs_but_garbage_pixels(16384, 16384, 8, 6))
    rejects(good_set, names=path, match="exceeds the limit of 33554432 texels")
    replace_png(good_set, "mcdf_indices.png", png_with_valid_crcs_but_garbage_pixels(w + 1, h, 8, 6))
    rejects(good_set, names=path, match=f"PNG is {w + 1}x{h}, mcdf.json declares mcdf_indices {w}x{h}")
    replace_png(good_set, "mcdf_indices.png", png_with_valid_crcs_but_garbage_pixels(w, h, 16, 6))
    rejects(good_set, names=path, match="bit depth 16 and colour type 6; RGBA8 needs bit depth 8")
    replace_png(good_set, "mcdf_indices.png", png_with_valid_crcs_but_garbage_pixels(w, h, 8, 2))
    rejects(good_set, names=path, match="colour type 2; RGBA8 needs bit depth 8 and colour type 6")
    replace_png(good_set, "mcdf_indices.png", png_with_valid_crcs_but_garbage_pixels(w, h, 8, 6))
    rejects(good_set, names=path, match="cannot decode PNG")


def test_a_16_bit_png_where_8_bit_is_declared_and_back(export_images, tmp_path):
    image = export_images["sdf-u16"]
    write_png_set(image, tmp_path / "s", layout="separate")
    eight = tmp_path / "eight"
    write_png_set(export_images["no-outline-u8"], eight, layout="separate")
    (tmp_path / "s" / "mcdf_fields.png").write_bytes((eight / "mcdf_fields.png").read_bytes())
    rejects(tmp_path / "s", names=tmp_path / "s" / "mcdf_fields.png", match="bit depth 8 .*RGBA16 needs bit depth 16")


def test_textures_outside_the_layouts_canonical_form_are_rejected(export_images, tmp_path):
    image = export_images["relsdf-u8"]
    write_png_set(image, tmp_path / "s", layout="paper")
    path = tmp_path / "s" / "mcdf_outline.png"
    outline = np.array(Image.open(path))
    outline[3, 4, 3] = 254  # the paper layout's A channel is always 255
    Image.fromarray(outline).save(path)
    rejects(tmp_path / "s", names=path, match="canonical form of the paper layout")
    outline[3, 4, 3] = 255
    outline[-1, -1, 1] = 9  # a CLUT-quarter texel past N
    Image.fromarray(outline).save(path)
    rejects(tmp_path / "s", names=path, match="canonical form")


def test_a_png_with_transparency_or_palette_chunks_is_refused(good_set):
    path = good_set / "mcdf_lut.png"
    data = path.read_bytes()
    crc = zlib.crc32(b"\x00\x01", zlib.crc32(b"tRNS"))
    trns = struct.pack(">I", 2) + b"tRNS" + b"\x00\x01" + struct.pack(">I", crc)
    path.write_bytes(data[:33] + trns + data[33:])
    rejects(good_set, names=path, match="tRNS chunk")


def test_index_past_the_lut_is_an_error_not_an_image(good_set, export_images):
    image = export_images["outline-indices-u8"]
    path = good_set / "mcdf_indices.png"
    indices = np.array(Image.open(path))
    indices[0, 0, 0] = len(image.lut)
    Image.fromarray(indices).save(path)
    rejects(good_set, names=good_set, match="region_indices refer past the end of the LUT")


# --------------------------------------------------------------------------- atomic output


def test_writing_is_atomic_and_replaces_only_our_own_folders(export_images, tmp_path, monkeypatch):
    image = export_images["relsdf-u8"]
    target = tmp_path / "sprite"
    write_png_set(image, target, layout="separate")
    before = {p.name: p.read_bytes() for p in target.iterdir()}

    real, calls = png_set.png_bytes, []

    def failing(texture):  # the second texture fails, after the first is written
        calls.append(1)
        if len(calls) == 2:
            raise OSError("disk full")
        return real(texture)

    monkeypatch.setattr(png_set, "png_bytes", failing)
    with pytest.raises(OSError, match="disk full"):
        write_png_set(export_images["no-outline-u8"], target, layout="packed")
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before  # the old export, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sprite"]  # no temporary folder left
    monkeypatch.undo()

    write_png_set(export_images["no-outline-u8"], target, layout="packed")  # an export is replaced
    assert json.loads((target / "mcdf.json").read_text())["layout"] == "packed"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sprite"]

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    (mine / "mcdf.json").write_text("{}")
    with pytest.raises(McdfError, match="holds files other than an mcdf export"):
        write_png_set(image, mine)
    assert (mine / "notes.txt").read_text() == "keep me"
    (tmp_path / "file").write_text("x")
    with pytest.raises(McdfError, match="not a folder"):
        write_png_set(image, tmp_path / "file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "mine", "sprite"]


def test_accept_is_a_cheap_look_at_the_sidecar(good_set, tmp_path):
    assert png_set.accept(good_set)
    assert not png_set.accept(good_set / "mcdf.json")
    assert not png_set.accept(tmp_path / "nowhere")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert not png_set.accept(empty)
    (good_set / "mcdf.json").write_text('{"format": "png-set", "width": ')  # broken, but says what it is
    assert png_set.accept(good_set)
    assert sidecar.sniff_format(good_set) == "png-set"


def test_sidecar_loader_refuses_oversized_files(good_set):
    (good_set / "mcdf.json").write_bytes(b" " * (sidecar.MAX_SIDECAR_BYTES + 1))
    rejects(good_set, names=good_set / "mcdf.json", match="exceeds the limit")


def test_png_bytes_of_8_bit_textures_are_plain_pngs():
    texture = np.arange(24, dtype=np.uint8).reshape(2, 3, 4)
    data = png_set.png_bytes(texture)
    assert np.array_equal(np.array(Image.open(io.BytesIO(data))), texture)
    assert b"sRGB" not in data and b"gAMA" not in data and b"iCCP" not in data
