"""The ``.mcdf`` v1 container (``formats/mcdf_container.py``, spec ``spec/mcdf-v1.md``).

Round trips first, then every kind of malformed file, built in code with a
Pillow-style :func:`chunk` helper (the writer's own chunk framing). Each malformed case
must raise :class:`mcdf.McdfFormatError` with a message saying what is wrong.
"""

from __future__ import annotations

import json
import re
import struct
import tracemalloc
import zlib
from pathlib import Path

import numpy as np
import pytest

import mcdf
from mcdf.formats import mcdf_container as mc
from mcdf.formats.mcdf_container import decode_bytes, encode_bytes
from mcdf.model import McdfImage, RenderParameters

SPEC = Path(__file__).resolve().parents[2] / "spec" / "mcdf-v1.md"

chunk = mc._chunk  # u32 length | type | data | u32 CRC-32(type + data), as the writer frames it


def make_image(*, bits: int = 8, outline: bool = True, width: int = 7, height: int = 5, seed: int = 0,
               outline_bits: int | None = None, info: dict | None = None) -> McdfImage:
    """A small image with arbitrary (not smooth) samples, so filters and byte order matter."""
    rng = np.random.default_rng(seed)
    dtype = np.uint8 if bits == 8 else np.uint16
    top = np.iinfo(dtype).max
    lut = np.array([[0, 0, 0, 0], [220, 40, 40, 255], [250, 200, 30, 255], [10, 20, 30, 128]], np.uint8)
    o_dtype = dtype if outline_bits is None else (np.uint8 if outline_bits == 8 else np.uint16)
    return McdfImage(
        region_fields=rng.integers(0, top, (4, height, width), endpoint=True).astype(dtype),
        region_indices=rng.integers(0, len(lut), (4, height, width)).astype(np.uint8),
        lut=lut,
        params=RenderParameters(outline_metric="relsdf" if outline else "none", outline_colour=(1, 2, 3, 255)),
        outline=rng.integers(0, np.iinfo(o_dtype).max, (height, width), endpoint=True).astype(o_dtype)
        if outline else None,
        source_size=(4 * width, 4 * height),
        info={"encoder": "test", "note": "ünïcödé ✓"} if info is None else info,
    )


def assert_same_image(a: McdfImage, b: McdfImage) -> None:
    assert a.region_fields.dtype == b.region_fields.dtype
    np.testing.assert_array_equal(a.region_fields, b.region_fields)
    np.testing.assert_array_equal(a.region_indices, b.region_indices)
    np.testing.assert_array_equal(a.lut, b.lut)
    assert (a.outline is None) == (b.outline is None)
    if a.outline is not None:
        assert a.outline.dtype == b.outline.dtype
        np.testing.assert_array_equal(a.outline, b.outline)
    assert a.params == b.params
    assert tuple(a.source_size) == tuple(b.source_size)
    assert a.info == b.info


def split(data: bytes) -> list[tuple[bytes, bytes]]:
    """The (type, data) chunks of a well-formed file."""
    assert data[:9] == mc.SIGNATURE
    pos, out = 9, []
    while pos < len(data):
        (length,) = struct.unpack_from("<I", data, pos)
        out.append((bytes(data[pos + 4 : pos + 8]), bytes(data[pos + 8 : pos + 8 + length])))
        pos += 12 + length
    return out


def join(chunks) -> bytes:
    return mc.SIGNATURE + b"".join(chunk(t, d) for t, d in chunks)


def rejects(data: bytes, fragment: str, **kwargs) -> str:
    with pytest.raises(mcdf.McdfFormatError) as info:
        decode_bytes(data, name="case.mcdf", **kwargs)
    message = str(info.value)
    assert message.startswith("case.mcdf: ")
    assert fragment in message, message
    return message


def replace(chunks, chunk_type: bytes, body: bytes, *, where=lambda d: True):
    return [(t, body if t == chunk_type and where(d) else d) for t, d in chunks]


def head(major=1, minor=0, flags=0, width=7, height=5, sw=28, sh=20) -> bytes:
    return struct.pack("<BBHIIII", major, minor, flags, width, height, sw, sh)


def chan_header(semantic, slot, sample_type=1, encoding=0, filt=0) -> bytes:
    return struct.pack("<BBBBB3x", semantic, slot, sample_type, encoding, filt)


@pytest.fixture
def good() -> bytes:
    return encode_bytes(make_image())


