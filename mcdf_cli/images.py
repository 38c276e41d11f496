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
    options = {"quality": quality} if fmt == "JPEG" else {"lossless": True} if fmt == "WEBP" else {}
    with atomic_output(path, suffix=path.suffix.lower()) as tmp:
        Image.fromarray(np.ascontiguousarray(pixels)).save(tmp, format=fmt, **options)
