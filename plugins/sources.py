"""Input readers: raster images through Pillow, SVG through resvg.

Every reader returns (H, W, 4) uint8 sRGB with straight alpha, and refuses images over
``max_pixels`` before decoding them (a decompression-bomb guard, as Pillow's own).
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from mcdf import hookimpl
from mcdf.errors import InputImageError

#: Default limit on input pixels (width x height).
MAX_INPUT_PIXELS = 64 * 1024 * 1024
MAX_SVG_BYTES = 32 * 1024 * 1024


def _check_size(path: Path, width: int, height: int, max_pixels: int) -> None:
    if width < 1 or height < 1:
        raise InputImageError(f"{path}: image has no pixels ({width}x{height})")
    if width * height > max_pixels:
        raise InputImageError(f"{path}: {width}x{height} image exceeds the limit of {max_pixels} pixels")


def load_raster(path, *, target_size: int | None = None, max_pixels: int = MAX_INPUT_PIXELS) -> np.ndarray:
    """Read a PNG, JPEG, WebP (any format Pillow reads) as RGBA uint8. ``target_size`` is ignored."""
    path = Path(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as img:
                _check_size(path, img.width, img.height, max_pixels)
                img.load()
                return _to_rgba(img)
    except InputImageError:
        raise
    except FileNotFoundError:
        raise InputImageError(f"{path}: no such file") from None
    except UnidentifiedImageError:
        raise InputImageError(f"{path}: not an image Pillow can read") from None
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombWarning, Image.DecompressionBombError) as exc:
        raise InputImageError(f"{path}: cannot decode image ({exc})") from None


def _to_rgba(img: Image.Image) -> np.ndarray:
    if img.mode in ("I;16", "I;16B", "I;16L", "I"):  # 16-bit greyscale: keep the top 8 bits
        grey = np.asarray(img, dtype=np.int64)
        grey = grey >> 8 if grey.max(initial=0) > 255 else grey
        grey = np.clip(grey, 0, 255).astype(np.uint8)
        return np.dstack([grey, grey, grey, np.full_like(grey, 255)])
    if img.mode == "CMYK":
        img = img.convert("RGB")
    return np.array(img.convert("RGBA"), dtype=np.uint8)


def load_svg(path, *, target_size: int | None = 512, max_pixels: int = MAX_INPUT_PIXELS) -> np.ndarray:
    """Rasterise an SVG with resvg so that its longest side is ``target_size`` pixels.

    External resources resolve only inside the SVG's own folder; system fonts are not
    loaded (deterministic output whatever the machine has installed).
    """
    import resvg_py

    path = Path(path)
    try:
        if path.stat().st_size > MAX_SVG_BYTES:
            raise InputImageError(f"{path}: SVG larger than {MAX_SVG_BYTES} bytes")
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputImageError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputImageError(f"{path}: cannot read SVG ({exc})") from None

    def rasterise(**size):
        try:
            png = resvg_py.svg_to_bytes(
                svg_string=text, resources_dir=str(path.parent.resolve()), skip_system_fonts=True, **size
            )
        except BaseException as exc:  # resvg raises ValueError, or a Rust panic
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            raise InputImageError(f"{path}: invalid SVG ({exc})") from None
        with Image.open(io.BytesIO(bytes(png))) as img:
            _check_size(path, img.width, img.height, max_pixels)
            return np.array(img.convert("RGBA"), dtype=np.uint8)

    if target_size is None:
        return rasterise()
    rgba = rasterise(width=int(target_size))
    if rgba.shape[0] > target_size:  # portrait: fit the height instead
        rgba = rasterise(height=int(target_size))
    return rgba


@hookimpl
def mcdf_register_stages(register):
    register(
        "source",
        "raster",
        load_raster,
        description="PNG, JPEG, WebP, ... through Pillow",
        suffixes=(".png", ".jpg", ".jpeg", ".webp", ".bmp", ".gif", ".tif", ".tiff", ".tga"),
    )
    register("source", "svg", load_svg, description="SVG through resvg", suffixes=(".svg",))
