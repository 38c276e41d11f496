"""The ``exr`` export (``formats/openexr.py``, ``spec/exports.md#exr``): one OpenEXR file, exactly.

Malformed files are made with the OpenEXR package itself (wrong channels, types, compression,
metadata) or by cutting and flipping bytes; each must be one McdfFormatError line naming the
file, and OpenEXR's own console output must not leak.
"""

from __future__ import annotations

import json
import re

import numpy as np
import OpenEXR
import pytest

import mcdf
from mcdf.errors import McdfError, McdfFormatError
from mcdf.formats import openexr
from mcdf.formats.mcdf_container import encode_bytes
from mcdf.formats.openexr import read_exr, write_exr


def test_every_image_round_trips_exactly(export_images, image_name, tmp_path):
    image = export_images[image_name]
    path = tmp_path / "sprite.exr"
    write_exr(image, path)
    assert openexr.accept(path)
    again = read_exr(path)
    assert encode_bytes(again) == encode_bytes(image)
    assert again.region_fields.dtype == image.region_fields.dtype
    mcdf.export_image(image, tmp_path / "again.exr", format="exr")
    assert encode_bytes(mcdf.import_image(tmp_path / "again.exr")) == encode_bytes(image)


def test_channels_layers_types_and_header(export_images, tmp_path):
    image = export_images["outline-indices-u16"]
    path = tmp_path / "sprite.exr"
    write_exr(image, path)
    with OpenEXR.File(str(path), separate_channels=True) as exr:  # closing the file empties what it returned
        header = dict(exr.header())
        pixels = {name: c.pixels.copy() for name, c in exr.channels().items()}
    assert set(pixels) == {"fields.R", "fields.G", "fields.B", "fields.A", "outline.Y",
                           "indices.R", "indices.G", "indices.B", "indices.A", "outline_index.Y"}
    assert header["compression"] == OpenEXR.ZIP_COMPRESSION and header["type"] == OpenEXR.scanlineimage
    for k, c in enumerate("RGBA"):
        assert pixels[f"fields.{c}"].dtype == np.float32
        assert np.array_equal(pixels[f"fields.{c}"], (image.region_fields[k] / 65535).astype(np.float32))
        assert pixels[f"indices.{c}"].dtype == np.uint32
        assert np.array_equal(pixels[f"indices.{c}"], image.region_indices[k])
    assert np.array_equal(pixels["outline_index.Y"], image.outline_indices)
    meta = json.loads(header["mcdf"])
    assert set(meta) == {"format", "format_version", "writer", "params", "lut", "sample_bits", "source_size", "info"}
    assert meta["format"] == "exr" and meta["format_version"] == 1
    assert meta["lut"] == image.lut.tolist() and meta["params"] == image.params.to_dict()
    assert meta["sample_bits"] == {"fields": 16, "outline": 16}
    assert meta["source_size"] == list(image.source_size) and meta["info"] == image.info


def test_every_16_bit_level_survives_binary32():
    q = np.arange(65536, dtype=np.uint16).reshape(256, 256)
    values = openexr._unorm_to_float(q, 65535)
    assert np.array_equal(openexr._float_to_unorm("x", "c", values, np.uint16), q)


def test_no_outline_means_no_outline_channels(export_images, tmp_path):
    write_exr(export_images["no-outline-u8"], tmp_path / "a.exr")
    with OpenEXR.File(str(tmp_path / "a.exr"), header_only=True) as exr:
        names = {c.name for c in exr.header()["channels"]}
        meta = json.loads(exr.header()["mcdf"])
    assert "outline.Y" not in names and "outline_index.Y" not in names
    assert meta["sample_bits"] == {"fields": 8}


def test_layouts_do_not_apply(export_images, tmp_path):
    with pytest.raises(McdfError, match="no texture layouts"):
        write_exr(export_images["relsdf-u8"], tmp_path / "a.exr", layout="paper")
    with pytest.raises(McdfError, match="the exr format has no texture layouts"):
        mcdf.export_image(export_images["relsdf-u8"], tmp_path / "a.exr", format="exr", layout="separate")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- malformed files


def good_channels(image):
    channels = {f"fields.{c}": (image.region_fields[k] / 255).astype(np.float32) for k, c in enumerate("RGBA")}
    channels.update({f"indices.{c}": image.region_indices[k].astype(np.uint32) for k, c in enumerate("RGBA")})
    channels["outline.Y"] = (image.outline / 255).astype(np.float32)
    return channels


