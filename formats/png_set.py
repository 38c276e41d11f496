"""``png-set``: a folder with one PNG per texture of a layout and the ``mcdf.json`` sidecar.

``spec/exports.md#png-set`` is the normative description. One module per format, as Pillow's
format plugins: :func:`write_png_set`, :func:`read_png_set` (the exact inverse) and
:func:`accept`, a cheap test of whether a path is a PNG set.

Each texture of the layout (:mod:`mcdf.layouts`; default ``paper``, the paper's three RGBA8
textures, or for a file with corner channels ``packed``) is ``<sampler>.png``; the corner
channels, when the file has them, are ``mcdf_corners.png`` (grey K1, alpha K2) in every layout but
``paper`` of a file without ``oIDX``, whose ``mcdf_outline.png`` holds them in B and A. A texture of C channels is a PNG of colour type greyscale
(C = 1), greyscale + alpha (C = 2: the first channel is the grey sample, the second the
alpha sample), RGB (C = 3) or RGBA (C = 4), bit depth 8 or 16 as the texture's format says,
with no palette, no ``tRNS`` and no colour-space chunk: the samples are the texture's values.

8-bit PNGs are written by Pillow. 16-bit ones (the ``separate`` layout of a 16-bit file) are
written by :func:`png16_bytes`, a small encoder of our own, because OpenCV writes no
grey + alpha PNG (``cv2.imwrite`` takes 1, 3 or 4 channels) and Pillow has no 16-bit
multi-channel modes. Reading checks the PNG's chunks, CRCs and header first (with Pillow's
lazy open, before any pixel is decoded), then decodes 8-bit PNGs with Pillow and 16-bit ones
with OpenCV (``cv2.imdecode(..., IMREAD_UNCHANGED)``, which returns BGR(A) order and grey +
alpha as BGRA).
"""

from __future__ import annotations

import io
import struct
import warnings
import zlib
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from mcdf import layouts
from mcdf.formats.mcdf_container import MAX_PIXELS
from mcdf.formats.sidecar import (
    FRAMES_FILE,
    TextureEntry,
    build_sidecar,
    check_dimensions,
    check_layout,
    fail,
    image_from_textures,
    pack,
    parse_sidecar,
    specs_of,
    texturepacker_json,
    read_limited,
    sniff_format,
    write_folder,
)
from mcdf.model import McdfImage

FORMAT = "png-set"
SUFFIX = ".png"
DEFAULT_LAYOUT = "paper"
LAYOUTS = layouts.LAYOUTS

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG colour type of a texture of C channels (PNG spec, IHDR).
COLOUR_TYPES = {1: 0, 2: 4, 3: 2, 4: 6}
_FILTER_SUB = 1


def accept(path) -> bool:
    """Is ``path`` a PNG set (a folder whose ``mcdf.json`` says ``"format": "png-set"``)?"""
    return Path(path).is_dir() and sniff_format(path) == FORMAT


def default_layout(image: McdfImage) -> str:
    """The layout written when none is asked for (spec/exports.md#png-set): ``paper``; for a file
    with corner channels ``packed`` if it holds the file (10 bytes a texel), else ``separate`` (12;
    ``paper`` takes 12 without ``oIDX``, the corners in ``mcdf_outline`` B, A, and 14 with it)."""
    if image.corners is None:
        return DEFAULT_LAYOUT
    return "packed" if layouts.unsupported_reason(image, "packed") is None else "separate"


def write_png_set(image: McdfImage, path, *, layout: str | None = None) -> None:
    """Write ``image`` as the PNGs of ``layout`` (default :func:`default_layout`) and ``mcdf.json`` in ``path``.

    Atomic: the folder appears complete or not at all. McdfError with the one-line reason when
    the image does not fit the layout, or when ``path`` exists and is not an export folder.
    """
    layout = layout or default_layout(image)
    check_layout(image, layout)
    textures = pack(image, layout)
    files = {spec.name + SUFFIX: png_bytes(textures.textures[spec.name]) for spec in specs_of(textures)}
    if image.frames:  # a sprite sheet: its frames for Phaser, PixiJS and other TexturePacker readers
        files[FRAMES_FILE] = texturepacker_json(image, "mcdf_fields" + SUFFIX)
    write_folder(path, files, build_sidecar(FORMAT, textures, image, SUFFIX))


def read_png_set(path) -> McdfImage:
    """Read the PNG set in folder ``path``; McdfFormatError naming the file on any problem."""
    folder = Path(path)
    sidecar = parse_sidecar(folder, FORMAT, SUFFIX)
    arrays = {entry.sampler: read_png_texture(folder / entry.file, entry) for entry in sidecar.textures}
    return image_from_textures(folder, sidecar, arrays)


# --------------------------------------------------------------------------- PNG files


def png_bytes(texture: np.ndarray) -> bytes:
    """The PNG of an (H, W, C) uint8 or uint16 texture (colour type by C, as the module says)."""
    if texture.dtype == np.uint16:
        return png16_bytes(texture)
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(texture[..., 0] if texture.shape[2] == 1 else texture)).save(
        buffer, format="PNG", compress_level=6)
    return buffer.getvalue()


