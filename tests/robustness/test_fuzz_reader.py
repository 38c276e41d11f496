"""Fuzzing the ``.mcdf`` reader (``formats/mcdf_container.py``) with Hypothesis.

Valid seed files are mutated structurally (chunks removed, duplicated, reordered, inserted;
header, parameter and channel fields set to hostile values; channel payloads re-inflated,
changed and re-deflated; lengths and CRCs made wrong) and byte by byte (bit flips,
insertions, deletions, truncation). Structural mutations recompute every CRC unless the
mutation is "wrong CRC", so they reach the parser behind the CRC check.

Every input must either read, and then pass :meth:`McdfImage.validate`, render at 16x16,
write back to a file that reads the same and print as ``mcdf inspect`` does, or raise :class:`mcdf.McdfFormatError`
naming the file: nothing else, in under :data:`MAX_SECONDS` and :data:`MAX_BYTES` of
traced memory per case.

Budget: ``MCDF_FUZZ_CASES`` cases (default :data:`CI_CASES`), derandomized so CI runs are
reproducible; ``MCDF_FUZZ_SEED`` picks another sequence for longer runs, and
``MCDF_FUZZ_REPORT=FILE`` writes the tallies as JSON. ``python benchmarks/fuzz.py --cases N``
sets them and prints a summary.
"""

from __future__ import annotations

import json
import os
import re
import struct
import time
import tracemalloc
import zlib
from collections import Counter
from functools import lru_cache

import numpy as np
from hypothesis import HealthCheck, given, note, seed, settings
from hypothesis import strategies as st

import mcdf
from mcdf.formats import mcdf_container as mc
from mcdf.describe import describe, format_description
from mcdf.model import McdfImage, RenderParameters

CI_CASES = 4000
CASES = int(os.environ.get("MCDF_FUZZ_CASES", CI_CASES))
SEED = os.environ.get("MCDF_FUZZ_SEED")
REPORT = os.environ.get("MCDF_FUZZ_REPORT")
MAX_SECONDS = 1.0
MAX_BYTES = 64 << 20
NAME = "fuzz.mcdf"

#: What the cases did, for the report (module-level so benchmarks/fuzz.py can read it too).
TALLY: Counter = Counter()
REJECTIONS: Counter = Counter()
WORST = {"seconds": 0.0, "peak_bytes": 0}


# --------------------------------------------------------------------------- seed files


def _image(width, height, *, bits=8, outline=True, outline_bits=None, n_colours=4, seed_=0, info=None):
    rng = np.random.default_rng(seed_)
    dtype = np.uint8 if bits == 8 else np.uint16
    o_dtype = dtype if outline_bits is None else (np.uint8 if outline_bits == 8 else np.uint16)
    lut = rng.integers(0, 256, (n_colours, 4)).astype(np.uint8)
    return McdfImage(
        region_fields=rng.integers(0, np.iinfo(dtype).max, (4, height, width), endpoint=True).astype(dtype),
        region_indices=rng.integers(0, n_colours, (4, height, width)).astype(np.uint8),
        lut=lut,
        params=RenderParameters(outline_metric="relsdf" if outline else "none", outline_colour=(9, 8, 7, 255)),
        outline=rng.integers(0, np.iinfo(o_dtype).max, (height, width), endpoint=True).astype(o_dtype)
        if outline else None,
        source_size=(3 * width, 3 * height),
        info={"encoder": "fuzz", "note": "ünïcödé"} if info is None else info,
    )


@lru_cache(maxsize=1)
def seeds() -> tuple[bytes, ...]:
    """Small valid files covering both sample types, encodings and filters, with and without outline."""
    from mcdf import testing

    files = [
        mc.encode_bytes(_image(7, 5)),
        mc.encode_bytes(_image(6, 4, bits=16, outline=False, seed_=1), compress=False),
        mc.encode_bytes(_image(5, 9, bits=16, outline_bits=8, n_colours=2, seed_=2, info={})),
        mc.encode_bytes(_image(3, 3, n_colours=1, seed_=3), compress=False),
        mc.encode_bytes(mcdf.encode(testing.smiley(48), size=16)),
    ]
    # An unknown ancillary chunk in the middle, which a reader must skip.
    parts = split(files[0])
    parts.insert(3, (b"zzZz", b"private ancillary data"))
    files.append(join(parts))
    return tuple(files)


def split(data: bytes) -> list[tuple[bytes, bytes]]:
    """The (type, data) chunks of a well-formed file."""
    pos, out = len(mc.SIGNATURE), []
    while pos < len(data):
        (length,) = struct.unpack_from("<I", data, pos)
        out.append((bytes(data[pos + 4 : pos + 8]), bytes(data[pos + 8 : pos + 8 + length])))
        pos += 12 + length
    return out


