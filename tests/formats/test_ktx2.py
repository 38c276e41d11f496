"""The ``ktx2`` export (``formats/ktx2.py``, ``spec/exports.md#ktx2``): KTX 2.0 written from the spec.

The byte layout of small files is checked against values worked out by hand from the KTX 2.0
specification (header, index, level index, DFD words, key/value data, mipPadding), not from
the module's own constants.
"""

from __future__ import annotations

import json
import re
import struct

import numpy as np
import pytest

import mcdf
from mcdf import layouts
from mcdf.errors import McdfError, McdfFormatError
from mcdf.formats import ktx2
from mcdf.formats.ktx2 import dfd_bytes, ktx2_bytes, read_ktx2, read_ktx2_texture, write_ktx2
from mcdf.formats.mcdf_container import encode_bytes

IDENTIFIER = bytes([0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A])  # «KTX 20»\r\n\x1A\n
WRITER_PAIR = b"KTXwriter\0" + f"mcdf {mcdf.__version__}".encode() + b"\0"


def kv_pair(key: bytes, value: bytes) -> bytes:
    pair = key + b"\0" + value
    return struct.pack("<I", len(pair)) + pair + b"\0" * (-len(pair) % 4)


def test_a_2x1_rgba8_file_byte_for_byte(tmp_path):
    texture = np.array([[[1, 2, 3, 4], [250, 251, 252, 253]]], np.uint8)
    data = ktx2_bytes(texture)
    kvd = kv_pair(b"KTXwriter", WRITER_PAIR[len(b"KTXwriter\0"):])
    assert len(kvd) % 4 == 0
    dfd_size = 4 + 24 + 16 * 4  # dfdTotalSize + basic block header + 4 samples = 92
    level_offset = -(-(104 + dfd_size + len(kvd)) // 4) * 4
    expected = (
        IDENTIFIER
        # vkFormat R8G8B8A8_UNORM, typeSize 1, 2 x 1, pixelDepth 0, layerCount 0, faceCount 1, levelCount 1, no sc
        + struct.pack("<9I", 37, 1, 2, 1, 0, 0, 1, 1, 0)
        # index: dfd at 104 (12 + 36 + 32 + one 24-byte level), kvd right after, no sgd
        + struct.pack("<IIIIQQ", 104, dfd_size, 104 + dfd_size, len(kvd), 0, 0)
        + struct.pack("<QQQ", level_offset, 8, 8)
        + struct.pack("<I", dfd_size)
        + struct.pack("<6I", 0x00000000,  # vendorId 0 (Khronos), descriptorType 0 (basic)
                      0x00580002,  # versionNumber 2 (1.3), descriptorBlockSize 88
                      0x00010101,  # RGBSDA, primaries BT709, transfer LINEAR, flags 0 (straight alpha)
                      0x00000000,  # texel block 1x1x1x1
                      0x00000004,  # bytesPlane0 = 4
                      0x00000000)
        + struct.pack("<4I", 0x00070000, 0, 0, 255)  # R: bitOffset 0, bitLength 8 - 1, channel 0
        + struct.pack("<4I", 0x01070008, 0, 0, 255)  # G: offset 8, channel 1
        + struct.pack("<4I", 0x02070010, 0, 0, 255)  # B: offset 16, channel 2
        + struct.pack("<4I", 0x0F070018, 0, 0, 255)  # A: offset 24, channel 15 (alpha)
        + kvd
        + b"\0" * (level_offset - 104 - dfd_size - len(kvd))
        + bytes([1, 2, 3, 4, 250, 251, 252, 253])
    )
    assert data == expected
    (tmp_path / "t.ktx2").write_bytes(data)
    read = read_ktx2_texture(tmp_path / "t.ktx2")
    assert read.vk_format == 37 and np.array_equal(read.pixels, texture)
    assert read.metadata == {"KTXwriter": f"mcdf {mcdf.__version__}".encode() + b"\0"}


def test_dfds_of_every_format_by_hand():
    def words(vk):
        data = dfd_bytes(vk)
        return list(struct.unpack(f"<{len(data) // 4}I", data))

    assert words(9) == [44, 0, 0x00280002, 0x00010101, 0, 1, 0, 0x00070000, 0, 0, 255]
    assert words(16) == [60, 0, 0x00380002, 0x00010101, 0, 2, 0,
                         0x00070000, 0, 0, 255, 0x01070008, 0, 0, 255]
    assert words(70) == [44, 0, 0x00280002, 0x00010101, 0, 2, 0, 0x000F0000, 0, 0, 65535]
    assert words(77) == [60, 0, 0x00380002, 0x00010101, 0, 4, 0,
                         0x000F0000, 0, 0, 65535, 0x010F0010, 0, 0, 65535]
    assert words(91) == [92, 0, 0x00580002, 0x00010101, 0, 8, 0,
                         0x000F0000, 0, 0, 65535, 0x010F0010, 0, 0, 65535,
                         0x020F0020, 0, 0, 65535, 0x0F0F0030, 0, 0, 65535]
    assert words(37) == [92, 0, 0x00580002, 0x00010101, 0, 4, 0,
                         0x00070000, 0, 0, 255, 0x01070008, 0, 0, 255, 0x02070010, 0, 0, 255, 0x0F070018, 0, 0, 255]


def test_rgba16_level_is_8_byte_aligned_with_zero_mip_padding():
    texture = np.array([[[1, 2, 65534, 65535]]], np.uint16)
    meta = {"mcdf.sampler": b"mcdf_fields\0", "aa": b"x\0"}
    data = ktx2_bytes(texture, metadata=meta)
    assert struct.unpack_from("<I", data, 12)[0] == 91 and struct.unpack_from("<I", data, 16)[0] == 2
    kvd_offset, kvd_length = struct.unpack_from("<II", data, 56)
    assert kvd_offset == 104 + 92
    # pairs sorted by key bytes: "KTXwriter" < "aa" < "mcdf.sampler"
    assert data[kvd_offset : kvd_offset + kvd_length] == (
        kv_pair(b"KTXwriter", WRITER_PAIR[10:]) + kv_pair(b"aa", b"x\0") + kv_pair(b"mcdf.sampler", b"mcdf_fields\0"))
    level_offset, length, uncompressed = struct.unpack_from("<QQQ", data, 80)
    assert level_offset % 8 == 0 and level_offset - (kvd_offset + kvd_length) < 8
    assert data[kvd_offset + kvd_length : level_offset] == b"\0" * (level_offset - kvd_offset - kvd_length)
    assert (length, uncompressed) == (8, 8) and len(data) == level_offset + 8
    assert data[level_offset:] == struct.pack("<4H", 1, 2, 65534, 65535)  # little-endian samples


@pytest.mark.parametrize("layout", layouts.LAYOUTS)
def test_every_image_round_trips_exactly_in_every_layout_that_holds_it(export_images, image_name, layout, tmp_path):
    image = export_images[image_name]
    target = tmp_path / "sprite"
    reason = layouts.unsupported_reason(image, layout)
    if reason:
        with pytest.raises(McdfError, match=re.escape(reason)):
            write_ktx2(image, target, layout=layout)
        assert list(tmp_path.iterdir()) == []
        return
    write_ktx2(image, target, layout=layout)
    assert ktx2.accept(target)
    assert encode_bytes(read_ktx2(target)) == encode_bytes(image)
    assert encode_bytes(mcdf.import_image(target)) == encode_bytes(image)
    meta = json.loads((target / "mcdf.json").read_text())
    assert meta["format"] == "ktx2" and meta["layout"] == layout
    formats = {t["sampler"]: read_ktx2_texture(target / t["file"]).vk_format for t in meta["textures"]}
    wide = image.region_fields.dtype == np.uint16
    expected = {
        "separate": {"mcdf_fields": 91 if wide else 37, "mcdf_outline": 77 if wide and image.outline.dtype == np.uint16
                     else 16, "mcdf_indices": 37, "mcdf_lut": 37},
        "paper": {"mcdf_outline": 37, "mcdf_fields": 37, "mcdf_indices": 37},
        "packed": {"mcdf_fields": 37, "mcdf_outline": 37, "mcdf_lut": 37},
    }[layout]
    if image.outline is None and layout == "separate":
        del expected["mcdf_outline"]
    # spec/exports.md#corners: RG8 in every layout but paper without oIDX (mcdf_outline B, A there)
    if image.corners is not None and not (layout == "paper" and image.outline_indices is None):
        expected["mcdf_corners"] = 16
    assert formats == expected


def test_default_layout_is_separate_and_files_describe_themselves(export_images, tmp_path):
    image = export_images["outline-indices-u8"]
    write_ktx2(image, tmp_path / "k")
    assert sorted(p.name for p in (tmp_path / "k").iterdir()) == [
        "mcdf.json", "mcdf_fields.ktx2", "mcdf_indices.ktx2", "mcdf_lut.ktx2", "mcdf_outline.ktx2"]
    texture = read_ktx2_texture(tmp_path / "k" / "mcdf_indices.ktx2")
    assert texture.metadata["KTXorientation"] == b"rd\0"
    assert texture.metadata["mcdf.sampler"] == b"mcdf_indices\0"
    assert texture.metadata["mcdf.sampling"] == b"nearest\0"
    assert json.loads(texture.metadata["mcdf.channels"][:-1]) == ["X1", "X2", "X3", "X4"]
    assert np.array_equal(np.moveaxis(texture.pixels, -1, 0), image.region_indices)
    lut = read_ktx2_texture(tmp_path / "k" / "mcdf_lut.ktx2")
    assert lut.pixels.shape == (1, len(image.lut), 4) and np.array_equal(lut.pixels[0], image.lut)


def assemble(vk=37, width=1, height=1, *, kvd=b"", data=None, type_size=None, depth=0, layers=0, faces=1,
             levels=1, sc=0, dfd=None, dfd_offset=104, sgd=(0, 0), level=None, padding=None, tail=b""):
    """A KTX2 file put together field by field, so that any field can be wrong."""
    texel = {9: 1, 16: 2, 37: 4, 70: 2, 77: 4, 91: 8}.get(vk, 4)
    dfd = dfd_bytes(vk if vk in (9, 16, 37, 70, 77, 91) else 37) if dfd is None else dfd
    data = bytes(width * height * texel) if data is None else data
    end = 104 + len(dfd) + len(kvd)
    align = 8 if texel == 8 else 4
    offset = -(-end // align) * align
    pad = b"\0" * (offset - end) if padding is None else padding
    level = (offset, len(data), len(data)) if level is None else level
    component = 2 if vk in (70, 77, 91) else 1
    return (IDENTIFIER + struct.pack("<9I", vk, component if type_size is None else type_size, width, height, depth,
                                     layers, faces, levels, sc)
            + struct.pack("<IIIIQQ", dfd_offset, len(dfd), 104 + len(dfd) if kvd else 0, len(kvd), *sgd)
            + struct.pack("<QQQ", *level) + dfd + kvd + pad + data + tail)


def test_assemble_matches_the_writer():
    texture = np.zeros((1, 1, 4), np.uint8)
    kvd = kv_pair(b"KTXwriter", WRITER_PAIR[10:])
    assert assemble(kvd=kvd) == ktx2_bytes(texture)


BAD_FILES = {
    "identifier": (lambda: b"\xabKTX 11\xbb" + assemble()[8:], "bad identifier"),
    "truncated header": (lambda: assemble()[:60], "truncated KTX2 file"),
    "truncated data": (lambda: assemble(width=4, height=4)[:-3],
                       r"file is \d+ bytes, its header says \d+ \(truncated\)"),
    "trailing byte": (lambda: assemble(tail=b"\0"), r"file is \d+ bytes, its header says"),
    "sRGB format": (lambda: assemble(vk=43), "vkFormat 43 is not one mcdf writes"),
    "typeSize": (lambda: assemble(type_size=2), "typeSize must be 1"),
    "mipmaps": (lambda: assemble(levels=2), "levelCount 2"),
    "generate mipmaps": (lambda: assemble(levels=0), "levelCount 0"),
    "array": (lambda: assemble(layers=1), "layerCount 1"),
    "cubemap": (lambda: assemble(faces=6), "faceCount 6"),
    "3D": (lambda: assemble(depth=2), "pixelDepth 2"),
    "supercompressed": (lambda: assemble(sc=2), "supercompressionScheme 2"),
    "huge": (lambda: assemble(width=20000, data=b""), "impossible texture size 20000x1"),
    "too many texels": (lambda: assemble(width=8192, height=8192, data=b""), "exceeds the limit of 33554432"),
    "dfd offset": (lambda: assemble(dfd_offset=108), "DFD at 108"),
    "sgd": (lambda: assemble(sgd=(200, 8)), "supercompression global data"),
    "level length": (lambda: assemble(level=(196, 5, 4)), "level index"),
    "level offset": (lambda: assemble(level=(200, 4, 4)), "level index"),
    "sRGB transfer": (lambda: assemble(dfd=dfd_bytes(37)[:12] + bytes([1, 1, 2, 0]) + dfd_bytes(37)[16:]),
                      "Data Format Descriptor does not match vkFormat 37 \\(its fields"),
    "dfdTotalSize": (lambda: assemble(dfd=struct.pack("<I", 96) + dfd_bytes(37)[4:]), "dfdTotalSize 96"),
    "premultiplied": (lambda: assemble(dfd=dfd_bytes(37)[:15] + b"\x01" + dfd_bytes(37)[16:]),
                      "Data Format Descriptor does not match"),
    "unsorted keys": (lambda: assemble(kvd=kv_pair(b"b", b"1\0") + kv_pair(b"a", b"2\0")), "not sorted or repeated"),
    "repeated key": (lambda: assemble(kvd=kv_pair(b"a", b"1\0") + kv_pair(b"a", b"2\0")), "not sorted or repeated"),
    "pair too long": (lambda: assemble(kvd=struct.pack("<I", 99) + b"ab\0\0"), "does not fit"),
    "no key": (lambda: assemble(kvd=kv_pair(b"", b"abc")), "NUL-terminated key"),
    "kv padding": (lambda: assemble(kvd=struct.pack("<I", 3) + b"a\0b" + b"\x07"), "padding bytes are not 0"),
    "mip padding": (lambda: assemble(vk=91, kvd=kv_pair(b"a", b"\0"), padding=b"\x01\0\0\0"),
                    "mipPadding bytes"),
}


@pytest.mark.parametrize("case", BAD_FILES)
def test_malformed_ktx2_files_are_one_line_errors_naming_the_file(case, tmp_path):
    build, match = BAD_FILES[case]
    path = tmp_path / "mcdf_fields.ktx2"
    path.write_bytes(build())
    with pytest.raises(McdfFormatError) as err:
        read_ktx2_texture(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    assert re.search(match, message), message


def test_missing_texture_and_mismatches_with_the_sidecar(export_images, tmp_path):
    image = export_images["relsdf-u8"]
    folder = tmp_path / "k"
    write_ktx2(image, folder)
    indices = folder / "mcdf_indices.ktx2"
    good = indices.read_bytes()
    pixels = read_ktx2_texture(indices).pixels
    channels = ["X1", "X2", "X3", "X4"]
    # 16-bit samples where the sidecar says RGBA8
    indices.write_bytes(ktx2_bytes(pixels.astype(np.uint16) * np.uint16(257),
                                   metadata=ktx2.texture_metadata("mcdf_indices", "nearest", channels)))
    with pytest.raises(McdfFormatError,
                       match=re.escape(f"{indices}: vkFormat is 91, mcdf_indices (RGBA8, nearest) needs 37")):
        read_ktx2(folder)
    # the nearest texture flagged for linear sampling
    indices.write_bytes(ktx2_bytes(pixels, metadata=ktx2.texture_metadata("mcdf_indices", "linear", channels)))
    with pytest.raises(McdfFormatError, match=re.escape(f"{indices}: key/value data 'mcdf.sampling'")):
        read_ktx2(folder)
    indices.write_bytes(ktx2_bytes(pixels[:, :-1],
                                   metadata=ktx2.texture_metadata("mcdf_indices", "nearest", ["X1", "X2", "X3", "X4"])))
    with pytest.raises(McdfFormatError, match=re.escape(f"{indices}: texture is")):
        read_ktx2(folder)
    indices.write_bytes(good)
    assert encode_bytes(read_ktx2(folder)) == encode_bytes(image)
    indices.unlink()
    with pytest.raises(McdfFormatError, match=re.escape(f"{indices}: no such file")):
        read_ktx2(folder)
    (folder / "mcdf.json").write_text("{}")
    with pytest.raises(McdfFormatError, match=re.escape(f"{folder / 'mcdf.json'}: misses keys")):
        read_ktx2(folder)


def test_a_png_set_sidecar_is_not_a_ktx2_export(export_images, tmp_path):
    mcdf.export_image(export_images["relsdf-u8"], tmp_path / "p", format="png-set")
    assert not ktx2.accept(tmp_path / "p")
    with pytest.raises(McdfFormatError, match="format must be 'ktx2', got 'png-set'"):
        read_ktx2(tmp_path / "p")


def test_writing_is_atomic(export_images, tmp_path, monkeypatch):
    real, calls = ktx2.ktx2_bytes, []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise OSError("disk full")
        return real(*args, **kwargs)

    monkeypatch.setattr(ktx2, "ktx2_bytes", failing)
    with pytest.raises(OSError, match="disk full"):
        write_ktx2(export_images["relsdf-u8"], tmp_path / "k")
    assert list(tmp_path.iterdir()) == []
