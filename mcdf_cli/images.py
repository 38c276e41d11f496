"""Writing rendered images: the format follows the file name, and the write is atomic."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from mcdf.atomic import atomic_output

#: Output suffixes and the Pillow format written for each.
IMAGE_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".webp": "WEBP"}
#: Formats that store no alpha: renders are composited over this before writing.
OPAQUE_FORMATS = {"JPEG"}


def image_format(path: str | Path) -> str:
    """The Pillow format for ``path``'s suffix; ValueError for a suffix mcdf does not write."""
    suffix = Path(path).suffix.lower()
    try:
        return IMAGE_FORMATS[suffix]
    except KeyError:
        known = ", ".join(IMAGE_FORMATS)
        raise ValueError(f"{path}: cannot write images of type {suffix or '(no suffix)'!r} (write {known})") from None


def save_image(pixels: np.ndarray, path: str | Path, *, quality: int = 95) -> None:
    """Write (H, W, 3|4) uint8 ``pixels`` atomically, as PNG, JPEG or WebP by ``path``'s suffix.

    A JPEG holds no alpha: RGBA pixels that are not opaque raise ValueError (render over a
    background first) rather than losing their transparency silently. WebP is written lossless.
    """
    from PIL import Image

    path = Path(path)
    fmt = image_format(path)
    if fmt in OPAQUE_FORMATS and pixels.ndim == 3 and pixels.shape[2] == 4:
        if pixels[..., 3].min() < 255:
            raise ValueError(f"{path}: JPEG holds no transparency; give a --background or write .png/.webp")
        pixels = pixels[..., :3]
    if fmt == "PNG" and pixels.dtype == np.uint8 and (pixels.ndim == 2 or pixels.ndim == 3 and pixels.shape[2] in (3, 4)):
        data = encode_png(pixels)
        with atomic_output(path, suffix=path.suffix.lower()) as tmp:
            tmp.write_bytes(data)
        return
    options = {"quality": quality} if fmt == "JPEG" else {"lossless": True} if fmt == "WEBP" else {}
    with atomic_output(path, suffix=path.suffix.lower()) as tmp:
        Image.fromarray(np.ascontiguousarray(pixels)).save(tmp, format=fmt, **options)


#: PNG colour types by channels: grey, RGB, RGBA (8 bits each).
_PNG_COLOUR_TYPES = {1: 0, 3: 2, 4: 6}


def encode_png(pixels: np.ndarray) -> bytes:
    """An 8-bit PNG of (H, W), (H, W, 3) or (H, W, 4) uint8 ``pixels``: grey, RGB or RGBA.

    Every row is stored with the PNG "Up" filter (its difference from the row above: zero
    wherever a render's flat colours continue downwards) and deflated with zlib's run-length
    strategy at level 1. On 2048x2048 renders of the bundled examples that is as small as
    Pillow's default (level 6, a filter chosen per row: 111 KiB against 113 KiB) in a quarter
    of the CPU time (0.11 s against 0.41 s), most of Pillow's time going to trying the five
    filters on every row.

    Examples
    --------
    >>> import io; from PIL import Image
    >>> px = np.arange(24, dtype=np.uint8).reshape(2, 3, 4)
    >>> bool((np.asarray(Image.open(io.BytesIO(encode_png(px)))) == px).all())
    True
    """
    pixels = np.asarray(pixels)
    if pixels.dtype != np.uint8 or pixels.ndim not in (2, 3) or pixels.ndim == 3 and pixels.shape[2] not in (1, 3, 4):
        raise ValueError(f"encode_png takes (H, W[, 1|3|4]) uint8 pixels, got {pixels.dtype} {pixels.shape}")
    height, width = pixels.shape[:2]
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    if height == 0 or width == 0:
        raise ValueError(f"encode_png: an image of {width}x{height} pixels holds nothing")
    rows = np.ascontiguousarray(pixels).reshape(height, width * channels)
    filtered = np.empty((height, width * channels + 1), np.uint8)
    filtered[:, 0] = 2  # filter type Up (the row above the first is zeros)
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])  # modulo 256, as the filter is defined
    deflate = zlib.compressobj(1, zlib.DEFLATED, 15, 9, zlib.Z_RLE)
    idat = deflate.compress(filtered.data) + deflate.flush()
    header = struct.pack(">IIBBBBB", width, height, 8, _PNG_COLOUR_TYPES[channels], 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", header) + _png_chunk(b"IDAT", idat) + _png_chunk(b"IEND", b"")


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