# --------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("outline", [True, False], ids=["outline", "no-outline"])
@pytest.mark.parametrize("compress", [True, False], ids=["zlib", "raw"])
def test_round_trip(bits, outline, compress):
    image = make_image(bits=bits, outline=outline)
    data = encode_bytes(image, compress=compress)
    back = decode_bytes(data)
    assert_same_image(image, back)
    assert encode_bytes(back, compress=compress) == data  # byte-identical re-encode
    encodings = {d[3] for t, d in split(data) if t == b"CHAN"}
    assert encodings == {mc.ENCODING_ZLIB if compress else mc.ENCODING_RAW}


def test_round_trip_mixed_sample_types():
    image = make_image(bits=8, outline_bits=16)
    assert_same_image(image, decode_bytes(encode_bytes(image)))


def test_round_trip_through_files(tmp_path):
    image = make_image(bits=16)
    path = tmp_path / "sprite.mcdf"
    mcdf.write_mcdf(image, path)
    assert_same_image(image, mcdf.read_mcdf(path))
    assert path.read_bytes() == encode_bytes(image)
    assert [p.name for p in tmp_path.iterdir()] == ["sprite.mcdf"]  # no temporary file left


def test_round_trip_of_an_encoded_sprite():
    rgba = np.full((48, 48, 4), 255, np.uint8)
    rgba[8:40, 8:40] = (0, 0, 0, 255)
    rgba[12:36, 12:36] = (200, 30, 30, 255)
    image = mcdf.encode(rgba, size=24)
    data = encode_bytes(image)
    assert_same_image(image, decode_bytes(data))
    assert encode_bytes(image) == data  # deterministic


def test_info_round_trip():
    info = {"b": [1, 2.5, None, True], "a": {"nested": "✓ ü"}, "empty": {}}
    image = make_image(info=info)
    data = encode_bytes(image)
    body = dict(split(data))[b"iNFO"]
    assert json.loads(body.decode("utf-8")) == info
    assert body == json.dumps(info, sort_keys=True, separators=(",", ":")).encode()
    assert decode_bytes(data).info == info


def test_empty_info_writes_no_info_chunk():
    data = encode_bytes(make_image(info={}))
    assert b"iNFO" not in [t for t, _ in split(data)]
    assert decode_bytes(data).info == {}


def test_writer_refuses_info_that_is_not_json():
    with pytest.raises(ValueError, match="JSON"):
        encode_bytes(make_image(info={"x": float("nan")}))
    with pytest.raises(ValueError, match="iNFO limit"):
        encode_bytes(make_image(info={"x": "a" * mc.MAX_INFO_BYTES}))


def test_writer_refuses_an_invalid_image():
    image = make_image()
    image.region_indices[0, 0, 0] = 4  # the LUT has 4 entries
    with pytest.raises(ValueError, match="LUT"):
        encode_bytes(image)


# --------------------------------------------------------------------------- layout (spec tables)


def test_byte_layout_matches_the_spec_tables(good):
    """#file-structure and the chunk tables: signature, order, field offsets, CRC."""
    image = make_image()
    assert good[:9] == bytes.fromhex("8D 4D 43 44 46 0D 0A 1A 0A")
    chunks = split(good)
    assert [t for t, _ in chunks] == [b"HEAD", b"PARM", b"CLUT"] + [b"CHAN"] * 9 + [b"iNFO", b"DONE"]
    assert chunks[0][1] == bytes([1, 0, 0, 0]) + struct.pack("<4I", 7, 5, 28, 20)
    parm = chunks[1][1]
    assert len(parm) == 28 and parm[0] == 3 and parm[1:4] == bytes(3)
    assert struct.unpack_from("<5f", parm, 4) == (2.0, 10.0, 4.0, 4.0, 0.5)
    assert parm[24:28] == bytes([1, 2, 3, 255])
    clut = chunks[2][1]
    assert clut[:4] == struct.pack("<HH", 4, 0) and clut[4:] == image.lut.tobytes()
    headers = [d[:8] for t, d in chunks if t == b"CHAN"]
    assert headers[0] == bytes([1, 0, 1, 1, 1, 0, 0, 0])  # outline: u8, zlib, sub
    assert headers[1:5] == [bytes([2, k, 1, 1, 1, 0, 0, 0]) for k in range(1, 5)]
    assert headers[5:] == [bytes([3, k, 1, 1, 0, 0, 0, 0]) for k in range(1, 5)]  # indices: no filter
    assert chunks[-1] == (b"DONE", b"")
    # the DONE chunk's bytes, as the spec's example gives them
    assert good[-12:] == bytes.fromhex("00000000 444F4E45") + struct.pack("<I", zlib.crc32(b"DONE"))
    assert good[-12:].hex(" ").upper() == "00 00 00 00 44 4F 4E 45 " + struct.pack("<I", zlib.crc32(b"DONE")).hex(" ").upper()