def _chunk(chunk_type: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(data, zlib.crc32(chunk_type))
    return struct.pack(">I", len(data)) + chunk_type + data + struct.pack(">I", crc)


def png16_bytes(texture: np.ndarray) -> bytes:
    """A 16-bit PNG of an (H, W, C) uint16 texture: samples big-endian, every row filtered Sub."""
    h, w, c = texture.shape
    raw = np.ascontiguousarray(texture, dtype=">u2").view(np.uint8).reshape(h, w * c * 2)
    bpp = 2 * c  # bytes per pixel: the Sub filter's distance
    filtered = raw.copy()
    filtered[:, bpp:] = raw[:, bpp:] - raw[:, :-bpp]  # modulo 256
    rows = np.hstack([np.full((h, 1), _FILTER_SUB, np.uint8), filtered])
    header = struct.pack(">IIBBBBB", w, h, 16, COLOUR_TYPES[c], 0, 0, 0)
    return (PNG_SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
            + _chunk(b"IEND", b""))


def _check_chunks(path: Path, data: bytes) -> tuple[int, int, int, int]:
    """Walk the chunks (lengths, CRCs, IHDR first, IEND last); return width, height, depth, colour type."""
    if data[:8] != PNG_SIGNATURE:
        raise fail(path, "not a PNG file (bad signature)")
    pos, seen_idat, ihdr = 8, False, None
    while True:
        if len(data) - pos < 12:
            raise fail(path, f"truncated PNG: {len(data) - pos} bytes left where a chunk was expected")
        length, chunk_type = struct.unpack_from(">I4s", data, pos)
        if length > len(data) - pos - 12:
            raise fail(path, f"truncated PNG: {chunk_type!r} chunk declares {length} bytes, "
                             f"{len(data) - pos - 12} left")
        body = data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack_from(">I", data, pos + 8 + length)
        if zlib.crc32(body, zlib.crc32(chunk_type)) != crc:
            raise fail(path, f"CRC mismatch in PNG {chunk_type.decode('latin-1')} chunk at offset {pos}")
        if ihdr is None:
            if chunk_type != b"IHDR" or length != 13:
                raise fail(path, "PNG does not start with a 13-byte IHDR chunk")
            ihdr = struct.unpack(">IIBBBBB", body)
        elif chunk_type in (b"PLTE", b"tRNS"):
            raise fail(path, f"PNG has a {chunk_type.decode()} chunk; texture PNGs hold plain samples")
        seen_idat |= chunk_type == b"IDAT"
        pos += 12 + length
        if chunk_type == b"IEND":
            break
    if not seen_idat:
        raise fail(path, "PNG has no image data (IDAT)")
    if pos != len(data):
        raise fail(path, f"{len(data) - pos} bytes of trailing data after the PNG's IEND")
    width, height, depth, colour_type, compression, filter_method, interlace = ihdr
    if compression != 0 or filter_method != 0 or interlace not in (0, 1):
        raise fail(path, "PNG IHDR has an unknown compression, filter or interlace method")
    return width, height, depth, colour_type


def read_png_texture(path, entry: TextureEntry) -> np.ndarray:
    """The (H, W, C) texture in PNG ``path``, checked against its sidecar entry before decoding."""
    path = Path(path)
    data = read_limited(path)
    if not data.startswith(PNG_SIGNATURE):
        # before Pillow, which takes other formats' headers at their word (a GIF's, say, whose
        # garbage frame size then reads as a decompression bomb)
        raise fail(path, "truncated PNG header" if PNG_SIGNATURE.startswith(data) else "not a PNG file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # our limit is checked below
            with Image.open(io.BytesIO(data)) as lazy:  # reads the header only
                fmt, size = lazy.format, lazy.size
    except UnidentifiedImageError:
        raise fail(path, "truncated PNG header" if data.startswith(PNG_SIGNATURE) else "not a PNG file") from None
    except Image.DecompressionBombError:
        raise fail(path, f"image exceeds the limit of {MAX_PIXELS} texels") from None
    except (OSError, ValueError, SyntaxError) as exc:
        raise fail(path, f"cannot read PNG header ({exc})") from None
    if fmt != "PNG":
        raise fail(path, f"not a PNG file ({fmt})")
    check_dimensions(path, *size)
    width, height, depth, colour_type = _check_chunks(path, data)
    channels, bits = entry.channel_count, entry.bits
    if (width, height) != (entry.width, entry.height):
        raise fail(path, f"PNG is {width}x{height}, mcdf.json declares {entry.sampler} {entry.width}x{entry.height}")
    if (depth, colour_type) != (bits, COLOUR_TYPES[channels]):
        raise fail(path, f"PNG has bit depth {depth} and colour type {colour_type}; {entry.format} needs bit depth "
                         f"{bits} and colour type {COLOUR_TYPES[channels]}")
    if bits == 8:
        try:
            with Image.open(io.BytesIO(data)) as img:
                img.load()
                pixels = np.asarray(img, dtype=np.uint8)
        except (OSError, ValueError, SyntaxError, zlib.error) as exc:
            raise fail(path, f"cannot decode PNG ({exc})") from None
        pixels = pixels.reshape(height, width, channels)
    else:
        decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if decoded is None or decoded.dtype != np.uint16:
            raise fail(path, "cannot decode 16-bit PNG (corrupt image data)")
        decoded = decoded.reshape(height, width, -1)
        # OpenCV's order: grey, BGR, BGRA, and grey + alpha as BGRA (grey in B, G and R)
        order = {1: [0], 2: [0, 3], 3: [2, 1, 0], 4: [2, 1, 0, 3]}[channels]
        if decoded.shape[2] <= max(order):
            raise fail(path, f"16-bit PNG decoded to {decoded.shape[2]} channels, {entry.format} needs {channels}")
        pixels = decoded[..., order]
    return np.ascontiguousarray(pixels)
