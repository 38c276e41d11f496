"""Reader and writer for the ``.mcdf`` container, version 1 (``spec/mcdf-v1.md``).

The layout is PNG-like: a 9-byte signature, then chunks of
``u32 length | 4-byte type | data | u32 CRC-32(type + data)``, all little-endian.
Comments cite the spec's anchors (``# spec: #chunk-head``).

The reader trusts nothing: every length is checked against what is left of the
file and against :data:`MAX_PIXELS` before anything is allocated, every chunk's
CRC is verified, compressed channels are inflated with an output cap, and any
problem raises :class:`~mcdf.errors.McdfFormatError` naming the chunk.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from pathlib import Path

import numpy as np

from mcdf.atomic import atomic_write_bytes
from mcdf.errors import McdfFormatError
from mcdf.model import (
    MAX_FRAME_NAME_BYTES,
    MAX_FRAMES,
    N_REGION_IDS,
    OUTLINE_METRICS,
    Frame,
    McdfImage,
    RenderParameters,
    frame_table_problem,
)

# spec: #signature
SIGNATURE = b"\x8dMCDF\r\n\x1a\n"
VERSION_MAJOR = 1
#: Minor version written when a file needs nothing newer than 1.0 (spec: #versioning-rules).
VERSION_MINOR = 0
#: Minor version that added the ancillary oIDX chunk (outline colours).
VERSION_MINOR_OIDX = 1
#: Minor version that added the ancillary fRMS chunk (a sprite sheet's frame table).
VERSION_MINOR_FRMS = 2
#: HEAD.version_minor of a file whose outline metric is RelSDF 2 (code 4, spec 1.4).
VERSION_MINOR_RELSDF2 = 4
#: HEAD.version_minor of a file with the ancillary cRNR chunk (corner channels, spec 1.5).
VERSION_MINOR_CRNR = 5
#: HEAD.version_minor of a file whose outline metric is RelSDF 3 (code 5, spec 1.6).
VERSION_MINOR_RELSDF3 = 6
#: HEAD.version_minor of a RelSDF 3 file with corner channels (spec 1.7): they are in an sCRN
#: chunk, which holds the strokes' corners too (outline mode, spec #outline-corners).
VERSION_MINOR_STROKE_CORNERS = 7

# spec: #limits
MAX_DIMENSION = 16384
#: Largest source width or height HEAD may record (0 means unknown).
MAX_SOURCE_DIMENSION = 1 << 20
#: Default cap on texels per channel, checked from the header before allocation.
MAX_PIXELS = 1 << 25
MAX_INFO_BYTES = 1 << 20
#: Most chunks in a file, HEAD and DONE included.
MAX_CHUNKS = 64
MAX_FILE_BYTES = 1 << 30

# spec: #chunk-chan (semantic codes)
SEMANTIC_OUTLINE = 1
SEMANTIC_REGION_FIELD = 2
SEMANTIC_REGION_INDEX = 3
SEMANTIC_OUTLINE_INDEX = 4  # only in an oIDX chunk (spec: #chunk-oidx)
SEMANTIC_CORNERS = 5  # only in a cRNR chunk: two planes, K1 then K2 (spec: #chunk-crnr)
SAMPLE_TYPES = {1: np.dtype("<u1"), 2: np.dtype("<u2")}
ENCODING_RAW, ENCODING_ZLIB = 0, 1
FILTER_NONE, FILTER_SUB = 0, 1

_HEAD = struct.Struct("<BBHIIII")  # spec: #chunk-head (20 bytes)
_PARM = struct.Struct("<B3xfffff4B")  # spec: #chunk-parm (28 bytes)
_CLUT_HEADER = struct.Struct("<HH")  # spec: #chunk-clut
_CHAN_HEADER = struct.Struct("<BBBBB3x")  # spec: #chunk-chan (8 bytes)
_FRMS_HEADER = struct.Struct("<HH")  # spec: #chunk-frms: count, padding
_FRMS_RECORD = struct.Struct("<IIIIIIfH")  # x, y, width, height, source w, h, cutoff, name length (30 bytes)

_KNOWN_CRITICAL = (b"HEAD", b"PARM", b"CLUT", b"CHAN", b"DONE")


def is_critical(chunk_type: bytes) -> bool:
    """Bit 5 of the first type byte clear (upper-case letter) marks a critical chunk."""
    return not chunk_type[0] & 0x20


def accept(prefix: bytes) -> bool:
    """True if ``prefix`` starts with the ``.mcdf`` signature (cheap format sniffing)."""
    return prefix[: len(SIGNATURE)] == SIGNATURE


# --------------------------------------------------------------------------- writing


def _chunk(chunk_type: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(data, zlib.crc32(chunk_type))
    return struct.pack("<I", len(data)) + chunk_type + data + struct.pack("<I", crc)


def _filter_sub(samples: np.ndarray) -> np.ndarray:
    # spec: #filters. Differences along rows, modulo 2^bits, so smooth fields deflate well.
    out = samples.copy()
    out[:, 1:] = samples[:, 1:] - samples[:, :-1]  # unsigned arithmetic wraps
    return out


def _unfilter_sub(filtered: np.ndarray) -> np.ndarray:
    return np.cumsum(filtered, axis=1, dtype=filtered.dtype)


def _channel_chunk(semantic: int, slot: int, samples: np.ndarray, compress: bool, chunk_type: bytes | None = None) -> bytes:
    sample_type = 1 if samples.dtype == np.uint8 else 2
    filt = FILTER_SUB if semantic in (SEMANTIC_OUTLINE, SEMANTIC_REGION_FIELD, SEMANTIC_CORNERS) else FILTER_NONE
    filtered = _filter_sub(samples) if filt == FILTER_SUB else samples
    payload = np.ascontiguousarray(filtered, dtype=SAMPLE_TYPES[sample_type]).tobytes()
    encoding = ENCODING_RAW
    if compress:
        payload = zlib.compress(payload, 6)  # level 9 is 3x slower for about 1 % smaller files
        encoding = ENCODING_ZLIB
    chunk_type = chunk_type or {SEMANTIC_OUTLINE_INDEX: b"oIDX", SEMANTIC_CORNERS: b"cRNR"}.get(semantic, b"CHAN")
    return _chunk(chunk_type, _CHAN_HEADER.pack(semantic, slot, sample_type, encoding, filt) + payload)


def frames_chunk_data(frames, padding: int) -> bytes:
    """The data of an ``fRMS`` chunk (spec: #chunk-frms) for a valid frame table."""
    parts = [_FRMS_HEADER.pack(len(frames), padding)]
    for f in frames:
        name = f.name.encode("utf-8")
        parts.append(_FRMS_RECORD.pack(f.x, f.y, f.width, f.height, f.source_width, f.source_height, f.cutoff,
                                       len(name)) + name)
    return b"".join(parts)


def minor_version(image: McdfImage) -> int:
    """HEAD.version_minor of ``image``: the lowest version whose features it uses (spec #versioning-rules)."""
    minor = VERSION_MINOR_FRMS if image.frames else VERSION_MINOR if image.outline_indices is None else VERSION_MINOR_OIDX
    if image.params.outline_metric == "relsdf2":
        minor = max(minor, VERSION_MINOR_RELSDF2)
    if image.corners is not None:
        minor = max(minor, VERSION_MINOR_CRNR)
    if image.params.outline_metric == "relsdf3":
        minor = max(minor, VERSION_MINOR_RELSDF3 if image.corners is None else VERSION_MINOR_STROKE_CORNERS)
    return minor


def encode_bytes(image: McdfImage, *, compress: bool = True) -> bytes:
    """Serialise ``image`` to ``.mcdf`` bytes. Deterministic: same image, same bytes."""
    image.validate()
    p = image.params
    parts = [SIGNATURE]
    sw, sh = image.source_size
    minor = minor_version(image)
    parts.append(_chunk(b"HEAD", _HEAD.pack(VERSION_MAJOR, minor, 0, image.width, image.height, sw, sh)))
    parts.append(
        _chunk(
            b"PARM",
            _PARM.pack(
                OUTLINE_METRICS.index(p.outline_metric),
                p.relsdf_base,
                p.relsdf_rate,
                p.outline_spread,
                p.region_spread,
                p.cutoff,
                *p.outline_colour,
            ),
        )
    )
    parts.append(_chunk(b"CLUT", _CLUT_HEADER.pack(len(image.lut), 0) + image.lut.tobytes()))
    if image.outline is not None:
        parts.append(_channel_chunk(SEMANTIC_OUTLINE, 0, image.outline, compress))
    for k in range(N_REGION_IDS):
        parts.append(_channel_chunk(SEMANTIC_REGION_FIELD, k + 1, image.region_fields[k], compress))
    for k in range(N_REGION_IDS):
        parts.append(_channel_chunk(SEMANTIC_REGION_INDEX, k + 1, image.region_indices[k], compress))
    if image.outline_indices is not None:
        parts.append(_channel_chunk(SEMANTIC_OUTLINE_INDEX, 0, image.outline_indices, compress))
    if image.corners is not None:  # spec: #chunk-crnr, the two planes one after the other
        # a RelSDF 3 file's are sCRN (1.7, outline corners too), which older readers skip
        parts.append(_channel_chunk(SEMANTIC_CORNERS, 0, image.corners.reshape(2 * image.height, image.width),
                                    compress, b"sCRN" if p.outline_metric == "relsdf3" else b"cRNR"))
    if image.frames:
        parts.append(_chunk(b"fRMS", frames_chunk_data(image.frames, image.frame_padding)))
    if image.info:
        # spec: #chunk-info. RFC 8259 JSON: NaN and Infinity are refused (ValueError).
        text = json.dumps(image.info, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")
        try:  # escaped, a lone surrogate (from a file name that is not UTF-8) would pass: the reader rejects it
            json.dumps(image.info, ensure_ascii=False).encode("utf-8")
        except UnicodeEncodeError:
            raise ValueError("info holds a lone surrogate (a name that is not UTF-8?), which is not text") from None
        if len(text) > MAX_INFO_BYTES:
            raise ValueError(f"info serialises to {len(text)} bytes, more than the iNFO limit of {MAX_INFO_BYTES}")
        try:  # numbers beyond binary64 or longer than the limit, nesting too deep: no reader takes them
            parse_info_text(text)
        except ValueError:
            raise ValueError("info breaks the iNFO rules (spec #chunk-info): a number beyond binary64 or of more "
                             f"than {MAX_INFO_NUMBER_CHARS} characters, or nesting deeper than {MAX_INFO_DEPTH}") from None
        parts.append(_chunk(b"iNFO", text))
    parts.append(_chunk(b"DONE", b""))
    return b"".join(parts)


def write_mcdf(image: McdfImage, path: str | os.PathLike, *, compress: bool = True) -> None:
    """Write ``image`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    atomic_write_bytes(path, encode_bytes(image, compress=compress))


# --------------------------------------------------------------------------- reading


class _Reader:
    def __init__(self, data: bytes, name: str, max_pixels: int):
        self.data = memoryview(data)
        self.name = name
        self.max_pixels = max_pixels
        self.pos = 0

    def fail(self, message: str) -> McdfFormatError:
        return McdfFormatError(f"{self.name}: {message}")

    def next_chunk(self) -> tuple[bytes, memoryview]:
        left = len(self.data) - self.pos
        if left < 12:
            raise self.fail(f"truncated file: {left} bytes left where a chunk (at least 12 bytes) was expected")
        (length,) = struct.unpack_from("<I", self.data, self.pos)
        chunk_type = bytes(self.data[self.pos + 4 : self.pos + 8])
        if not all(65 <= c <= 90 or 97 <= c <= 122 for c in chunk_type):
            raise self.fail(f"invalid chunk type {chunk_type!r} at offset {self.pos}")
        if length > left - 12:
            raise self.fail(f"truncated {chunk_type.decode()} chunk: declares {length} bytes, {left - 12} left")
        start = self.pos + 8
        body = self.data[start : start + length]
        (crc,) = struct.unpack_from("<I", self.data, start + length)
        if zlib.crc32(body, zlib.crc32(chunk_type)) != crc:
            raise self.fail(f"CRC mismatch in {chunk_type.decode()} chunk at offset {self.pos}")
        self.pos = start + length + 4
        return chunk_type, body


def _parse_head(r: _Reader, body: memoryview) -> tuple[int, int, tuple[int, int]]:
    # spec: #chunk-head
    if len(body) != _HEAD.size:
        raise r.fail(f"HEAD chunk must be {_HEAD.size} bytes, got {len(body)}")
    major, minor, flags, w, h, sw, sh = _HEAD.unpack(body)
    if major != VERSION_MAJOR:
        raise r.fail(f"unsupported format version {major}.{minor} (this reader reads {VERSION_MAJOR}.x)")
    if flags != 0:
        raise r.fail(f"HEAD flags must be 0 in version 1, got {flags:#06x}")
    if not (1 <= w <= MAX_DIMENSION and 1 <= h <= MAX_DIMENSION):
        raise r.fail(f"impossible field size {w}x{h} (each side must be 1..{MAX_DIMENSION})")
    if w * h > r.max_pixels:
        raise r.fail(f"field size {w}x{h} exceeds the limit of {r.max_pixels} texels")
    if sw > MAX_SOURCE_DIMENSION or sh > MAX_SOURCE_DIMENSION:
        raise r.fail(f"impossible source size {sw}x{sh} (each side must be 0..{MAX_SOURCE_DIMENSION})")
    return w, h, (sw, sh)


def _parse_parm(r: _Reader, body: memoryview) -> RenderParameters:
    # spec: #chunk-parm
    if len(body) != _PARM.size:
        raise r.fail(f"PARM chunk must be {_PARM.size} bytes, got {len(body)}")
    metric, b, rate, ospread, rspread, cutoff, *colour = _PARM.unpack(body)
    if metric >= len(OUTLINE_METRICS):
        raise r.fail(f"unknown outline metric code {metric} in PARM")
    values = np.array([b, rate, ospread, rspread, cutoff])
    if not np.all(np.isfinite(values)):
        raise r.fail("non-finite value in PARM")
    try:
        return RenderParameters(OUTLINE_METRICS[metric], b, rate, ospread, rspread, cutoff, tuple(colour))
    except ValueError as exc:
        raise r.fail(f"invalid PARM: {exc}") from None


def _parse_clut(r: _Reader, body: memoryview) -> np.ndarray:
    # spec: #chunk-clut
    if len(body) < _CLUT_HEADER.size:
        raise r.fail("CLUT chunk too short")
    n, reserved = _CLUT_HEADER.unpack_from(body)
    if not 1 <= n <= 256:
        raise r.fail(f"CLUT must hold 1 to 256 colours, declares {n}")
    if len(body) != _CLUT_HEADER.size + 4 * n:
        raise r.fail(f"CLUT declares {n} colours but holds {len(body) - _CLUT_HEADER.size} bytes")
    return np.frombuffer(body, np.uint8, offset=_CLUT_HEADER.size).reshape(n, 4).copy()


def _parse_chan(r: _Reader, body: memoryview, w: int, h: int, chunk_type: bytes = b"CHAN") -> tuple[int, int, np.ndarray]:
    # spec: #chunk-chan, #chunk-oidx, #chunk-crnr (the same payload; cRNR's holds 2 h rows)
    name = chunk_type.decode()
    if len(body) < _CHAN_HEADER.size:
        raise r.fail(f"{name} chunk too short")
    semantic, slot, sample_type, encoding, filt = _CHAN_HEADER.unpack_from(body)
    label = f"{name} (semantic {semantic}, slot {slot})"
    if chunk_type == b"oIDX":
        if (semantic, slot, sample_type) != (SEMANTIC_OUTLINE_INDEX, 0, 1):
            raise r.fail(f"{label}: oIDX must hold semantic 4, slot 0, sample type 1 (u8)")
    elif chunk_type in (b"cRNR", b"sCRN"):
        if (semantic, slot, sample_type) != (SEMANTIC_CORNERS, 0, 1):
            raise r.fail(f"{label}: {name} must hold semantic 5, slot 0, sample type 1 (u8)")
        h = 2 * h  # the two planes
    elif semantic == SEMANTIC_OUTLINE:
        if slot != 0:
            raise r.fail(f"{label}: outline channel must use slot 0")
    elif semantic in (SEMANTIC_REGION_FIELD, SEMANTIC_REGION_INDEX):
        if not 1 <= slot <= N_REGION_IDS:
            raise r.fail(f"{label}: region slot must be 1..{N_REGION_IDS}")
    else:
        raise r.fail(f"{label}: unknown channel semantic")
    if sample_type not in SAMPLE_TYPES:
        raise r.fail(f"{label}: unknown sample type {sample_type}")
    if semantic == SEMANTIC_REGION_INDEX and sample_type != 1:
        raise r.fail(f"{label}: index channels must use sample type 1 (u8)")
    if filt not in (FILTER_NONE, FILTER_SUB):
        raise r.fail(f"{label}: unknown filter {filt}")
    dtype = SAMPLE_TYPES[sample_type]
    expected = w * h * dtype.itemsize
    payload = body[_CHAN_HEADER.size :]
    if encoding == ENCODING_RAW:
        raw = bytes(payload)
    elif encoding == ENCODING_ZLIB:
        inflater = zlib.decompressobj()
        try:
            # Cap the output: a small chunk must not inflate into gigabytes.
            raw = inflater.decompress(payload, expected + 1)
        except zlib.error as exc:
            raise r.fail(f"{label}: corrupt zlib stream ({exc})") from None
        if not inflater.eof or inflater.unconsumed_tail or inflater.unused_data:
            raise r.fail(f"{label}: zlib stream does not inflate to exactly {expected} bytes")
    else:
        raise r.fail(f"{label}: unknown encoding {encoding}")
    if len(raw) != expected:
        raise r.fail(f"{label}: holds {len(raw)} bytes of samples, {w}x{h} needs {expected}")
    samples = np.frombuffer(raw, dtype).reshape(h, w).astype(dtype.newbyteorder("="))
    if filt == FILTER_SUB:
        samples = _unfilter_sub(samples)
    return semantic, slot, samples


def decode_bytes(data: bytes, *, name: str = "<bytes>", max_pixels: int = MAX_PIXELS) -> McdfImage:
    """Parse ``.mcdf`` bytes; raise :class:`McdfFormatError` for anything malformed."""
    r = _Reader(data, name, max_pixels)
    if len(data) > MAX_FILE_BYTES:
        raise r.fail(f"{len(data)} bytes exceed the file size limit of {MAX_FILE_BYTES}")
    if len(data) < len(SIGNATURE) or not accept(bytes(data[: len(SIGNATURE)])):
        raise r.fail("not an .mcdf file (bad signature)")
    r.pos = len(SIGNATURE)

    chunk_type, body = r.next_chunk()
    if chunk_type != b"HEAD":
        raise r.fail(f"first chunk must be HEAD, got {chunk_type.decode()}")
    w, h, source_size = _parse_head(r, body)
    stroke_corners = False

    params = lut = None
    channels: dict[tuple[int, int], np.ndarray] = {}
    info: dict | None = None
    frames: tuple[list[Frame], int] | None = None
    for _ in range(MAX_CHUNKS - 1):  # HEAD was the first
        chunk_type, body = r.next_chunk()
        if chunk_type == b"DONE":
            # spec: #chunk-done
            if len(body):
                raise r.fail(f"DONE chunk must be empty, holds {len(body)} bytes")
            break
        if chunk_type == b"PARM":
            if params is not None:
                raise r.fail("more than one PARM chunk")
            params = _parse_parm(r, body)
        elif chunk_type == b"CLUT":
            if lut is not None:
                raise r.fail("more than one CLUT chunk")
            lut = _parse_clut(r, body)
        elif chunk_type == b"CHAN":
            if params is None or lut is None:
                raise r.fail("CHAN chunk before PARM and CLUT")
            semantic, slot, samples = _parse_chan(r, body, w, h)
            if (semantic, slot) in channels:
                raise r.fail(f"duplicate CHAN (semantic {semantic}, slot {slot})")
            channels[(semantic, slot)] = samples
        elif chunk_type == b"oIDX":
            # spec: #chunk-oidx. Ancillary, but a reader that knows it must not return garbage from it.
            if params is None or lut is None:
                raise r.fail("oIDX chunk before PARM and CLUT")
            if (SEMANTIC_OUTLINE_INDEX, 0) in channels:
                raise r.fail("more than one oIDX chunk")
            channels[(SEMANTIC_OUTLINE_INDEX, 0)] = _parse_chan(r, body, w, h, b"oIDX")[2]
        elif chunk_type in (b"cRNR", b"sCRN"):
            # spec: #chunk-crnr, #outline-corners. Ancillary; a reader that knows it rejects a malformed one.
            if (SEMANTIC_CORNERS, 0) in channels:
                raise r.fail("more than one cRNR or sCRN chunk (corner channels)")
            if chunk_type == b"sCRN" and (params is None or params.outline_metric != "relsdf3"):
                raise r.fail("sCRN chunk in a file whose outline metric is not relsdf3 (or before PARM)")
            stroke_corners = chunk_type == b"sCRN"
            channels[(SEMANTIC_CORNERS, 0)] = _parse_chan(r, body, w, h, chunk_type)[2].reshape(2, h, w)
        elif chunk_type == b"fRMS":
            # spec: #chunk-frms. Ancillary; a reader that knows it rejects a malformed one.
            if frames is not None:
                raise r.fail("more than one fRMS chunk")
            frames = _parse_frms(r, body, w, h)
        elif chunk_type == b"HEAD":
            raise r.fail("more than one HEAD chunk")
        elif chunk_type == b"iNFO":
            if info is not None:
                raise r.fail("more than one iNFO chunk")
            info = _parse_info(r, body)
        elif is_critical(chunk_type):
            raise r.fail(f"unknown critical chunk {chunk_type.decode()}")
        # Unknown ancillary chunks are skipped (spec: #conformance-reader).
    else:
        raise r.fail(f"more than {MAX_CHUNKS} chunks")
    if r.pos != len(r.data):
        raise r.fail(f"{len(r.data) - r.pos} bytes of trailing data after DONE")
    if params is None or lut is None:
        raise r.fail("missing PARM or CLUT chunk")
    image = _assemble(r, params, lut, channels, source_size, info or {})
    if image.corners is not None and params.outline_metric == "relsdf3" and not stroke_corners:
        # a 1.6 file's cRNR holds region corners only: in memory (the 1.7 reading, outline mode
        # where the outline is near, spec #outline-corners) those texels are neutral
        from mcdf.plugins.corners import legacy_corners

        image.corners = legacy_corners(image.corners, image.outline)
    if frames is not None:
        image.frames, image.frame_padding = frames
    return image


def _parse_frms(r: _Reader, body: memoryview, w: int, h: int) -> tuple[list[Frame], int]:
    # spec: #chunk-frms
    if len(body) < _FRMS_HEADER.size:
        raise r.fail("fRMS chunk too short")
    count, padding = _FRMS_HEADER.unpack_from(body)
    if not 1 <= count <= MAX_FRAMES:
        raise r.fail(f"fRMS must hold 1 to {MAX_FRAMES} frames, declares {count}")
    pos, frames = _FRMS_HEADER.size, []
    for i in range(count):
        if pos + _FRMS_RECORD.size > len(body):
            raise r.fail(f"fRMS chunk ends inside frame {i}")
        x, y, fw, fh, sw, sh, cutoff, n = _FRMS_RECORD.unpack_from(body, pos)
        pos += _FRMS_RECORD.size
        if not 1 <= n <= MAX_FRAME_NAME_BYTES or pos + n > len(body):
            raise r.fail(f"fRMS frame {i}: name of {n} bytes (1..{MAX_FRAME_NAME_BYTES}, within the chunk)")
        try:
            name = bytes(body[pos:pos + n]).decode("utf-8")
        except UnicodeDecodeError:
            raise r.fail(f"fRMS frame {i}: name is not UTF-8") from None
        pos += n
        if sw > MAX_SOURCE_DIMENSION or sh > MAX_SOURCE_DIMENSION:
            raise r.fail(f"fRMS frame {i}: impossible source size {sw}x{sh}")
        frames.append(Frame(name, x, y, fw, fh, sw, sh, cutoff))
    if pos != len(body):
        raise r.fail(f"fRMS chunk holds {len(body) - pos} bytes after its {count} frames")
    why = frame_table_problem(frames, w, h, padding)
    if why:
        raise r.fail(f"invalid fRMS: {why}")
    return frames, padding


def _reject_constant(name: str):
    raise ValueError(f"{name} is not JSON")


#: Longest number token, and deepest nesting of arrays and objects, that iNFO allows (spec #chunk-info).
MAX_INFO_NUMBER_CHARS = 64
MAX_INFO_DEPTH = 64


def _finite_float(text: str) -> float:
    if len(text) > MAX_INFO_NUMBER_CHARS:
        raise ValueError(f"a number of {len(text)} characters")
    value = float(text)
    if value in (float("inf"), float("-inf")):  # 1e999 would be Infinity, which no writer can write back
        raise ValueError(f"{text} is out of range")
    return value


def _finite_int(text: str) -> int:
    # 10^400 written out is an integer whose binary64 value is infinite: out of range as 1e400 is
    if len(text) > MAX_INFO_NUMBER_CHARS:
        raise ValueError(f"a number of {len(text)} characters")
    value = int(text)
    float(value)  # OverflowError (an ArithmeticError) beyond binary64
    return value


def _unique_members(pairs):
    seen = {}
    for key, value in pairs:
        if key in seen:
            raise ValueError(f"duplicate member {key!r}")
        seen[key] = value
    return seen


def _depth(value, limit: int) -> None:
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (dict, list)):
            if depth > limit:
                raise ValueError(f"nested deeper than {limit}")
            stack.extend((v, depth + 1) for v in (item.values() if isinstance(item, dict) else item))


def parse_info_text(data: bytes) -> dict:
    """The object of an iNFO chunk's bytes, under the rules of spec #chunk-info; ValueError otherwise."""
    try:
        info = json.loads(data.decode("utf-8"), parse_constant=_reject_constant, parse_float=_finite_float,
                          parse_int=_finite_int, object_pairs_hook=_unique_members)
        json.dumps(info, ensure_ascii=False).encode("utf-8")  # "\ud800" escapes a lone surrogate: not text
        _depth(info, MAX_INFO_DEPTH)
    except (ValueError, RecursionError, ArithmeticError):  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise ValueError("not UTF-8 JSON within the iNFO rules") from None
    if not isinstance(info, dict):
        raise ValueError("not a JSON object")
    return info


def _parse_info(r: _Reader, body: memoryview) -> dict:
    # spec: #chunk-info. Ancillary: a reader may ignore it, but must not return garbage from it.
    if len(body) > MAX_INFO_BYTES:
        raise r.fail(f"iNFO chunk larger than {MAX_INFO_BYTES} bytes")
    try:
        return parse_info_text(bytes(body))
    except ValueError as error:
        if "object" in str(error):
            raise r.fail("iNFO chunk must hold a JSON object") from None
        raise r.fail("iNFO chunk is not UTF-8 JSON") from None


def _assemble(r, params, lut, channels, source_size, info) -> McdfImage:
    # spec: #required-channels
    want = [(SEMANTIC_REGION_FIELD, k) for k in range(1, 5)] + [(SEMANTIC_REGION_INDEX, k) for k in range(1, 5)]
    if params.outline_metric != "none":
        want.append((SEMANTIC_OUTLINE, 0))
    missing = [key for key in want if key not in channels]
    if missing:
        raise r.fail(f"missing channels (semantic, slot): {missing}")
    if params.outline_metric == "none" and (SEMANTIC_OUTLINE, 0) in channels:
        raise r.fail("outline channel present but PARM says outline metric 'none'")
    fields = [channels[(SEMANTIC_REGION_FIELD, k)] for k in range(1, 5)]
    if len({f.dtype for f in fields}) != 1:
        raise r.fail("region field channels must share one sample type")
    indices = np.stack([channels[(SEMANTIC_REGION_INDEX, k)] for k in range(1, 5)])
    if int(indices.max()) >= len(lut):
        raise r.fail(f"index channel refers to colour {int(indices.max())}, CLUT holds {len(lut)}")
    outline_indices = channels.get((SEMANTIC_OUTLINE_INDEX, 0))
    if outline_indices is not None:
        if params.outline_metric == "none":
            raise r.fail("oIDX chunk present but PARM says outline metric 'none'")
        if int(outline_indices.max()) >= len(lut):
            raise r.fail(f"oIDX refers to colour {int(outline_indices.max())}, CLUT holds {len(lut)}")
    return McdfImage(
        region_fields=np.stack(fields),
        region_indices=indices,
        lut=lut,
        params=params,
        outline=channels.get((SEMANTIC_OUTLINE, 0)),
        outline_indices=outline_indices,
        source_size=source_size,
        info=info,
        corners=channels.get((SEMANTIC_CORNERS, 0)),
    )


def read_mcdf(path: str | os.PathLike, *, max_pixels: int = MAX_PIXELS) -> McdfImage:
    """Read a ``.mcdf`` file; raise :class:`McdfFormatError` naming the file on any problem."""
    from mcdf.fileio import FileTooLarge, NotRegularFile, read_regular

    path = Path(path)
    try:  # a regular file only, opened without blocking: a FIFO named x.mcdf would block for ever
        data = read_regular(path, MAX_FILE_BYTES)
    except FileTooLarge as exc:
        raise McdfFormatError(f"{path}: {exc.strerror}") from None
    except NotRegularFile as exc:
        raise McdfFormatError(f"{path}: cannot read ({exc.strerror})") from None
    except OSError as exc:
        raise McdfFormatError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return decode_bytes(data, name=str(path), max_pixels=max_pixels)
