"""Writing rendered images: the format follows the file name, and the write is atomic."""

from __future__ import annotations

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


def encode_png(pixels: np.ndarray) -> bytes:
    """An 8-bit PNG of (H, W), (H, W, 3) or (H, W, 4) uint8 ``pixels``: grey, RGB or RGBA.

    OpenCV writes it with the "Up" filter on every row (the difference from the row above:
    zero wherever flat colours continue downwards), deflated at level 1 with zlib's run-length
    strategy. On 2048x2048 renders of the bundled examples that is as small as Pillow's
    default (level 6, a filter tried per row) in a quarter of the CPU time.

    Examples
    --------
    >>> import io; from PIL import Image
    >>> px = np.arange(24, dtype=np.uint8).reshape(2, 3, 4)
    >>> bool((np.asarray(Image.open(io.BytesIO(encode_png(px)))) == px).all())
    True
    """
    import cv2

    pixels = np.asarray(pixels)
    if pixels.dtype != np.uint8 or pixels.ndim not in (2, 3) or pixels.ndim == 3 and pixels.shape[2] not in (1, 3, 4):
        raise ValueError(f"encode_png takes (H, W[, 1|3|4]) uint8 pixels, got {pixels.dtype} {pixels.shape}")
    if pixels.shape[0] == 0 or pixels.shape[1] == 0:
        raise ValueError(f"encode_png: an image of {pixels.shape[1]}x{pixels.shape[0]} pixels holds nothing")
    if pixels.ndim == 3 and pixels.shape[2] == 1:
        pixels = pixels[..., 0]
    if pixels.ndim == 3:  # OpenCV orders colour channels BGR(A)
        pixels = cv2.cvtColor(pixels, cv2.COLOR_RGBA2BGRA if pixels.shape[2] == 4 else cv2.COLOR_RGB2BGR)
    ok, data = cv2.imencode(".png", pixels, [cv2.IMWRITE_PNG_COMPRESSION, 1,
                                             cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE,
                                             cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP])
    if not ok:
        raise ValueError(f"OpenCV could not encode a {pixels.shape} PNG")
    return data.tobytes()
