"""``ktx2``: a folder with one uncompressed KTX 2.0 texture per texture of a layout, and ``mcdf.json``.

``spec/exports.md#ktx2`` is the normative description; the container is the Khronos KTX File
Format Specification 2.0 (``ktxspec.adoc``) with a Khronos Data Format Descriptor (Khronos Data
Format Specification 1.3/1.4, basic descriptor block). One module per format, as Pillow's
format plugins: :func:`write_ktx2`, :func:`read_ktx2` (the exact inverse), :func:`accept`, and
for single textures :func:`ktx2_bytes` and :func:`read_ktx2_texture`.

There is no usable KTX2 package for Python: ``pyktx`` (the Khronos binding) has no wheels and
needs libktx built from source, so the container is written here from the specification. The
subset written and read is small: one 2D image (``pixelDepth`` 0, ``layerCount`` 0,
``faceCount`` 1, ``levelCount`` 1: no mipmaps), no supercompression, one of seven
``vkFormat`` values, a basic DFD that matches it, and key/value data.

Every texture is UNORM, the formats the reference shader samples as they are (its normalised
``sampler2D`` and ``texelFetch``). Data read only with ``texelFetch`` (the region indices, the
CLUT) is flagged by the key ``mcdf.sampling`` = ``nearest``, as ``mcdf.json`` flags it; a UINT
format would forbid filtering outright, but would need an integer sampler and another shader.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mcdf import layouts
from mcdf.fileio import NotRegularFile, open_regular
from mcdf.formats.sidecar import (
    FRAMES_FILE,
    WRITER,
    build_sidecar,
    check_dimensions,
    check_layout,
    fail,
    image_from_textures,
    pack,
    parse_sidecar,
    sniff_format,
    specs_of,
    stat_mode_is_dir,
    texturepacker_json,
    write_folder,
)
from mcdf.model import McdfImage

FORMAT = "ktx2"
SUFFIX = ".ktx2"
DEFAULT_LAYOUT = "separate"
LAYOUTS = layouts.LAYOUTS

# ktxspec.adoc, "identifier": «KTX 20»\r\n\x1A\n
IDENTIFIER = b"\xabKTX 20\xbb\r\n\x1a\n"

# VkFormat values (Vulkan vulkan_core.h; ktxspec.adoc "Common Mappings" confirms 9 and 16)
VK_FORMAT_R8_UNORM = 9
VK_FORMAT_R8G8_UNORM = 16
VK_FORMAT_R8G8B8A8_UNORM = 37
VK_FORMAT_R16_UNORM = 70
VK_FORMAT_R16G16_UNORM = 77
VK_FORMAT_R16G16B16A16_UNORM = 91
#: (channels, bits per channel) -> vkFormat
VK_FORMATS = {
    (1, 8): VK_FORMAT_R8_UNORM,
    (2, 8): VK_FORMAT_R8G8_UNORM,
    (4, 8): VK_FORMAT_R8G8B8A8_UNORM,
    (1, 16): VK_FORMAT_R16_UNORM,
    (2, 16): VK_FORMAT_R16G16_UNORM,
    (4, 16): VK_FORMAT_R16G16B16A16_UNORM,
}
_FORMAT_OF = {vk: key for key, vk in VK_FORMATS.items()}

# Khronos Data Format Specification (khr_df.h names)
KHR_DF_VENDORID_KHRONOS = 0
KHR_DF_KHR_DESCRIPTORTYPE_BASICFORMAT = 0
KHR_DF_VERSIONNUMBER_1_3 = 2  # versionNumber of the basic block, data format 1.3 (and 1.4)
KHR_DF_MODEL_RGBSDA = 1
KHR_DF_PRIMARIES_BT709 = 1
KHR_DF_TRANSFER_LINEAR = 1
KHR_DF_FLAG_ALPHA_STRAIGHT = 0
#: RGBSDA channel ids of R, G, B and alpha (KHR_DF_CHANNEL_RGBSDA_*; 13 is stencil, 14 depth)
RGBSDA_CHANNELS = (0, 1, 2, 15)
KHR_DF_WORD_SAMPLESTART = 6  # the basic block's header is 6 words (24 bytes) ...
KHR_DF_WORD_SAMPLEWORDS = 4  # ... and each sample 4 words (16 bytes)

_HEADER = struct.Struct("<12s9I")  # identifier, vkFormat ... supercompressionScheme: 48 bytes
_INDEX = struct.Struct("<IIIIQQ")  # dfd offset, length; kvd offset, length; sgd offset, length: 32 bytes
_LEVEL = struct.Struct("<QQQ")  # byteOffset, byteLength, uncompressedByteLength: 24 bytes
#: Where the DFD starts in a one-level file: right after the level index.
DFD_OFFSET = _HEADER.size + _INDEX.size + _LEVEL.size  # 104
#: Most key/value bytes a reader takes (ours are a few hundred).
MAX_KVD_BYTES = 1 << 16

ORIENTATION_KEY, WRITER_KEY = "KTXorientation", "KTXwriter"
SAMPLER_KEY, SAMPLING_KEY, CHANNELS_KEY = "mcdf.sampler", "mcdf.sampling", "mcdf.channels"


def accept(path) -> bool:
    """Is ``path`` a KTX2 export (a folder whose ``mcdf.json`` says ``"format": "ktx2"``)?"""
    return Path(path).is_dir() and sniff_format(path) == FORMAT


def write_ktx2(image: McdfImage, path, *, layout: str | None = None) -> None:
    """Write ``image`` as the KTX2 textures of ``layout`` (default ``separate``) and ``mcdf.json`` in ``path``.

    Atomic, as :func:`mcdf.formats.png_set.write_png_set`.
    """
    layout = layout or DEFAULT_LAYOUT
    check_layout(image, layout)
    textures = pack(image, layout)
    files = {}
    for spec in specs_of(textures):
        files[spec.name + SUFFIX] = ktx2_bytes(
            textures.textures[spec.name],
            metadata=texture_metadata(spec.name, spec.filter, spec.channels))
    if image.frames:  # a sprite sheet: its frames for Phaser, PixiJS and other TexturePacker readers
        files[FRAMES_FILE] = texturepacker_json(image, "mcdf_fields" + SUFFIX)
    write_folder(path, files, build_sidecar(FORMAT, textures, image, SUFFIX))


def read_ktx2(path) -> McdfImage:
    """Read the KTX2 export in folder ``path``; McdfFormatError naming the file on any problem."""
    folder = Path(path)
    sidecar = parse_sidecar(folder, FORMAT, SUFFIX)
    arrays = {}
    for entry in sidecar.textures:
        file = folder / entry.file
        texture = read_ktx2_texture(file)
        wanted = VK_FORMATS.get((entry.channel_count, entry.bits))
        if texture.vk_format != wanted:
            raise fail(file, f"vkFormat is {texture.vk_format}, {entry.sampler} ({entry.format}, {entry.filter}) "
                             f"needs {wanted}")
        if texture.pixels.shape[1::-1] != (entry.width, entry.height):
            raise fail(file, f"texture is {texture.pixels.shape[1]}x{texture.pixels.shape[0]}, mcdf.json declares "
                             f"{entry.width}x{entry.height}")
        for key, value in texture_metadata(entry.sampler, entry.filter, entry.channels).items():
            if texture.metadata.get(key) != value:
                raise fail(file, f"key/value data {key!r} is {texture.metadata.get(key)!r}, expected {value!r}")
        arrays[entry.sampler] = texture.pixels
    return image_from_textures(folder, sidecar, arrays)


def texture_metadata(sampler: str, sampling: str, channels) -> dict[str, bytes]:
    """The key/value data mcdf writes and requires (every value a NUL-terminated UTF-8 string)."""
    values = {ORIENTATION_KEY: "rd", SAMPLER_KEY: sampler, SAMPLING_KEY: sampling,
              CHANNELS_KEY: json.dumps(list(channels))}
    return {key: value.encode("utf-8") + b"\0" for key, value in values.items()}


# --------------------------------------------------------------------------- the container


def texel_bytes(vk_format: int) -> int:
    channels, bits = _FORMAT_OF[vk_format]
    return channels * bits // 8


def dfd_bytes(vk_format: int) -> bytes:
    """The Data Format Descriptor of ``vk_format``: ``dfdTotalSize`` and one basic descriptor block.

    Colour model RGBSDA, primaries BT.709, transfer linear (the data is not sRGB), straight
    alpha, one sample per channel at bit offset ``8 * typeSize * i`` with sampleLower 0 and
    sampleUpper 2^bits - 1 (UNORM).
    """
    channels, bits = _FORMAT_OF[vk_format]
    block_size = 4 * (KHR_DF_WORD_SAMPLESTART + KHR_DF_WORD_SAMPLEWORDS * channels)
    primaries, transfer = KHR_DF_PRIMARIES_BT709, KHR_DF_TRANSFER_LINEAR
    words = [
        KHR_DF_VENDORID_KHRONOS | (KHR_DF_KHR_DESCRIPTORTYPE_BASICFORMAT << 17),
        KHR_DF_VERSIONNUMBER_1_3 | (block_size << 16),
        KHR_DF_MODEL_RGBSDA | (primaries << 8) | (transfer << 16) | (KHR_DF_FLAG_ALPHA_STRAIGHT << 24),
        0,  # texelBlockDimension0..3: 1x1x1x1 (stored minus one)
        channels * bits // 8,  # bytesPlane0; bytesPlane1..3 = 0
        0,  # bytesPlane4..7
    ]
    for i in range(channels):
        # bitOffset (16 bits) | bitLength - 1 (8 bits) | channelType (4-bit id, qualifiers F S E L = 0)
        words += [(i * bits) | ((bits - 1) << 16) | (RGBSDA_CHANNELS[i] << 24),
                  0,  # samplePosition0..3
                  0,  # sampleLower
                  (1 << bits) - 1]  # sampleUpper
    body = struct.pack(f"<{len(words)}I", *words)
    return struct.pack("<I", 4 + len(body)) + body


def kvd_bytes(metadata: dict[str, bytes]) -> bytes:
    """Key/value data: pairs sorted by key, each ``UInt32 length | key NUL value | padding to 4``."""
    out = b""
    for key in sorted(metadata, key=lambda k: k.encode("utf-8")):
        pair = key.encode("utf-8") + b"\0" + metadata[key]
        out += struct.pack("<I", len(pair)) + pair + b"\0" * (-len(pair) % 4)
    return out


def _level_alignment(vk_format: int) -> int:
    """lcm(texel block size, 4): mipPadding aligns the level data to it (ktxspec.adoc, mipPadding)."""
    return math.lcm(texel_bytes(vk_format), 4)


def ktx2_bytes(texture: np.ndarray, *, metadata: dict[str, bytes] | None = None) -> bytes:
    """A KTX2 file holding the (H, W, C) uint8/uint16 ``texture`` as one uncompressed 2D level.

    ``metadata`` adds key/value pairs to ``KTXwriter`` (values are bytes; strings should end
    in a NUL).
    """
    h, w, c = texture.shape
    bits = 8 * texture.dtype.itemsize
    try:
        vk_format = VK_FORMATS[(c, bits)]
    except KeyError:
        raise ValueError(f"no KTX2 format for a {c}-channel {bits}-bit texture") from None
    dfd = dfd_bytes(vk_format)
    kvd = kvd_bytes({WRITER_KEY: WRITER.encode("utf-8") + b"\0", **(metadata or {})})
    kvd_offset = DFD_OFFSET + len(dfd)
    alignment = _level_alignment(vk_format)
    level_offset = -(-(kvd_offset + len(kvd)) // alignment) * alignment
    data = np.ascontiguousarray(texture, dtype=texture.dtype.newbyteorder("<")).tobytes()
    header = _HEADER.pack(IDENTIFIER, vk_format, texture.dtype.itemsize, w, h, 0, 0, 1, 1, 0)
    index = _INDEX.pack(DFD_OFFSET, len(dfd), kvd_offset if kvd else 0, len(kvd), 0, 0)
    level = _LEVEL.pack(level_offset, len(data), len(data))
    padding = b"\0" * (level_offset - kvd_offset - len(kvd))
    return header + index + level + dfd + kvd + padding + data


@dataclass
class Ktx2Texture:
    """A texture read from a KTX2 file: pixels (H, W, C), its vkFormat and key/value data."""

    pixels: np.ndarray
    vk_format: int
    metadata: dict[str, bytes] = field(default_factory=dict)


def read_ktx2_texture(path) -> Ktx2Texture:
    """Read a KTX2 file as mcdf writes them; McdfFormatError naming the file for anything else.

    Checks the identifier, every header and index field, the DFD (byte for byte what
    :func:`dfd_bytes` gives for the vkFormat), the key/value data (lengths, order, padding),
    the level's offset, alignment and length, and the size limits before reading the pixels.
    """
    path = Path(path)
    try:
        # A regular file only, never through a link (see mcdf.formats.sidecar.read_limited).
        with open_regular(path, follow_links=False) as f:
            size = f.seek(0, 2)
            f.seek(0)
            head = f.read(DFD_OFFSET)
            if len(head) >= 12 and head[:12] != IDENTIFIER:
                raise fail(path, "not a KTX 2.0 file (bad identifier)")
            if len(head) < DFD_OFFSET:
                raise fail(path, f"truncated KTX2 file: {len(head)} bytes, the header alone is {DFD_OFFSET}")
            (_, vk_format, type_size, width, height, depth, layers, faces, levels,
             supercompression) = _HEADER.unpack_from(head)
            if vk_format not in _FORMAT_OF:
                raise fail(path, f"vkFormat {vk_format} is not one mcdf writes "
                                 f"({', '.join(map(str, sorted(_FORMAT_OF)))})")
            channels, bits = _FORMAT_OF[vk_format]
            if type_size != bits // 8:
                raise fail(path, f"typeSize must be {bits // 8} for vkFormat {vk_format}, got {type_size}")
            if (depth, layers, faces, levels, supercompression) != (0, 0, 1, 1, 0):
                raise fail(path, "not a single 2D texture of one level without supercompression (pixelDepth "
                                 f"{depth}, layerCount {layers}, faceCount {faces}, levelCount {levels}, "
                                 f"supercompressionScheme {supercompression})")
            check_dimensions(path, width, height)
            dfd_offset, dfd_length, kvd_offset, kvd_length, sgd_offset, sgd_length = _INDEX.unpack_from(head, 48)
            level_offset, level_length, level_uncompressed = _LEVEL.unpack_from(head, 80)
            expected_dfd = dfd_bytes(vk_format)
            if (dfd_offset, dfd_length) != (DFD_OFFSET, len(expected_dfd)):
                raise fail(path, f"DFD at {dfd_offset} of {dfd_length} bytes, expected at {DFD_OFFSET} "
                                 f"of {len(expected_dfd)}")
            kvd_start = DFD_OFFSET + len(expected_dfd)
            if kvd_length > MAX_KVD_BYTES or kvd_length % 4 or (kvd_offset != (kvd_start if kvd_length else 0)):
                raise fail(path, f"key/value data at {kvd_offset} of {kvd_length} bytes, expected at {kvd_start} "
                                 f"(a multiple of 4 bytes, at most {MAX_KVD_BYTES})")
            if (sgd_offset, sgd_length) != (0, 0):
                raise fail(path, "supercompression global data present (sgdByteOffset/Length must be 0)")
            texel = texel_bytes(vk_format)
            data_length = width * height * texel
            alignment = _level_alignment(vk_format)
            level_start = -(-(kvd_start + kvd_length) // alignment) * alignment
            if level_offset != level_start or level_length != data_length or level_uncompressed != data_length:
                raise fail(path, f"level index (offset {level_offset}, {level_length} bytes, {level_uncompressed} "
                                 f"uncompressed) must be offset {level_start}, {data_length} bytes for a "
                                 f"{width}x{height} texture")
            if size != level_start + data_length:
                raise fail(path, f"file is {size} bytes, its header says {level_start + data_length}"
                                 f"{' (truncated)' if size < level_start + data_length else ''}")
            rest = f.read(level_start + data_length - DFD_OFFSET)
    except FileNotFoundError:
        raise fail(path, "no such file") from None
    except IsADirectoryError:
        raise fail(path, "is a folder, not a file") from None
    except NotRegularFile as exc:
        raise fail(path, "is a folder, not a file" if stat_mode_is_dir(path) else f"is {exc.strerror}") from None
    except OSError as exc:
        raise fail(path, f"cannot read ({exc.strerror or exc})") from None
    if len(rest) != level_start + data_length - DFD_OFFSET:
        raise fail(path, "file changed while it was read")
    dfd = rest[: len(expected_dfd)]
    if dfd != expected_dfd:
        (total,) = struct.unpack_from("<I", dfd)
        detail = f"dfdTotalSize {total} != dfdByteLength {len(expected_dfd)}" if total != len(expected_dfd) else \
            "its fields do not describe the vkFormat"
        raise fail(path, f"Data Format Descriptor does not match vkFormat {vk_format} ({detail})")
    kvd_end = kvd_start - DFD_OFFSET + kvd_length
    metadata = _parse_kvd(path, rest[kvd_start - DFD_OFFSET : kvd_end])
    if any(rest[kvd_end : level_start - DFD_OFFSET]):
        raise fail(path, "mipPadding bytes before the level data are not 0")
    raw = rest[level_start - DFD_OFFSET :]
    pixels = np.frombuffer(raw, np.dtype(f"<u{bits // 8}")).reshape(height, width, channels)
    return Ktx2Texture(np.ascontiguousarray(pixels.astype(pixels.dtype.newbyteorder("="))), vk_format, metadata)


def _parse_kvd(path: Path, data: bytes) -> dict[str, bytes]:
    pairs: dict[str, bytes] = {}
    pos, previous = 0, None
    while pos < len(data):
        if len(data) - pos < 4:
            raise fail(path, "key/value data ends inside a length field")
        (length,) = struct.unpack_from("<I", data, pos)
        pos += 4
        if length < 2 or length > len(data) - pos:
            raise fail(path, f"key/value pair of {length} bytes does not fit the key/value data")
        pair = data[pos : pos + length]
        pos += length
        padding = -length % 4
        if any(data[pos : pos + padding]):
            raise fail(path, "key/value padding bytes are not 0")
        pos += padding
        raw_key, nul, value = pair.partition(b"\0")
        if not nul or not raw_key:
            raise fail(path, "key/value pair without a NUL-terminated key")
        try:
            key = raw_key.decode("utf-8")
        except UnicodeDecodeError:
            raise fail(path, "key/value key is not UTF-8") from None
        if previous is not None and raw_key <= previous:
            raise fail(path, f"key/value keys not sorted or repeated ({key!r} after {previous.decode()!r})")
        previous = raw_key
        pairs[key] = value
    return pairs