def join(chunks) -> bytes:
    return mc.SIGNATURE + b"".join(mc._chunk(t, d) for t, d in chunks)


@lru_cache(maxsize=1)
def zlib_bomb() -> bytes:
    """8 MiB of zeros deflated to about 8 KiB."""
    return zlib.compress(bytes(8 << 20), 9)


# --------------------------------------------------------------------------- mutations

U32_VALUES = (0, 1, 2, 3, 4, 5, 7, 8, 255, 256, 4096, 16384, 16385, 65535, 65536, 1 << 20, (1 << 20) + 1,
              (1 << 25), (1 << 31) - 1, 1 << 31, (1 << 32) - 1)
U8_VALUES = (0, 1, 2, 3, 4, 5, 127, 128, 254, 255)
F32_VALUES = (float("nan"), float("inf"), float("-inf"), 0.0, -0.0, -1.0, 0.5, 1.0, 1.0000001, 2.0, 1e-45, 1e38,
              3.4e38)
#: (offset, format, values) of every field a structural mutation may set, per chunk type.
FIELDS = {
    b"HEAD": [(0, "<B", U8_VALUES), (1, "<B", U8_VALUES), (2, "<H", (0, 1, 0x8000, 0xFFFF))]
    + [(off, "<I", U32_VALUES) for off in (4, 8, 12, 16)],
    b"PARM": [(0, "<B", U8_VALUES)] + [(off, "<f", F32_VALUES) for off in (4, 8, 12, 16, 20)]
    + [(off, "<B", U8_VALUES) for off in range(24, 28)],
    b"CLUT": [(0, "<H", (0, 1, 2, 3, 4, 5, 255, 256, 257, 0xFFFF)), (2, "<H", (0, 1, 0xFFFF))],
    b"CHAN": [(off, "<B", U8_VALUES) for off in range(0, 8)],
}
NEW_TYPES = (b"XXXX", b"Xxxx", b"HEAd", b"hEAD", b"cHAN", b"Chan", b"tEXt", b"zzzz", b"iNFO", b"DONE", b"HEAD",
             b"PARM", b"CLUT", b"CHAN", b"aBCD", b"HE\x00D", b"1234", b"HE D", b"\xc8EAD")
INFO_BODIES = (b"{}", b"[]", b'"text"', b"null", b"\xff\xfe{}", b"NaN", b'{"a": NaN}', b'{"a": Infinity}',
               b'{"a": 1e999}', b'{"a": -1e999}', b"[" * 50000 + b"]" * 50000, b'{"a": ' + b"1" * 5000 + b"}",
               b'{"a": "\\ud800"}', b'{"a": 1', b"{}" + b" " * 10, b"{} x", b'{"' + b"k" * (1 << 20) + b'": 1}')


@st.composite
def payload_edit(draw, raw: bytes) -> tuple[bytes, str]:
    """One edit of a byte string: flip, set, insert, delete, truncate or extend."""
    kind = draw(st.sampled_from(("flip", "set", "insert", "delete", "truncate", "extend")))
    n = len(raw)
    pos = draw(st.integers(0, max(n - 1, 0)))
    if kind == "flip" and n:
        bit = draw(st.integers(0, 7))
        return raw[:pos] + bytes([raw[pos] ^ (1 << bit)]) + raw[pos + 1 :], f"flip byte {pos} bit {bit}"
    if kind == "set" and n:
        value = draw(st.sampled_from(U8_VALUES))
        return raw[:pos] + bytes([value]) + raw[pos + 1 :], f"set byte {pos} to {value}"
    if kind == "insert":
        extra = draw(st.binary(min_size=1, max_size=16))
        return raw[:pos] + extra + raw[pos:], f"insert {extra!r} at {pos}"
    if kind == "delete" and n:
        k = draw(st.integers(1, 16))
        return raw[:pos] + raw[pos + k :], f"delete {k} bytes at {pos}"
    if kind == "truncate":
        return raw[:pos], f"truncate to {pos}"
    extra = draw(st.binary(min_size=1, max_size=64))
    return raw + extra, f"append {len(extra)} bytes"


