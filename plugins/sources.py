"""Input readers: raster images through Pillow, SVG through resvg.

Every reader returns (H, W, 4) uint8 sRGB with straight alpha, and refuses images over
``max_pixels`` before decoding them (a decompression-bomb guard, as Pillow's own).
"""

from __future__ import annotations

import io
import math
import re
import warnings
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from mcdf import hookimpl
from mcdf.errors import InputImageError

#: Default limit on input pixels (width x height).
MAX_INPUT_PIXELS = 64 * 1024 * 1024
MAX_SVG_BYTES = 32 * 1024 * 1024
#: Side of the box a first, small render fits an SVG in to learn its aspect ratio, when the
#: full render's box alone could exceed ``max_pixels``.
SVG_PROBE_SIZE = 256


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
            # The limit is max_pixels, checked below from the header before decoding; Pillow's own
            # hard guard (DecompressionBombError above 2 x Image.MAX_IMAGE_PIXELS) stays as a backstop.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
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
    except Image.DecompressionBombError as exc:
        raise InputImageError(f"{path}: image exceeds the limit of {max_pixels} pixels ({exc})") from None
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

    External resources resolve only inside the SVG's own folder: a reference to a file
    outside it (an absolute path, ``../``, a link out of the folder) or to a URL is refused
    before rendering (resvg itself would read any path). System fonts are not loaded
    (deterministic output whatever the machine has installed). Every render is fitted in a
    box, so no SVG, whatever its declared size or aspect ratio, renders beyond ``max_pixels``.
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

    folder = path.parent.resolve()
    intrinsic = _check_svg(path, text, folder)

    def rasterise(**size):
        try:
            png = resvg_py.svg_to_bytes(  # dpi 96, CSS's: resvg-py's default 0 fails on mm, in, pt
                svg_string=text, resources_dir=str(folder), skip_system_fonts=True, dpi=96.0, **size
            )
        except BaseException as exc:  # resvg raises ValueError, or a Rust panic
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            raise InputImageError(f"{path}: invalid SVG ({exc})") from None
        with Image.open(io.BytesIO(bytes(png))) as img:
            _check_size(path, img.width, img.height, max_pixels)
            return np.array(img.convert("RGBA"), dtype=np.uint8)

    if target_size is not None:
        box = int(target_size)
    elif intrinsic is not None:
        box = max(1, round(max(intrinsic)))  # resvg rounds its own size too
        _check_size(path, max(1, round(intrinsic[0])), max(1, round(intrinsic[1])), max_pixels)
    else:
        raise InputImageError(f"{path}: SVG gives no size (width and height, or a viewBox); give a target size")
    if box < 1:
        raise InputImageError(f"{path}: target size must be at least 1, got {target_size}")
    if box * box > max_pixels:
        # A 1 x N sliver fits, a square does not: learn the aspect ratio from a small render first.
        side = max(1, min(SVG_PROBE_SIZE, math.isqrt(max_pixels)))
        probe = rasterise(width=side, height=side)
        ph, pw = probe.shape[:2]
        long = max(pw, ph)
        w = math.ceil(box * (pw + 1) / long) if pw < long else box  # at most, from the probe's rounding
        h = math.ceil(box * (ph + 1) / long) if ph < long else box
        if w * h > max_pixels:
            raise InputImageError(f"{path}: rendered at {box} pixels it would be up to {w}x{h}, over the limit "
                                  f"of {max_pixels} pixels")
    # width and height together: resvg fits the drawing in the box, keeping its aspect ratio.
    return rasterise(width=box, height=box)


_URL = re.compile(r"[A-Za-z][A-Za-z0-9+.\-]*:")
_LENGTH = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(px|in|cm|mm|pt|pc|em|ex|%)?\s*")
_UNITS = {None: 1.0, "px": 1.0, "in": 96.0, "cm": 96 / 2.54, "mm": 96 / 25.4, "pt": 4 / 3, "pc": 16.0, "em": 16.0,
          "ex": 8.0}


def _check_svg(path: Path, text: str, folder: Path) -> tuple[float, float] | None:
    """Refuse references outside ``folder``; return the SVG's declared size (None if it gives none).

    Every ``href`` counts (``xlink:href`` or SVG 2's plain one, on any element but ``<a>``,
    entities expanded): a fragment (``#id``) or a ``data:`` URI is fine, a relative path must
    stay inside ``folder`` once links are resolved, and anything else is refused. (SVGs that
    an ``<image>`` embeds load no images of their own in resvg, so they need no check.)
    """
    parser = ElementTree.XMLPullParser(events=("start", "end"))
    size = None
    try:
        for start in range(0, len(text), 1 << 20):
            parser.feed(text[start : start + (1 << 20)])
            for event, element in parser.read_events():
                if event == "end":
                    element.clear()
                    continue
                if size is None:
                    size = _svg_size(element.attrib) or ()
                if element.tag.rpartition("}")[2] == "a":  # a hyperlink, never loaded
                    continue
                for name, value in element.attrib.items():
                    if name.rpartition("}")[2] == "href":
                        problem = _reference_problem(value, folder)
                        if problem:
                            shown = value if len(value) <= 80 else value[:77] + "..."
                            raise InputImageError(f"{path}: refers to {shown!r}, {problem}")
        parser.close()
    except ElementTree.ParseError as exc:
        raise InputImageError(f"{path}: invalid SVG ({exc})") from None
    return size or None


def _reference_problem(href: str, folder: Path) -> str | None:
    ref = href.strip()
    if not ref or ref.startswith("#") or ref[:5].lower() == "data:":
        return None
    if _URL.match(ref):
        return "a URL (SVG inputs never fetch anything; embed it as a data: URI or a file beside the SVG)"
    try:
        target = (folder / ref).resolve()
        if not target.is_relative_to(folder):
            return f"outside the SVG's folder {folder} (SVG inputs may only use files beside them)"
        if target.exists() and not target.is_file():
            return "not a regular file"
    except (OSError, RuntimeError, ValueError):  # too long, a loop of links, no permission
        return "a path that cannot be resolved"
    return None


def _svg_size(attrib) -> tuple[float, float] | None:
    """Width and height in px from the root's width, height and viewBox, as resvg sizes it."""
    view = None
    numbers = re.split(r"[\s,]+", attrib.get("viewBox", "").strip())
    try:
        if len(numbers) == 4:
            view = (float(numbers[2]), float(numbers[3]))
    except ValueError:
        pass
    sides = []
    for name, index in (("width", 0), ("height", 1)):
        found = _LENGTH.fullmatch(attrib.get(name, "100%"))
        if not found:
            return None
        value, unit = float(found[1]), found[2]
        if unit == "%":
            if view is None:
                return None
            value = view[index] * value / 100
        else:
            value *= _UNITS[unit]
        sides.append(value)
    if not all(math.isfinite(v) and v > 0 for v in sides):
        return None
    return sides[0], sides[1]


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