def test_struct_sizes():
    assert (mc._HEAD.size, mc._PARM.size, mc._CLUT_HEADER.size, mc._CHAN_HEADER.size) == (20, 28, 4, 8)


def test_sub_filter_arithmetic_is_modulo_2_to_the_bits():
    """#filters: d[x] = s[x] - s[x-1] mod 2^bits, d[0] = s[0]; little-endian u16 samples."""
    s8 = np.array([[0, 255, 1, 1], [7, 6, 5, 4]], np.uint8)
    np.testing.assert_array_equal(mc._filter_sub(s8), [[0, 255, 2, 0], [7, 255, 255, 255]])
    s16 = np.array([[65535, 0, 2]], np.uint16)
    np.testing.assert_array_equal(mc._filter_sub(s16), [[65535, 1, 2]])
    for s in (s8, s16):
        np.testing.assert_array_equal(mc._unfilter_sub(mc._filter_sub(s)), s)

    image = make_image(bits=16, width=3, height=1)
    image.region_fields[0] = s16
    body = [d for t, d in split(encode_bytes(image, compress=False)) if t == b"CHAN" and d[:2] == b"\x02\x01"][0]
    assert body[8:] == struct.pack("<3H", 65535, 1, 2)


def test_sub_filter_on_an_index_channel_is_accepted(good):
    image = make_image()
    samples = image.region_indices[1]
    body = chan_header(3, 2, 1, mc.ENCODING_RAW, mc.FILTER_SUB) + mc._filter_sub(samples).tobytes()
    data = join(replace(split(good), b"CHAN", body, where=lambda d: d[:2] == b"\x03\x02"))
    assert_same_image(image, decode_bytes(data))


def test_accept_sniffs_only_the_signature(good):
    assert mc.accept(good[:9])
    assert mc.accept(good)
    assert not mc.accept(b"\x89PNG\r\n\x1a\n")
    assert not mc.accept(good[:8])


def test_chunk_type_bits():
    assert mc.is_critical(b"HEAD") and mc.is_critical(b"XtRA")
    assert not mc.is_critical(b"iNFO") and not mc.is_critical(b"prIV")


# --------------------------------------------------------------------------- signature, truncation


@pytest.mark.parametrize(
    "prefix",
    [
        b"\x89PNG\r\n\x1a\n\x00",  # a PNG
        b"\x8dMCDF\n\x1a\n\x00",  # CR LF turned into LF (text-mode transfer)
        b"\x0dMCDF\r\n\x1a\n",  # high bit stripped (7-bit channel)
        b"\x8dmcdf\r\n\x1a\n",
    ],
)
def test_bad_signature(good, prefix):
    rejects(prefix + good[9:], "bad signature")


def test_empty_file(tmp_path):
    rejects(b"", "bad signature")
    path = tmp_path / "empty.mcdf"
    path.write_bytes(b"")
    with pytest.raises(mcdf.McdfFormatError, match=re.escape(f"{path}: not an .mcdf file")):
        mcdf.read_mcdf(path)


@pytest.mark.parametrize("compress", [True, False], ids=["zlib", "raw"])
def test_truncation_at_every_offset(compress):
    data = encode_bytes(make_image(width=3, height=2), compress=compress)
    for n in range(len(data)):
        with pytest.raises(mcdf.McdfFormatError, match=r"^<bytes>: (not an \.mcdf file|truncated)"):
            decode_bytes(data[:n])
    decode_bytes(data)


def test_missing_done_is_truncation(good):
    rejects(good[:-12], "truncated file")


# --------------------------------------------------------------------------- CRC


