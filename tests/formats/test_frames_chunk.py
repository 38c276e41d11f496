"""The fRMS chunk (spec #chunk-frms): writing, reading, and every rule a reader enforces."""

from __future__ import annotations

import json
import struct
import zlib

import numpy as np
import pytest
from click.testing import CliRunner

import mcdf
from mcdf import testing
from mcdf.cli import cli
from mcdf.errors import McdfFormatError
from mcdf.formats.mcdf_container import decode_bytes, encode_bytes
from mcdf.model import Frame


@pytest.fixture(scope="module")
def base() -> mcdf.McdfImage:
    # the paper's metric (format 1.0): what fRMS alone raises the version to is 1.2
    return mcdf.encode(testing.smiley(32), size=16, outline_metric="relsdf1")


def chunks_of(data: bytes):
    pos, out = 9, []
    while pos < len(data):
        (n,) = struct.unpack_from("<I", data, pos)
        out.append((data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]))
        pos += 12 + n
    return out


def join(chunks) -> bytes:
    return data_signature() + b"".join(struct.pack("<I", len(d)) + t + d + struct.pack("<I", zlib.crc32(t + d))
                                       for t, d in chunks)


def data_signature() -> bytes:
    return b"\x8dMCDF\r\n\x1a\n"


def record(name: bytes, x, y, w, h, sw=0, sh=0, cutoff=0.5) -> bytes:
    return struct.pack("<IIIIIIfH", x, y, w, h, sw, sh, cutoff, len(name)) + name


def with_frms(base_bytes: bytes, *bodies: bytes) -> bytes:
    chunks = chunks_of(base_bytes)
    return join(chunks[:-1] + [(b"fRMS", b) for b in bodies] + chunks[-1:])


def test_round_trip_and_version(base):
    image = mcdf.McdfImage(**{**base.__dict__, "frames": [Frame("a", 0, 0, 8, 16, 64, 128, 0.45),
                                                          Frame("é-1", 9, 0, 7, 16)], "frame_padding": 0})
    data = encode_bytes(image)
    assert data[9 + 8:9 + 10] == bytes([1, 2])  # version 1.2
    again = decode_bytes(data)
    assert again.frames == image.frames
    assert again.frames[0].cutoff == pytest.approx(0.45)
    assert encode_bytes(again) == data  # deterministic
    assert encode_bytes(base)[9 + 9] == (1 if base.outline_indices is not None else 0)  # 1.0 or 1.1, as before


@pytest.mark.parametrize("body, message", [
    (struct.pack("<HH", 0, 0), "1 to 4096 frames"),
    (struct.pack("<HH", 2, 0) + record(b"a", 0, 0, 4, 4), "ends inside frame 1"),
    (struct.pack("<HH", 1, 0) + record(b"a", 0, 0, 4, 4)[:-1], "name of 1 bytes"),
    (struct.pack("<HH", 1, 0) + record(b"a", 0, 0, 4, 4) + b"x", "1 bytes after its 1 frames"),
    (struct.pack("<HH", 1, 0) + record(b"\xff", 0, 0, 4, 4), "name is not UTF-8"),
    (struct.pack("<HH", 1, 0) + record(b"a\nb", 0, 0, 4, 4), "control character"),
    (struct.pack("<HH", 2, 0) + record(b"a", 0, 0, 4, 4) + record(b"a", 5, 0, 4, 4), "two frames are named 'a'"),
    (struct.pack("<HH", 1, 0) + record(b"a", 0, 0, 0, 4), "impossible rectangle"),
    (struct.pack("<HH", 1, 0) + record(b"a", 0, 0, 4, 4, cutoff=float("nan")), "cutoff"),
    (struct.pack("<HH", 1, 0) + record(b"a", 0, 0, 4, 4, sw=5), "both 0 or both positive"),
    (struct.pack("<HH", 1, 0) + record(b"a", 0, 14, 4, 4), "lies outside the 16x16 field"),
])
def test_malformed_frame_tables_are_rejected(base, body, message):
    with pytest.raises(McdfFormatError, match=message):
        decode_bytes(with_frms(encode_bytes(base), body), name="x.mcdf")


def test_a_second_frms_is_rejected(base):
    body = struct.pack("<HH", 1, 0) + record(b"a", 0, 0, 4, 4)
    with pytest.raises(McdfFormatError, match="more than one fRMS"):
        decode_bytes(with_frms(encode_bytes(base), body, body))


def test_writer_refuses_an_invalid_table(base):
    image = mcdf.McdfImage(**{**base.__dict__, "frames": [Frame("a", 0, 0, 8, 8), Frame("b", 8, 0, 8, 8)],
                              "frame_padding": 1})
    with pytest.raises(ValueError, match="overlap"):
        encode_bytes(image)


def test_inspect_shows_frames(tmp_path):
    from mcdf.atlas import make_atlas

    sheet = make_atlas([("one", testing.smiley(32)), ("two", testing.smiley(40))], size=16, padding=2,
                       outline_metric="relsdf1")  # format 1.0 without the frames
    path = tmp_path / "sheet.mcdf"
    mcdf.write_mcdf(sheet, path)
    result = CliRunner().invoke(cli, ["inspect", str(path), "--json"])
    assert result.exit_code == 0, result.output
    facts = json.loads(result.output)
    assert facts["version"] == "1.2" and facts["frame_padding"] == 2
    assert [(f["name"], f["width"], f["height"]) for f in facts["frames"]] == [("one", 16, 16), ("two", 16, 16)]
    assert {"x", "y", "source_width", "source_height", "cutoff"} <= set(facts["frames"][0])
    text = CliRunner().invoke(cli, ["inspect", str(path)]).output
    assert "frames (2, padding 2 texels" in text and "one" in text and "16x16 at (" in text
    single = tmp_path / "one.mcdf"
    mcdf.write_mcdf(mcdf.encode(testing.smiley(32), size=16), single)
    assert json.loads(CliRunner().invoke(cli, ["inspect", str(single), "--json"]).output)["frames"] == []


def test_the_frames_vector_pads_with_edge_texels():
    from pathlib import Path

    image = mcdf.read_mcdf(Path(__file__).resolve().parents[2] / "spec" / "vectors" / "frames.mcdf")
    p = image.frame_padding
    for f in image.frames:
        inner = image.region_indices[:, f.y:f.y + f.height, f.x:f.x + f.width]
        grown = image.region_indices[:, max(f.y - p, 0):f.y + f.height + p, max(f.x - p, 0):f.x + f.width + p]
        np.testing.assert_array_equal(grown, np.pad(inner, ((0, 0), (p, p), (p, p)), mode="edge"))