def good_meta(image):
    return {"format": "exr", "format_version": 1, "writer": "test", "params": image.params.to_dict(),
            "lut": image.lut.tolist(), "sample_bits": {"fields": 8, "outline": 8},
            "source_size": list(image.source_size), "info": image.info}


def raw_exr(path, channels, meta, *, compression=None, extra=None):
    header = {"compression": compression or OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **(extra or {})}
    if meta is not None:
        header["mcdf"] = meta if isinstance(meta, str) else json.dumps(meta)
    with OpenEXR.File(header, channels) as exr:
        exr.write(str(path))
    return path


def rejects(path, match, capfd=None):
    with pytest.raises(McdfFormatError) as err:
        read_exr(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and "\n" not in message, message
    assert re.search(match, message), message
    if capfd is not None:
        out, errs = capfd.readouterr()
        assert out == "" and errs == ""  # nothing from OpenEXR's C++ core reaches the console


def test_the_file_written_by_the_raw_helper_is_good(export_images, tmp_path):
    image = export_images["relsdf-u8"]
    path = raw_exr(tmp_path / "a.exr", good_channels(image), good_meta(image))
    assert encode_bytes(read_exr(path)) == encode_bytes(image)


def changed(image, **kw):
    channels = good_channels(image)
    meta = good_meta(image)
    for key, value in kw.items():
        if key == "drop":
            del channels[value]
        elif key == "meta":
            value(meta)
        else:
            channels[key.replace("__", ".")] = value
    return channels, meta


CASES = {
    "extra channel": (lambda im: changed(im, fields__Z=np.zeros((im.height, im.width), np.float32)),
                      "unexpected channel fields.Z"),
    "missing channel": (lambda im: changed(im, drop="indices.A"), "missing channel indices.A"),
    "half fields": (lambda im: changed(im, fields__R=(im.region_fields[0] / 255).astype(np.float16)),
                    "channel fields.R must be FLOAT samples"),
    "float indices": (lambda im: changed(im, indices__G=im.region_indices[1].astype(np.float32)),
                      "channel indices.G must be UINT samples"),
    "out of range": (lambda im: changed(im, fields__B=np.full((im.height, im.width), 1.5, np.float32)),
                     r"fields.B holds values outside \[0, 1\]"),
    "NaN": (lambda im: changed(im, outline__Y=np.full((im.height, im.width), np.nan, np.float32)),
            r"outline.Y holds values outside \[0, 1\] \(or NaN\)"),
    "index past the LUT": (lambda im: changed(im, indices__R=np.full((im.height, im.width), len(im.lut), np.uint32)),
                           "indices.R names CLUT entry"),
    "outline channels without outline": (
        lambda im: changed(im, outline_index__Y=np.zeros((im.height, im.width), np.uint32),
                           meta=lambda m: (m["params"].update(outline_metric="none"), m["sample_bits"].pop("outline"))),
        "unexpected channels outline.Y, outline_index.Y"),
    "meta missing key": (lambda im: changed(im, meta=lambda m: m.pop("lut")), "misses key 'lut'"),
    "meta extra key": (lambda im: changed(im, meta=lambda m: m.update(layout="paper")), "unknown key 'layout'"),
    "meta format": (lambda im: changed(im, meta=lambda m: m.update(format="png-set")), "format must be 'exr'"),
    "meta version": (lambda im: changed(im, meta=lambda m: m.update(format_version=4)), "newer than this reader"),
    "meta lut": (lambda im: changed(im, meta=lambda m: m.update(lut=[[0, 0, 0]])), "lut must be a list"),
    "meta bits": (lambda im: changed(im, meta=lambda m: m["sample_bits"].update(fields=12)),
                  "sample_bits.fields must be 8 or 16"),
    "meta outline bits": (lambda im: changed(im, meta=lambda m: m["sample_bits"].pop("outline")),
                          "sample_bits.outline must be present"),
    "meta params": (lambda im: changed(im, meta=lambda m: m["params"].update(relsdf_base=0.5)),
                    "invalid params: relsdf_base"),
    "meta source size": (lambda im: changed(im, meta=lambda m: m.update(source_size=[1 << 21, 5])),
                         "source_size must be an integer in 0..1048576"),
    "meta info": (lambda im: changed(im, meta=lambda m: m.update(info="x")), "info must be a JSON object"),
}


@pytest.mark.parametrize("case", CASES)
def test_malformed_files_are_one_line_errors_naming_the_file(export_images, case, tmp_path, capfd):
    build, match = CASES[case]
    channels, meta = build(export_images["relsdf-u8"])
    path = raw_exr(tmp_path / "bad.exr", channels, meta)
    capfd.readouterr()
    rejects(path, match, capfd)


def test_files_that_are_not_ours(export_images, tmp_path, capfd):
    image = export_images["relsdf-u8"]
    plain = raw_exr(tmp_path / "plain.exr", {"Y": np.zeros((4, 4), np.float32)}, None)
    rejects(plain, "no 'mcdf' string attribute")
    rejects(raw_exr(tmp_path / "json.exr", good_channels(image), "{not json"), "not UTF-8 JSON")
    rejects(raw_exr(tmp_path / "nan.exr", good_channels(image), '{"format": NaN}'), "not UTF-8 JSON")
    lossy = raw_exr(tmp_path / "lossy.exr", good_channels(image), good_meta(image),
                    compression=OpenEXR.PXR24_COMPRESSION)
    rejects(lossy, "is lossy")
    wide = raw_exr(tmp_path / "wide.exr", {"Y": np.zeros((1, 16385), np.float32)}, None)
    rejects(wide, "impossible texture size 16385x1")
    shifted = raw_exr(tmp_path / "shift.exr", {"Y": np.zeros((3, 4), np.float32)}, good_meta(image),
                      extra={"dataWindow": ((1, 1), (4, 3))})
    rejects(shifted, r"data window starts at \(1, 1\)")
    parts = tmp_path / "parts.exr"
    with OpenEXR.File([OpenEXR.Part({}, good_channels(image)), OpenEXR.Part({}, good_channels(image))]) as exr:
        exr.write(str(parts))
    rejects(parts, "has 2 parts")
    (tmp_path / "text.exr").write_bytes(b"hello, not an image")
    rejects(tmp_path / "text.exr", "not an OpenEXR file")
    with pytest.raises(McdfFormatError, match="no such file"):
        read_exr(tmp_path / "none.exr")
    capfd.readouterr()


def test_truncated_and_corrupt_files_say_so_in_one_line(export_images, tmp_path, capfd):
    path = tmp_path / "a.exr"
    write_exr(export_images["outline-indices-u8"], path)
    data = path.read_bytes()
    bad = tmp_path / "bad.exr"
    cuts = [8, 100, len(data) // 3, len(data) // 2, len(data) - 1]
    for cut in cuts:
        bad.write_bytes(data[:cut])
        capfd.readouterr()
        rejects(bad, "corrupt or unreadable OpenEXR file|no 'mcdf' string attribute|not UTF-8 JSON", capfd)
    for where in (len(data) - 40, len(data) - 400, len(data) // 2):
        flipped = bytearray(data)
        flipped[where] ^= 0x55
        bad.write_bytes(bytes(flipped))
        capfd.readouterr()
        rejects(bad, "corrupt or unreadable OpenEXR file", capfd)


def test_writing_is_atomic(export_images, tmp_path, monkeypatch):
    path = tmp_path / "keep.exr"
    write_exr(export_images["relsdf-u8"], path)
    before = path.read_bytes()

    class Broken:
        def __init__(self, *args, **kwargs):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *args):
            return False

        def write(self, name):
            with open(name, "wb") as f:
                f.write(b"half a file")
            raise RuntimeError("disk full")

    monkeypatch.setattr(OpenEXR, "File", Broken)
    with pytest.raises(McdfError, match="cannot write OpenEXR file \\(disk full\\)"):
        write_exr(export_images["sdf-u16"], path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.exr"]


def test_accept_looks_at_the_magic_number(export_images, tmp_path):
    write_exr(export_images["relsdf-u8"], tmp_path / "a.exr")
    assert openexr.accept(tmp_path / "a.exr")
    (tmp_path / "b.exr").write_bytes(b"\x89PNG")
    assert not openexr.accept(tmp_path / "b.exr")
    assert not openexr.accept(tmp_path)
    assert not openexr.accept(tmp_path / "missing.exr")