@pytest.mark.parametrize(
    "chunk_type, where",
    [(t, w) for t in (b"HEAD", b"PARM", b"CLUT", b"CHAN", b"iNFO", b"DONE") for w in ("crc", "data", "type")
     if (t, w) != (b"DONE", "data")],  # DONE has no data
)
def test_crc_mismatch(good, chunk_type, where):
    chunks = split(good)
    i = [t for t, _ in chunks].index(chunk_type)
    data = bytearray(good)
    start = len(join(chunks[:i]))
    length = len(chunks[i][1])
    if where == "crc":
        data[start + 8 + length] ^= 0x80
    elif where == "data":
        data[start + 8 + length // 2] ^= 0x01
    else:
        data[start + 7] ^= 0x20  # the letter's case flips: still a valid type, wrong CRC
    name = (bytes(data[start + 4 : start + 8])).decode()
    rejects(bytes(data), f"CRC mismatch in {name} chunk at offset {start}")


def test_crc_is_checked_on_skipped_chunks(good):
    chunks = split(good)
    bad = struct.pack("<I", 3) + b"tEST" + b"abc" + struct.pack("<I", zlib.crc32(b"tEST" + b"abd"))
    data = join(chunks[:-1]) + bad + chunk(b"DONE", b"")
    rejects(data, "CRC mismatch in tEST")


# --------------------------------------------------------------------------- chunk types and order


@pytest.mark.parametrize("chunk_type", [b"XTRA", b"XtRA", b"DATA"])
def test_unknown_critical_chunk_is_rejected(good, chunk_type):
    chunks = split(good)
    data = join(chunks[:3] + [(chunk_type, b"payload")] + chunks[3:])
    rejects(data, f"unknown critical chunk {chunk_type.decode()}")


@pytest.mark.parametrize("chunk_type", [b"tEST", b"prIV", b"zzzz", b"aAAA"], ids=["public", "private", "zzzz", "aAAA"])
@pytest.mark.parametrize("position", [1, 3, 7, -1])
def test_unknown_ancillary_chunk_is_skipped(good, chunk_type, position):
    chunks = split(good)
    data = join(chunks[:position] + [(chunk_type, bytes(range(256)))] + chunks[position:])
    assert_same_image(decode_bytes(good), decode_bytes(data))


def test_many_ancillary_chunks_and_empty_ones(good):
    chunks = split(good)
    extra = [(b"prIV", b""), (b"tEST", b"x" * 5000)] * 20
    assert_same_image(decode_bytes(good), decode_bytes(join(chunks[:1] + extra + chunks[1:])))


@pytest.mark.parametrize("bad_type", [b"HE D", b"HEA\x00", b"1234", b"\xc8EAD"])
def test_invalid_chunk_type_bytes(good, bad_type):
    chunks = split(good)
    data = join(chunks[:2] + [(bad_type, b"")] + chunks[2:])
    rejects(data, "invalid chunk type")


def test_head_must_come_first(good):
    chunks = split(good)
    rejects(join(chunks[1:2] + chunks[:1] + chunks[2:]), "first chunk must be HEAD, got PARM")
    rejects(join([(b"tEST", b"")] + chunks), "first chunk must be HEAD, got tEST")
    rejects(join(chunks[1:]), "first chunk must be HEAD")


def test_chan_before_parm_or_clut(good):
    chunks = split(good)
    head_, parm, clut, chans = chunks[0], chunks[1], chunks[2], chunks[3:12]
    rejects(join([head_, chans[0], parm, clut] + chans[1:] + chunks[12:]), "CHAN chunk before PARM and CLUT")
    rejects(join([head_, parm, chans[0], clut] + chans[1:] + chunks[12:]), "CHAN chunk before PARM and CLUT")


def test_parm_and_clut_in_either_order_and_channels_in_any_order(good):
    chunks = split(good)
    reordered = [chunks[0], chunks[12], chunks[2], chunks[1]] + chunks[3:12][::-1] + chunks[13:]
    assert_same_image(decode_bytes(good), decode_bytes(join(reordered)))


def test_missing_parm_or_clut(good):
    chunks = split(good)
    rejects(join([chunks[0], chunks[-1]]), "missing PARM or CLUT")
    rejects(join([chunks[0], chunks[1], chunks[-1]]), "missing PARM or CLUT")


@pytest.mark.parametrize("index, fragment", [
    (0, "more than one HEAD chunk"),
    (1, "more than one PARM chunk"),
    (2, "more than one CLUT chunk"),
    (3, "duplicate CHAN (semantic 1, slot 0)"),
    (7, "duplicate CHAN (semantic 2, slot 4)"),
    (8, "duplicate CHAN (semantic 3, slot 1)"),
    (12, "more than one iNFO chunk"),
])
def test_duplicate_chunks(good, index, fragment):
    chunks = split(good)
    rejects(join(chunks[:-1] + [chunks[index]] + chunks[-1:]), fragment)


def test_done_must_be_empty(good):
    rejects(join(split(good)[:-1] + [(b"DONE", b"\x00")]), "DONE chunk must be empty")


def test_trailing_data_after_done(good):
    rejects(good + b"\x00", "1 bytes of trailing data after DONE")
    rejects(good + chunk(b"tEST", b""), "12 bytes of trailing data after DONE")


def test_chunk_count_limit(good):
    chunks = split(good)  # 14 chunks
    filler = mc.MAX_CHUNKS - len(chunks)
    at_limit = chunks[:1] + [(b"tEST", b"")] * filler + chunks[1:]
    assert len(at_limit) == mc.MAX_CHUNKS
    decode_bytes(join(at_limit))
    over = chunks[:1] + [(b"tEST", b"")] * (filler + 1) + chunks[1:]
    rejects(join(over), f"more than {mc.MAX_CHUNKS} chunks")


# --------------------------------------------------------------------------- HEAD


@pytest.mark.parametrize("major", [0, 2, 255])
def test_unknown_major_version_is_rejected(good, major):
    rejects(join(replace(split(good), b"HEAD", head(major=major))), f"unsupported format version {major}.0")


@pytest.mark.parametrize("minor", [1, 7, 255])
def test_higher_minor_version_is_accepted(good, minor):
    assert_same_image(decode_bytes(good), decode_bytes(join(replace(split(good), b"HEAD", head(minor=minor)))))


def test_head_flags_must_be_zero(good):
    rejects(join(replace(split(good), b"HEAD", head(flags=1))), "HEAD flags must be 0")


@pytest.mark.parametrize("length", [0, 19, 21, 24])
def test_head_length(good, length):
    rejects(join(replace(split(good), b"HEAD", (head() + bytes(4))[:length])), "HEAD chunk must be 20 bytes")


@pytest.mark.parametrize(
    "width, height, fragment",
    [
        (0, 5, "impossible field size 0x5"),
        (7, 0, "impossible field size 7x0"),
        (mc.MAX_DIMENSION + 1, 1, "impossible field size"),
        (1, 2**32 - 1, "impossible field size"),
        (8192, 8192, "exceeds the limit of 33554432 texels"),
        (16384, 16384, "exceeds the limit"),
    ],
)
def test_impossible_field_sizes(good, width, height, fragment):
    rejects(join(replace(split(good), b"HEAD", head(width=width, height=height))), fragment)


def test_size_is_checked_before_allocation():
    """A HEAD claiming 16384x16384 (and a CHAN to match, 'compressed') fails at HEAD, allocating nothing big."""
    bomb = chan_header(2, 1, 1, mc.ENCODING_ZLIB) + zlib.compress(bytes(1 << 22), 9)
    data = join([(b"HEAD", head(width=16384, height=16384)), (b"CHAN", bomb)])
    tracemalloc.start()
    try:
        rejects(data, "field size 16384x16384 exceeds the limit")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20


def test_max_pixels_is_the_callers_limit(good):
    rejects(good, "exceeds the limit of 34 texels", max_pixels=34)
    decode_bytes(good, max_pixels=35)


def test_source_size(good):
    image = decode_bytes(join(replace(split(good), b"HEAD", head(sw=0, sh=0))))
    assert image.source_size == (0, 0)  # unknown
    big = mc.MAX_SOURCE_DIMENSION
    decode_bytes(join(replace(split(good), b"HEAD", head(sw=big, sh=big))))
    rejects(join(replace(split(good), b"HEAD", head(sw=big + 1))), "impossible source size")


# --------------------------------------------------------------------------- PARM


def parm(metric=3, b=2.0, r=10.0, ospread=4.0, rspread=4.0, cutoff=0.5, colour=(1, 2, 3, 255)) -> bytes:
    return struct.pack("<B3xfffff4B", metric, b, r, ospread, rspread, cutoff, *colour)


@pytest.mark.parametrize("field", ["b", "r", "ospread", "rspread", "cutoff"])
@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")], ids=["nan", "inf", "-inf"])
def test_non_finite_parm_values(good, field, value):
    rejects(join(replace(split(good), b"PARM", parm(**{field: value}))), "non-finite value in PARM")


@pytest.mark.parametrize(
    "field, value, fragment",
    [
        ("b", 1.0, "relsdf_base"),
        ("b", 0.5, "relsdf_base"),
        ("r", 0.0, "relsdf_rate"),
        ("ospread", 0.0, "outline_spread"),
        ("rspread", -1.0, "region_spread"),
        ("cutoff", 1.5, "cutoff"),
        ("cutoff", -0.01, "cutoff"),
    ],
)
def test_out_of_range_parm_values(good, field, value, fragment):
    message = rejects(join(replace(split(good), b"PARM", parm(**{field: value}))), "invalid PARM")
    assert fragment in message


def test_parm_values_apply_whatever_the_metric(good):
    # base <= 1 is invalid even where the outline metric does not use it
    data = join(replace(split(encode_bytes(make_image(outline=False))), b"PARM", parm(metric=0, b=1.0)))
    rejects(data, "relsdf_base")


def test_unknown_outline_metric(good):
    # codes 0-5 are defined (5, RelSDF 3, since 1.6); 6 is the first unknown one
    rejects(join(replace(split(good), b"PARM", parm(metric=6))), "unknown outline metric code 6")


def test_relsdf3_files_are_version_1_6_and_read_back():
    from mcdf import testing

    for metric, minor in (("relsdf3", 6), ("relsdf", 6), ("relsdf2", 4), ("relsdf1", 0)):
        image = mcdf.encode(testing.smiley(64), size=32, outline_metric=metric)
        data = encode_bytes(image)
        assert split(data)[0][1][:2] == bytes([1, minor]), metric
        back = decode_bytes(data)
        assert back.params.outline_metric == image.params.outline_metric
        assert np.array_equal(back.outline, image.outline)


@pytest.mark.parametrize("length", [0, 27, 29])
def test_parm_length(good, length):
    rejects(join(replace(split(good), b"PARM", (parm() + b"\x00")[:length])), "PARM chunk must be 28 bytes")


def test_parm_values_are_float32(good):
    data = join(replace(split(good), b"PARM", parm(cutoff=0.35, metric=1)))
    p = decode_bytes(data).params
    assert p.outline_metric == "df"
    assert p.cutoff == float(np.float32(0.35))
    assert p.outline_colour == (1, 2, 3, 255)


def test_reserved_bytes_are_ignored(good):
    chunks = split(good)
    chunks = replace(chunks, b"PARM", parm()[:1] + b"\xff\xff\xff" + parm()[4:])
    clut = dict(chunks)[b"CLUT"]
    chunks = replace(chunks, b"CLUT", clut[:2] + b"\xff\xff" + clut[4:])
    chunks = [(t, d[:5] + b"\xff\xff\xff" + d[8:] if t == b"CHAN" else d) for t, d in chunks]
    assert_same_image(decode_bytes(good), decode_bytes(join(chunks)))


# --------------------------------------------------------------------------- CLUT


@pytest.mark.parametrize(
    "body, fragment",
    [
        (b"\x01", "CLUT chunk too short"),
        (struct.pack("<HH", 0, 0), "CLUT must hold 1 to 256 colours, declares 0"),
        (struct.pack("<HH", 257, 0) + bytes(4 * 257), "declares 257"),
        (struct.pack("<HH", 4, 0) + bytes(15), "CLUT declares 4 colours but holds 15 bytes"),
        (struct.pack("<HH", 4, 0) + bytes(17), "holds 17 bytes"),
    ],
)
def test_bad_clut(good, body, fragment):
    rejects(join(replace(split(good), b"CLUT", body)), fragment)


def test_index_past_the_lut(good):
    image = make_image()
    indices = image.region_indices[3].copy()
    indices[-1, -1] = 4  # the LUT holds 4 colours
    body = chan_header(3, 4) + indices.tobytes()
    data = join(replace(split(good), b"CHAN", body, where=lambda d: d[:2] == b"\x03\x04"))
    rejects(data, "index channel refers to colour 4, CLUT holds 4")


def test_full_lut_of_256_colours():
    image = make_image()
    image.lut = np.arange(256 * 4, dtype=np.uint32).astype(np.uint8).reshape(256, 4)
    image.region_indices[0, 0, 0] = 255
    assert_same_image(image, decode_bytes(encode_bytes(image)))


# --------------------------------------------------------------------------- CHAN


@pytest.mark.parametrize(
    "header, fragment",
    [
        (chan_header(4, 1), "unknown channel semantic"),
        (chan_header(0, 0), "unknown channel semantic"),
        (chan_header(1, 1), "outline channel must use slot 0"),
        (chan_header(2, 0), "region slot must be 1..4"),
        (chan_header(3, 5), "region slot must be 1..4"),
        (chan_header(2, 1, sample_type=0), "unknown sample type 0"),
        (chan_header(2, 1, sample_type=3), "unknown sample type 3"),
        (chan_header(2, 1, sample_type=4), "unknown sample type 4"),
        (chan_header(3, 1, sample_type=2), "index channels must use sample type 1"),
        (chan_header(2, 1, filt=2), "unknown filter 2"),
        (chan_header(2, 1, encoding=2), "unknown encoding 2"),
    ],
)
def test_bad_chan_header(good, header, fragment):
    chunks = split(good)
    data = join(chunks[:3] + [(b"CHAN", header + bytes(35 * 2))] + chunks[3:])
    rejects(data, fragment)


@pytest.mark.parametrize("length", [0, 7])
def test_chan_too_short(good, length):
    chunks = split(good)
    rejects(join(chunks[:3] + [(b"CHAN", chan_header(2, 1)[:length])] + chunks[3:]), "CHAN chunk too short")


@pytest.mark.parametrize("size", [0, 34, 36, 70])
def test_raw_channel_of_the_wrong_size(good, size):
    data = join(replace(split(good), b"CHAN", chan_header(2, 1) + bytes(size), where=lambda d: d[:2] == b"\x02\x01"))
    rejects(data, f"holds {size} bytes of samples, 7x5 needs 35")


def test_u16_channel_sizes(good):
    data = join(replace(split(good), b"CHAN", chan_header(1, 0, 2) + bytes(35), where=lambda d: d[0] == 1))
    rejects(data, "holds 35 bytes of samples, 7x5 needs 70")


@pytest.mark.parametrize(
    "stream, fragment",
    [
        (zlib.compress(bytes(35 * 1000)), "does not inflate to exactly 35 bytes"),
        (zlib.compress(bytes(36)), "holds 36 bytes of samples, 7x5 needs 35"),
        (zlib.compress(bytes(34)), "holds 34 bytes of samples"),
        (zlib.compress(bytes(35))[:-3], "does not inflate to exactly 35 bytes"),  # stream cut short
        (zlib.compress(bytes(35)) + b"junk", "does not inflate to exactly 35 bytes"),  # data after the stream
        (b"\x78\x9c" + bytes(10), "corrupt zlib stream"),
        (b"not zlib at all", "corrupt zlib stream"),
        (zlib.compress(bytes(35))[:-1] + b"\x00", "corrupt zlib stream"),  # Adler-32 wrong
        (b"", "does not inflate"),
    ],
    ids=["bomb", "one-too-many", "short", "cut", "trailing", "corrupt", "garbage", "adler", "empty"],
)
def test_bad_zlib_streams(good, stream, fragment):
    body = chan_header(2, 1, encoding=mc.ENCODING_ZLIB) + stream
    rejects(join(replace(split(good), b"CHAN", body, where=lambda d: d[:2] == b"\x02\x01")), fragment)


def test_zlib_bomb_is_inflated_with_a_cap(good):
    """A 64 MiB stream of zeros squeezed into ~64 KiB must not be inflated past the expected size."""
    body = chan_header(2, 1, encoding=mc.ENCODING_ZLIB) + zlib.compress(bytes(1 << 26), 9)
    data = join(replace(split(good), b"CHAN", body, where=lambda d: d[:2] == b"\x02\x01"))
    tracemalloc.start()
    try:
        rejects(data, "does not inflate to exactly 35 bytes")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 4 << 20


@pytest.mark.parametrize("key", [(1, 0)] + [(2, k) for k in range(1, 5)] + [(3, k) for k in range(1, 5)])
def test_missing_required_channel(good, key):
    chunks = [(t, d) for t, d in split(good) if not (t == b"CHAN" and (d[0], d[1]) == key)]
    rejects(join(chunks), f"missing channels (semantic, slot): [{key}]")


def test_outline_present_with_metric_none(good):
    rejects(join(replace(split(good), b"PARM", parm(metric=0))), "outline channel present but PARM says outline metric 'none'")


def test_region_fields_must_share_one_sample_type(good):
    body = chan_header(2, 2, sample_type=2) + bytes(70)
    rejects(join(replace(split(good), b"CHAN", body, where=lambda d: d[:2] == b"\x02\x02")), "share one sample type")


# --------------------------------------------------------------------------- iNFO


@pytest.mark.parametrize(
    "body",
    [
        b"not json",
        b"\xff\xfe{}",  # not UTF-8
        "\ufeff{}".encode(),  # a BOM is not JSON
        b'{"a": NaN}',
        b'{"a": Infinity}',
        b"[" * 100_000,  # nesting deep enough to exhaust the parser's recursion
        b'{"a": 1} trailing',
    ],
    ids=["text", "utf16", "bom", "nan", "infinity", "deep", "trailing"],
)
def test_info_that_is_not_json(good, body):
    rejects(join(replace(split(good), b"iNFO", body)), "iNFO chunk is not UTF-8 JSON")


@pytest.mark.parametrize(
    "body",
    [
        b'{"a": 1' + b"0" * 400 + b"}",  # 10^400 written out: beyond binary64, as 1e400 is
        b'{"a": 1e400}',
        b'{"a": -2e308}',
        b'{"a": 0.' + b"1" * 70 + b"}",  # a number token of more than 64 characters
        b'{"a": 1, "a": 2}',  # duplicate member names
        b'{"a": {"b": 1, "b": 1}}',  # ... at any depth
        b'{"a": "x", "\\u0061": "y"}',  # the same name after unescaping
        b'{"a": ' + b"[" * 64 + b"]" * 64 + b"}",  # 65 levels of nesting
    ],
    ids=["long-integer", "1e400", "-2e308", "long-token", "duplicate", "nested-duplicate", "escaped-duplicate", "depth-65"],
)
def test_info_rules(good, body):
    """spec #chunk-info: numbers within binary64 and 64 characters, unique member names, 64 levels."""
    rejects(join(replace(split(good), b"iNFO", body)), "iNFO chunk is not UTF-8 JSON")


@pytest.mark.parametrize("body", [b'{"a": 1e-400, "b": 1.7976931348623157e308, "c": 9007199254740993}',
                                  b'{"a": ' + b"[" * 63 + b"]" * 63 + b"}"])
def test_info_within_the_rules(good, body):
    assert isinstance(decode_bytes(join(replace(split(good), b"iNFO", body))).info["a"], (float, list))


@pytest.mark.parametrize("body", [b"[1, 2]", b'"text"', b"3", b"null"])
def test_info_must_be_an_object(good, body):
    rejects(join(replace(split(good), b"iNFO", body)), "iNFO chunk must hold a JSON object")


def test_info_size_limit(good):
    text = json.dumps({"x": "a" * (mc.MAX_INFO_BYTES - 9)}).encode()
    assert len(text) == mc.MAX_INFO_BYTES
    assert decode_bytes(join(replace(split(good), b"iNFO", text))).info["x"].startswith("aaa")
    text = json.dumps({"x": "a" * (mc.MAX_INFO_BYTES - 8)}).encode()
    rejects(join(replace(split(good), b"iNFO", text)), f"iNFO chunk larger than {mc.MAX_INFO_BYTES} bytes")


# --------------------------------------------------------------------------- files


def test_read_mcdf_names_the_file(tmp_path, good):
    path = tmp_path / "broken.mcdf"
    path.write_bytes(good[:-5])
    with pytest.raises(mcdf.McdfFormatError) as info:
        mcdf.read_mcdf(path)
    assert str(info.value).startswith(f"{path}: truncated")


def test_file_size_limit(tmp_path, good, monkeypatch):
    monkeypatch.setattr(mc, "MAX_FILE_BYTES", len(good) - 1)
    rejects(good, "exceed the file size limit")
    path = tmp_path / "big.mcdf"
    path.write_bytes(good)
    with pytest.raises(mcdf.McdfFormatError, match=re.escape(f"{path}: file of {len(good)} bytes exceeds the limit")):
        mcdf.read_mcdf(path)
    monkeypatch.setattr(mc, "MAX_FILE_BYTES", len(good))
    decode_bytes(good)


def test_read_mcdf_of_a_missing_file(tmp_path):
    path = tmp_path / "absent.mcdf"
    with pytest.raises(mcdf.McdfFormatError, match=re.escape(f"{path}: cannot read")):
        mcdf.read_mcdf(path)


def test_read_mcdf_of_a_folder(tmp_path):
    with pytest.raises(mcdf.McdfFormatError, match="cannot read"):
        mcdf.read_mcdf(tmp_path)


def test_format_error_is_a_value_error():
    assert issubclass(mcdf.McdfFormatError, ValueError)
    assert issubclass(mcdf.McdfFormatError, mcdf.McdfError)


# --------------------------------------------------------------------------- the spec and the module agree


def test_spec_anchors_cited_by_the_module_exist():
    source = Path(mc.__file__).read_text()
    cited = set(re.findall(r"# spec: #([a-z0-9-]+)", source))
    assert {"signature", "limits", "chunk-head", "chunk-parm", "chunk-clut", "chunk-chan", "filters"} <= cited
    anchors = set(re.findall(r'<a id="([a-z0-9-]+)"></a>', SPEC.read_text()))
    assert cited | {"conformance-reader", "required-channels", "rendering"} <= anchors


def test_spec_limits_match_the_module():
    text = SPEC.read_text()
    for name in ("MAX_DIMENSION", "MAX_SOURCE_DIMENSION", "MAX_PIXELS", "MAX_CHUNKS", "MAX_INFO_BYTES", "MAX_FILE_BYTES"):
        row = re.search(rf"^\| `{name}` \| ([0-9 ]+) \|", text, re.M)
        assert row, f"{name} missing from the limits table"
        assert int(row.group(1).replace(" ", "")) == getattr(mc, name), name


def test_spec_signature_matches_the_module():
    assert "`8D 4D 43 44 46 0D 0A 1A 0A`" in SPEC.read_text()
    assert mc.SIGNATURE == bytes.fromhex("8D 4D 43 44 46 0D 0A 1A 0A")