@st.composite
def chunk_mutation(draw, chunks: list[list]) -> str:
    """Mutate ``chunks`` (a list of [type, data, crc override, length override]) in place."""
    kind = draw(st.sampled_from(("remove", "duplicate", "move", "edit", "field", "field", "field", "recompress",
                                 "recompress", "bomb", "garbage_zlib", "insert", "wrong_crc", "length", "retype",
                                 "info")))
    i = draw(st.integers(0, len(chunks) - 1)) if chunks else 0
    if not chunks:
        kind = "insert"
    if kind == "remove":
        removed = chunks.pop(i)
        return f"remove chunk {i} ({removed[0]!r})"
    if kind == "duplicate":
        j = draw(st.integers(0, len(chunks)))
        chunks.insert(j, list(chunks[i]))
        return f"duplicate chunk {i} at {j}"
    if kind == "move":
        j = draw(st.integers(0, len(chunks) - 1))
        chunks.insert(j, chunks.pop(i))
        return f"move chunk {i} to {j}"
    if kind == "edit":
        chunks[i][1], what = draw(payload_edit(chunks[i][1]))
        return f"chunk {i} ({chunks[i][0]!r}): {what}, CRC recomputed"
    if kind == "field":
        fields = FIELDS.get(chunks[i][0])
        if fields:
            offset, fmt, values = draw(st.sampled_from(fields))
            value = draw(st.sampled_from(values))
            body = bytearray(chunks[i][1])
            if offset + struct.calcsize(fmt) <= len(body):
                struct.pack_into(fmt, body, offset, value)
                chunks[i][1] = bytes(body)
                return f"chunk {i} ({chunks[i][0]!r}): field at {offset} = {value!r}, CRC recomputed"
        kind = "recompress"
    if kind in ("recompress", "bomb", "garbage_zlib"):
        chans = [k for k, c in enumerate(chunks) if c[0] == b"CHAN" and len(c[1]) >= 8]
        if not chans:
            return "no CHAN to change"
        i = draw(st.sampled_from(chans))
        header, payload = chunks[i][1][:8], chunks[i][1][8:]
        if kind == "bomb":
            chunks[i][1] = header[:3] + b"\x01" + header[4:] + zlib_bomb()
            return f"chunk {i} (CHAN): 8 MiB zlib bomb"
        if kind == "garbage_zlib":
            choice = draw(st.sampled_from(("random", "trailing", "truncated", "empty", "two_streams")))
            good = zlib.compress(_inflated(payload) if header[3] == 1 else payload)
            garbage = {"random": draw(st.binary(min_size=0, max_size=64)), "trailing": good + b"junk",
                       "truncated": good[: len(good) // 2], "empty": b"", "two_streams": good + good}[choice]
            chunks[i][1] = header[:3] + b"\x01" + header[4:] + garbage
            return f"chunk {i} (CHAN): zlib payload {choice}"
        raw = _inflated(payload) if header[3] == 1 else payload
        raw, what = draw(payload_edit(raw))
        chunks[i][1] = header + (zlib.compress(raw) if header[3] == 1 else raw)
        return f"chunk {i} (CHAN): samples {what}, re-deflated, CRC recomputed"
    if kind == "insert":
        new_type = draw(st.sampled_from(NEW_TYPES))
        body = draw(st.sampled_from(INFO_BODIES)) if new_type == b"iNFO" else draw(st.binary(max_size=64))
        j = draw(st.integers(0, len(chunks)))
        chunks.insert(j, [new_type, body, None, None])
        return f"insert {new_type!r} chunk of {len(body)} bytes at {j}"
    if kind == "wrong_crc":
        bit = draw(st.integers(0, 31))
        chunks[i][2] = bit
        return f"chunk {i} ({chunks[i][0]!r}): CRC bit {bit} flipped"
    if kind == "length":
        value = draw(st.sampled_from(("+1", "-1", 0, 1 << 31, (1 << 32) - 1, 1 << 30)))
        n = len(chunks[i][1])
        chunks[i][3] = {"+1": n + 1, "-1": max(n - 1, 0)}.get(value, value)
        return f"chunk {i} ({chunks[i][0]!r}): declared length {chunks[i][3]}"
    if kind == "retype":
        new_type = draw(st.sampled_from(NEW_TYPES))
        old, chunks[i][0] = chunks[i][0], new_type
        return f"chunk {i}: type {old!r} -> {new_type!r}"
    body = draw(st.sampled_from(INFO_BODIES))
    infos = [k for k, c in enumerate(chunks) if c[0] == b"iNFO"]
    if infos:
        chunks[infos[0]][1] = body
    else:
        chunks.insert(max(len(chunks) - 1, 0), [b"iNFO", body, None, None])
    return f"iNFO body {body[:20]!r}... ({len(body)} bytes)"


def _inflated(payload: bytes) -> bytes:
    try:
        return zlib.decompressobj().decompress(payload, 1 << 20)
    except zlib.error:  # an earlier mutation broke the stream: edit its bytes instead
        return payload


def serialise(chunks: list[list]) -> bytes:
    out = [mc.SIGNATURE]
    for chunk_type, body, crc_bit, length in chunks:
        crc = zlib.crc32(body, zlib.crc32(chunk_type))
        if crc_bit is not None:
            crc ^= 1 << crc_bit
        out.append(struct.pack("<I", len(body) if length is None else length) + chunk_type + body
                   + struct.pack("<I", crc))
    return b"".join(out)


@st.composite
def hostile_files(draw) -> bytes:
    """A seed file after 0-3 structural mutations (CRCs recomputed) and 0-2 byte-level ones."""
    index = draw(st.integers(0, len(seeds()) - 1))
    chunks = [[t, d, None, None] for t, d in split(seeds()[index])]
    steps = [f"seed {index}"]
    for _ in range(draw(st.integers(0, 3))):
        steps.append(draw(chunk_mutation(chunks)))
    data = serialise(chunks)
    for _ in range(draw(st.sampled_from((0, 0, 0, 1, 2)))):  # mostly none: CRCs stay right
        keep = draw(st.sampled_from((len(mc.SIGNATURE),) * 4 + (0,)))  # mostly past the signature
        edited, what = draw(payload_edit(data[keep:]))
        data = data[:keep] + edited
        steps.append(f"file after byte {keep}: {what}")
    note("; ".join(steps))
    return data


# --------------------------------------------------------------------------- the oracle


class TooSlow(AssertionError):
    """A case ran past :data:`MAX_SECONDS`."""


def check_one(data: bytes) -> str:
    """Read ``data``; return 'read' or 'rejected', raise AssertionError (or the bug) otherwise."""
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        try:
            image = mc.decode_bytes(data, name=NAME)
        except mcdf.McdfFormatError as exc:
            message = str(exc)
            assert message.startswith(f"{NAME}: ") and "\n" not in message, message
            REJECTIONS[re.sub(r"\d+", "N", message[len(NAME) + 2 :])[:70]] += 1
            outcome = "rejected"
        else:
            image.validate()
            pixels = mcdf.render(image, width=16, height=16)
            assert pixels.shape == (16, 16, 4) and pixels.dtype == np.uint8
            again = mc.decode_bytes(mc.encode_bytes(image), name=NAME)
            for a, b in ((image.region_fields, again.region_fields), (image.region_indices, again.region_indices),
                         (image.lut, again.lut)):
                np.testing.assert_array_equal(a, b)
            assert again.params == image.params and again.info == image.info
            facts = describe(image, file_bytes=len(data), path=NAME)  # what `mcdf inspect` prints
            format_description(facts).encode("utf-8")
            json.dumps(facts, allow_nan=False).encode("utf-8")
            outcome = "read"
        seconds = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    WORST["seconds"] = max(WORST["seconds"], seconds)
    WORST["peak_bytes"] = max(WORST["peak_bytes"], peak)
    if seconds >= MAX_SECONDS:
        raise TooSlow(f"case took {seconds:.2f} s")
    assert peak < MAX_BYTES, f"case peaked at {peak / 2**20:.1f} MiB"
    return outcome


def _fuzz_settings(test):
    test = settings(max_examples=CASES, deadline=None, derandomize=SEED is None, database=None,
                    suppress_health_check=list(HealthCheck), print_blob=True)(test)
    return seed(int(SEED))(test) if SEED is not None else test


@_fuzz_settings
@given(hostile_files())
def test_hostile_mcdf_files_read_or_raise_the_format_error(data):
    TALLY["cases"] += 1
    try:
        try:
            outcome = check_one(data)
        except TooSlow:  # once more: a pause of a loaded machine is not the reader's
            outcome = check_one(data)
        TALLY[outcome] += 1
    except BaseException:
        TALLY["failures"] += 1
        raise


def test_seeds_read_and_the_report():
    """Every seed is valid (else the fuzzing proves little); with MCDF_FUZZ_REPORT, write the tallies."""
    for data in seeds():
        assert check_one(data) == "read"
    if REPORT:
        write_report(REPORT)


def write_report(path) -> dict:
    report = {"cases": TALLY["cases"], "read": TALLY["read"], "rejected": TALLY["rejected"],
              "failures": TALLY["failures"], "max_seconds": round(WORST["seconds"], 4),
              "max_peak_mib": round(WORST["peak_bytes"] / 2**20, 2), "seed": SEED or "derandomized",
              "rejections": dict(REJECTIONS.most_common())}
    with open(path, "w", encoding="utf-8") as f:
        json.dump(report, f, indent=1)
    return report
