"""Input readers: raster images through Pillow, SVG through resvg.

Every reader returns (H, W, 4) uint8 sRGB with straight alpha, and refuses images over
``max_pixels`` before decoding them (a decompression-bomb guard, as Pillow's own).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import struct
import sys
import warnings
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from mcdf import hookimpl
from mcdf.errors import InputImageError
from mcdf.fileio import FileTooLarge, NotRegularFile, open_regular, read_regular
from mcdf.limits import MAX_INPUT_PIXELS

#: Largest SVG file read, in bytes.
MAX_SVG_BYTES = 32 * 1024 * 1024
#: Side of the box a first, small render fits an SVG in to learn its aspect ratio, when the
#: full render's box alone could exceed ``max_pixels``.
SVG_PROBE_SIZE = 256
#: SVGs are drawn at this many times the size asked for, then area-reduced (:func:`_area_reduced`):
#: resvg's own antialiasing is off from the exact area coverage by up to about a tenth of a pixel
#: along edges (an inner stroke edge at 512 px: +0.08 px), and the encoder reads edge positions
#: from coverage. Drawn at 2x, a 512-px input places the edges of the 8x render about a third closer
#: to the truth (docs/robustness.md, "The SVG rasterisation size").
SVG_SUPERSAMPLE = 2
#: ... unless the drawing at that size would exceed this many pixels (then it is drawn at 1x).
SVG_SUPERSAMPLE_MAX_PIXELS = 4096 * 4096


def _check_size(path: Path, width: int, height: int, max_pixels: int) -> None:
    if width < 1 or height < 1:
        raise InputImageError(f"{path}: image has no pixels ({width}x{height})")
    if width * height > max_pixels:
        raise InputImageError(f"{path}: {width}x{height} image exceeds the limit of {max_pixels} pixels")


def load_raster(path, *, target_size: int | None = None, max_pixels: int = MAX_INPUT_PIXELS,
                max_memory: int | None = None, data: bytes | None = None, frame: int | None = None) -> np.ndarray:
    """Read a PNG, JPEG, WebP (the formats of :data:`RASTER_FORMATS`) as RGBA uint8.

    Parameters
    ----------
    path : path-like
        The file (named in every error).
    target_size : int, optional
        The working resolution: a raster whose longest side is larger is reduced so that it
        is this many pixels (:func:`reduce_rgba`, an area filter on premultiplied colour, so
        the antialiasing the sub-pixel edges rely on stays). A smaller raster is kept as it
        is (magnifying adds no detail). None: every raster at its own size.
    max_pixels : int, optional
        Refuse, from the header, rasters of more pixels than this.
    max_memory : int, optional
        Memory budget in bytes (default :func:`mcdf.budget.max_memory`): decoding at full size
        plus encoding at the working size must fit.
    data : bytes, optional
        The file's content, already read: it is decoded instead of the file.
    frame : int, optional
        Of an animated GIF, APNG or WebP, the frame to read (0 is the first), as a viewer
        shows it (Pillow composites each frame over the ones before as the file says).

    Returns
    -------
    (H, W, 4) ndarray of uint8
        sRGB with straight alpha.
    """
    path = Path(path)
    if target_size is not None and int(target_size) < 1:
        raise InputImageError(f"{path}: target size must be at least 1, got {target_size}")
    try:
        with warnings.catch_warnings(), _raster_source(path, data) as source:
            # The limit is max_pixels, checked below from the header before decoding; Pillow's own
            # hard guard (DecompressionBombError above 2 x Image.MAX_IMAGE_PIXELS) stays as a backstop.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(source, formats=RASTER_FORMATS) as img:
                _check_size(path, img.width, img.height, max_pixels)
                _check_memory(path, img.width, img.height, max_memory, target_size)
                reduce = target_size is not None and max(img.width, img.height) > target_size
                if frame is not None:
                    count = int(getattr(img, "n_frames", 1))
                    if not 0 <= frame < count:
                        raise InputImageError(f"{path}: has no frame {frame} (it has {count})")
                    img.seek(frame)
                if reduce and frame in (None, 0) and _decodes_directly(img):
                    small = _decode_reduced(source, img, int(target_size))
                    if small is not None:
                        return small
                img.load()
                rgba = _to_rgba(img, writable=not reduce)  # the reduction reads it only
        return reduce_rgba(rgba, int(target_size)) if reduce else rgba
    except InputImageError:
        raise
    except MemoryError:  # the budget is an estimate: an allocation may still fail
        raise InputImageError(f"{path}: out of memory decoding the image") from None
    except (FileNotFoundError, NotRegularFile) as exc:
        raise InputImageError(f"{path}: {_io_reason(exc)}") from None
    except UnidentifiedImageError:
        raise InputImageError(f"{path}: not an image Pillow can read") from None
    except Image.DecompressionBombError as exc:
        raise InputImageError(f"{path}: image exceeds the limit of {max_pixels} pixels ({exc})") from None
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombWarning, Image.DecompressionBombError) as exc:
        raise InputImageError(f"{path}: cannot decode image ({exc})") from None


def raster_frames(path, *, data: bytes | None = None) -> int:
    """How many frames an animated GIF, APNG or WebP holds (1 for a still image or one Pillow cannot read).

    Only the header and the frame table are read, not the pixels; a file that cannot be read
    counts 1, and :func:`load_raster` reports what is wrong with it.
    """
    path = Path(path)
    try:
        with _raster_source(path, data) as source, Image.open(source, formats=RASTER_FORMATS) as img:
            return max(1, int(getattr(img, "n_frames", 1)))
    except Exception:  # noqa: BLE001  (reported by load_raster, with the file's name)
        return 1


def reduced_shape(width: int, height: int, longest: int) -> tuple[int, int]:
    """``(width, height)`` scaled so that the longer side is ``longest`` (each side at least 1)."""
    scale = longest / max(width, height, 1)
    return max(1, round(width * scale)), max(1, round(height * scale))


def _decodes_directly(img: Image.Image) -> bool:
    """Whether OpenCV decodes this still 8-bit RGB or RGBA PNG to the pixels Pillow would (no palette, no colour key)."""
    return (img.format == "PNG" and img.mode in ("RGB", "RGBA") and int(getattr(img, "n_frames", 1)) == 1
            and "transparency" not in img.info)


#: The last 12 bytes of every complete PNG: the empty IEND chunk and its CRC.
_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"


@contextlib.contextmanager
def _quiet_stderr():
    """File descriptor 2 to /dev/null for the block: libpng writes its errors there directly."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _decode_reduced(source, img: Image.Image, longest: int) -> np.ndarray | None:
    """A large PNG decoded by OpenCV straight into an array and reduced (:func:`reduce_rgba`); None to fall back.

    Pillow's decoding and its copy into an array cost about twice OpenCV's decoding of the
    same PNG into an array (4096x4096: 1.7 + 0.4 s against 1.0 s), and the pixels are the
    same: a PNG is lossless and the file's 8-bit samples are what both return.
    """
    source.seek(0)
    data = source.read()
    channels = 4 if img.mode == "RGBA" else 3
    decoded = _decode_png(data, img, channels)
    del data
    if decoded is None:
        return None
    if channels == 3:  # opaque: the area filter on colour alone
        small = cv2.resize(decoded, reduced_shape(img.width, img.height, longest), interpolation=cv2.INTER_AREA)
        return cv2.cvtColor(small, cv2.COLOR_BGR2RGBA)
    return cv2.cvtColor(_reduce_premultiplied(decoded, longest), cv2.COLOR_BGRA2RGBA)


def reduce_rgba(rgba: np.ndarray, longest: int) -> np.ndarray:
    """Reduce straight-alpha RGBA so that its longest side is ``longest``, with an area filter.

    Colour is averaged premultiplied (``cv2.INTER_AREA`` on ``rgb * alpha / 255``), so
    transparent pixels lend no colour to edges and the antialiasing of the full-size raster
    becomes the coverage of the reduced one. (8-bit premultiplied colour: a 4096x4096 input
    is reduced in about 0.4 s; the straight colour of a pixel of alpha ``a`` is then within
    ``128 / a`` levels, exact for opaque ones.)

    Parameters
    ----------
    rgba : (H, W, 4) ndarray of uint8
    longest : int
        The longer side of the result, at most the input's.

    Returns
    -------
    (h, w, 4) ndarray of uint8
    """
    return _reduce_premultiplied(rgba, longest)


#: Rows of the input premultiplied at once by :func:`_reduce_premultiplied` (about the size of a
#: cache, not of the image).
REDUCE_STRIP_ROWS = 256


def _reduce_premultiplied(image: np.ndarray, longest: int) -> np.ndarray:
    """:func:`reduce_rgba` of 4-channel colour with alpha last (RGBA or BGRA; the colour channels' order is kept).

    Where the reduction is by a whole factor vertically, the input is premultiplied and
    reduced a strip of rows at a time (each a whole number of output rows: the same
    averages as all at once, without a premultiplied copy of the whole input).
    """
    h, w = image.shape[:2]
    size = reduced_shape(w, h, longest)
    factor = h // size[1]
    if factor * size[1] == h and factor > 1:
        rows = max(1, REDUCE_STRIP_ROWS // factor) * factor
        small = np.concatenate([_premultiply_and_reduce(image[y : y + rows], (size[0], min(rows, h - y) // factor))
                                for y in range(0, h, rows)])
    else:
        small = _premultiply_and_reduce(image, size)
    small = small.astype(np.float32)
    cover = small[..., 3:4]
    rgb = np.where(cover > 0, small[..., :3] * 255 / np.maximum(cover, 1), 0)
    out = np.concatenate([rgb, cover], axis=2)
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def _premultiply_and_reduce(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """8-bit premultiplied colour (``c * alpha / 255``, rounded) of 4-channel ``image``, area-reduced to ``size``."""
    alpha = np.ascontiguousarray(image[..., 3])
    weights = cv2.merge([alpha, alpha, alpha, np.full_like(alpha, 255)])
    premultiplied = cv2.multiply(np.ascontiguousarray(image), weights, scale=1 / 255)
    return cv2.resize(premultiplied, size, interpolation=cv2.INTER_AREA)


#: The raster formats decoded (Pillow's names), by the content, never by the suffix alone:
#: an EPS or PostScript file named ``.png`` must not reach Ghostscript, nor any other of
#: Pillow's plugins a sprite never needs.
RASTER_FORMATS = ("PNG", "JPEG", "WEBP", "BMP", "GIF", "TIFF", "TGA")
#: Largest raster input file read into memory at once (``data`` of a pipeline item).
MAX_RASTER_BYTES = 256 << 20


def _raster_source(path: Path, data: bytes | None):
    """A binary file object of the input: ``data`` if given, else the regular file (FIFOs refused)."""
    return io.BytesIO(data) if data is not None else open_regular(path)


#: Peak bytes per pixel of decoding a raster at full size and reducing it (Pillow's image, its
#: RGBA copy, and the weights and premultiplied copy the area filter reads).
DECODE_BYTES_PER_PIXEL = 16


def _check_memory(path: Path, width: int, height: int, max_memory: int | None,
                  target_size: int | None = None) -> None:
    """Refuse, from the header, an input whose decoding and encoding would exceed the memory budget."""
    from mcdf import budget

    if target_size is None or max(width, height) <= target_size:
        budget.check(path, budget.encode_bytes(width, height), f"a {width}x{height} input to encode", max_memory)
        return
    w, h = reduced_shape(width, height, int(target_size))
    budget.check(path, max(DECODE_BYTES_PER_PIXEL * width * height, budget.encode_bytes(w, h)),
                 f"a {width}x{height} input to decode and encode at {w}x{h}", max_memory)


def _to_rgba(img: Image.Image, *, writable: bool = True) -> np.ndarray:
    if img.mode in ("I;16", "I;16B", "I;16L", "I"):  # 16-bit greyscale: keep the top 8 bits
        grey = np.asarray(img, dtype=np.int64)
        grey = grey >> 8 if grey.max(initial=0) > 255 else grey
        grey = np.clip(grey, 0, 255).astype(np.uint8)
        return np.dstack([grey, grey, grey, np.full_like(grey, 255)])
    if img.mode == "CMYK":
        img = img.convert("RGB")
    if img.mode != "RGBA":  # convert() would copy an RGBA image too
        img = img.convert("RGBA")
    return np.array(img, dtype=np.uint8) if writable else np.asarray(img, dtype=np.uint8)


def load_svg(path, *, target_size: int | None = 512, max_pixels: int = MAX_INPUT_PIXELS,
             max_memory: int | None = None, data: bytes | None = None, supersample: int | None = None) -> np.ndarray:
    """Rasterise an SVG with resvg so that its longest side is ``target_size`` pixels.

    It is drawn at ``supersample`` (default :data:`SVG_SUPERSAMPLE`) times that size and
    area-reduced (premultiplied), so that its antialiasing is nearer the area each shape covers
    of a pixel, which the encoder reads edge positions from (resvg's own is off by up to about a
    tenth of a pixel); drawings that would then exceed :data:`SVG_SUPERSAMPLE_MAX_PIXELS`,
    ``max_pixels`` or the memory budget are drawn at 1x.

    External resources resolve only inside the SVG's own folder: a reference to a file
    outside it (an absolute path, ``../``, a link out of the folder) or to a URL is refused
    before rendering (resvg itself would read any path). System fonts are not loaded
    (deterministic output whatever the machine has installed). Every render is fitted in a
    box, so no SVG, whatever its declared size or aspect ratio, renders beyond ``max_pixels``;
    images it embeds (``data:`` URIs) or references (files beside it) are held to
    ``max_pixels`` too, from their headers, before rendering.

    resvg runs in a child process (:mod:`mcdf.sandbox`) limited to the memory budget
    (``max_memory``, default :func:`mcdf.budget.max_memory`) and
    :data:`mcdf.budget.MAX_SVG_SECONDS`: an SVG that crashes it (deep nesting overflowing its
    stack, an allocation it cannot make) is one :class:`InputImageError`, never the end of
    the process. The text is decoded as its byte-order mark or XML declaration says (UTF-8,
    UTF-16, UTF-32, ISO-8859-1, ...). ``data``, when given, is the file's content, already
    read (so that what is hashed is what is decoded); the file is then not read again.
    """
    from mcdf import budget

    path = Path(path)
    limit = budget.max_memory(max_memory)
    if data is None:
        try:
            data = read_regular(path, MAX_SVG_BYTES)
        except FileTooLarge:
            raise InputImageError(f"{path}: SVG larger than {MAX_SVG_BYTES} bytes") from None
        except OSError as exc:
            raise InputImageError(f"{path}: {_io_reason(exc)}") from None
    elif len(data) > MAX_SVG_BYTES:
        raise InputImageError(f"{path}: SVG larger than {MAX_SVG_BYTES} bytes")
    text = _svg_text(path, data)

    folder = path.parent.resolve()
    intrinsic = _check_svg(path, text, folder, max_pixels)

    def rasterise(width: int, height: int, expected: tuple[int, int] | None = None, reduce_by: int = 1) -> np.ndarray:
        # the render's pixels, the PNG and its decoding: about 8 bytes a pixel of what it gives
        w, h = expected or (width, height)
        budget.check(path, 8 * w * h, f"rendering the SVG at {w}x{h}", limit)
        png = _render_isolated(path, text, folder, width, height, limit)
        try:
            with Image.open(io.BytesIO(png), formats=["PNG"]) as img:
                _check_size(path, img.width, img.height, max_pixels)
                bgra = _decode_bgra(png, img)
                if bgra is None:
                    rgba = np.array(img.convert("RGBA"), dtype=np.uint8)
        except (OSError, ValueError, SyntaxError) as exc:
            raise InputImageError(f"{path}: SVG renderer returned no image ({exc})") from None
        if bgra is None:
            return rgba if reduce_by == 1 else _area_reduced(rgba, reduce_by)
        # the area filter works on each channel alone: reduced in OpenCV's order, reordered once small
        return cv2.cvtColor(bgra if reduce_by == 1 else _area_reduced(bgra, reduce_by), cv2.COLOR_BGRA2RGBA)

    if target_size is not None:
        box = int(target_size)
    elif intrinsic is not None:
        box = max(1, round(max(intrinsic)))  # resvg rounds its own size too
        _check_size(path, max(1, round(intrinsic[0])), max(1, round(intrinsic[1])), max_pixels)
    else:
        raise InputImageError(f"{path}: SVG gives no size (width and height, or a viewBox); give a target size")
    if box < 1:
        raise InputImageError(f"{path}: target size must be at least 1, got {target_size}")
    expected = None
    if box * box > max_pixels or budget.encode_bytes(box, box) > limit:
        # A 1 x N sliver fits, a square does not: learn the aspect ratio from a small render first.
        side = max(1, min(SVG_PROBE_SIZE, math.isqrt(max_pixels)))
        probe = rasterise(side, side)
        ph, pw = probe.shape[:2]
        long = max(pw, ph)
        w = math.ceil(box * (pw + 1) / long) if pw < long else box  # at most, from the probe's rounding
        h = math.ceil(box * (ph + 1) / long) if ph < long else box
        if w * h > max_pixels:
            raise InputImageError(f"{path}: rendered at {box} pixels it would be up to {w}x{h}, over the limit "
                                  f"of {max_pixels} pixels")
        budget.check(path, budget.encode_bytes(w, h), f"a {w}x{h} input (the SVG rendered at {box} pixels) "
                                                      f"to encode", limit)
        expected = (w, h)
    # width and height together: resvg fits the drawing in the box, keeping its aspect ratio.
    k = SVG_SUPERSAMPLE if supersample is None else int(supersample)
    if k < 1:
        raise ValueError(f"supersample must be at least 1, got {supersample}")
    if k == 1 or expected is not None or (k * box) ** 2 > min(max_pixels, SVG_SUPERSAMPLE_MAX_PIXELS) \
            or 8 * (k * box) ** 2 > limit:
        return rasterise(box, box, expected)
    return rasterise(k * box, k * box, reduce_by=k)


def _decode_bgra(png: bytes, img: Image.Image) -> np.ndarray | None:
    """The renderer's RGBA PNG decoded by OpenCV, (H, W, 4) BGRA, the same samples as Pillow's; None to fall back.

    About 15 ms less CPU than Pillow's decoding and its copy into an array for a 1024 x 1024
    drawing (the quick start's SVGs at 2x), with the colour order swapped once on the reduced image.
    """
    if img.mode != "RGBA" or not _decodes_directly(img):
        return None
    return _decode_png(png, img, 4)


def _decode_png(data: bytes, img: Image.Image, channels: int) -> np.ndarray | None:
    """OpenCV's decoding of the PNG bytes ``data`` (BGR or BGRA, ``img``'s samples); None to fall back to Pillow.

    None where the file is truncated or damaged (Pillow reports it in one line; libpng would print
    to stderr) or OpenCV's array is not ``img``'s size with ``channels`` 8-bit channels.
    """
    if not data.endswith(_PNG_END):
        return None
    with _quiet_stderr():
        decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if (decoded is None or decoded.dtype != np.uint8 or decoded.shape[:2] != (img.height, img.width)
            or (decoded.shape[2] if decoded.ndim == 3 else 1) != channels):
        return None
    return decoded


def _area_reduced(image: np.ndarray, k: int) -> np.ndarray:
    """``image`` drawn at ``k`` times the size, as drawn at 1x: each k x k block averaged, premultiplied.

    A side that is not a multiple of ``k`` (the short side of a drawing that is not square:
    resvg rounds it up) is padded with transparency to the next multiple, as drawing at 1x
    rounds it up: the drawing keeps its size and place.
    """
    h, w = image.shape[:2]
    out_h, out_w = -(-h // k), -(-w // k)
    if (h, w) != (out_h * k, out_w * k):
        fitted = np.zeros((out_h * k, out_w * k, 4), np.uint8)
        fitted[:h, :w] = image
        image = fitted
    return _reduce_premultiplied(image, max(out_w, out_h))


#: The child program that renders an SVG. Its stdin (:func:`_child_input`): a line ``WIDTH HEIGHT
#: DPI STACK SKIP_SYSTEM_FONTS FOLDER_BYTES``, the resources folder (that many bytes of UTF-8),
#: then the SVG's UTF-8 text. Not JSON: importing :mod:`json` (and the regular expressions and
#: enums it imports) was 24 of the child's 48 ms of CPU before it drew anything, once per SVG.
_RESVG_CHILD = r"""
import threading
_raw = sys.stdin.buffer.read()
_head, _, _rest = _raw.partition(b"\n")
_width, _height, _dpi, _stack, _skip, _folder_bytes = _head.split()
_options = {"width": int(_width), "height": int(_height), "dpi": float(_dpi), "skip_system_fonts": _skip == b"1",
            "resources_dir": _rest[:int(_folder_bytes)].decode("utf-8", "surrogateescape")}
_stack, _svg = int(_stack), _rest[int(_folder_bytes):]
import resvg_py
# resvg recurses once per nesting level: 300 nested <g> overflow the main thread's 8 MiB stack
# (SIGSEGV). A thread with a large stack renders every depth its parser accepts (1024 levels).
threading.stack_size(_stack)
_out = []
def _work():
    try:
        _out.append(bytes(resvg_py.svg_to_bytes(svg_string=_svg.decode("utf-8"), **_options)))
    except BaseException as exc:  # resvg raises ValueError, or a Rust panic
        _out.append(exc)
_thread = threading.Thread(target=_work)
_thread.start()
_thread.join()
_result = _out[0] if _out else RuntimeError("no result")
if isinstance(_result, BaseException):
    _text = str(_result) if isinstance(_result, ValueError) else f"{type(_result).__name__}: {_result}"
    sys.stderr.write(" ".join(_text.split()) + "\n")
    sys.exit(3)
sys.stdout.buffer.write(_result)
"""
#: Stack of the child's rendering thread (counted in its memory limit).
SVG_STACK_BYTES = 256 << 20


def _render_isolated(path: Path, text: str, folder: Path, width: int, height: int, limit: int) -> bytes:
    """PNG bytes of ``text`` rendered by resvg in a limited child process; InputImageError on any failure."""
    from mcdf import budget
    from mcdf.sandbox import ChildFailed, run_child

    stack = min(SVG_STACK_BYTES, max(1 << 20, limit // 4))
    payload = _child_input(text, folder, width, height, stack)
    try:
        return run_child(_RESVG_CHILD, payload, max_memory=limit, max_seconds=budget.MAX_SVG_SECONDS,
                         modules=("resvg_py",))
    except ChildFailed as exc:
        if exc.kind == "error":
            raise InputImageError(f"{path}: invalid SVG ({exc.detail})") from None
        raise InputImageError(f"{path}: SVG renderer {exc.detail}; the SVG is too large, too deep or "
                              f"malformed") from None


def _child_input(text: str, folder: Path, width: int, height: int, stack: int) -> bytes:
    """The stdin of :data:`_RESVG_CHILD`: resvg's options, the resources folder, the SVG's text.

    The options: the size, CSS's 96 dpi (resvg-py's default 0 fails on mm), no system fonts,
    and the stack of the rendering thread.
    """
    folder_bytes = str(folder).encode("utf-8", "surrogateescape")
    head = f"{int(width)} {int(height)} {96.0!r} {int(stack)} 1 {len(folder_bytes)}\n".encode()
    return head + folder_bytes + text.encode("utf-8")


#: Byte-order marks and the codecs they select (the longest first: UTF-32-LE's starts like UTF-16-LE's).
_BOMS = ((b"\x00\x00\xfe\xff", "utf-32-be"), (b"\xff\xfe\x00\x00", "utf-32-le"), (b"\xef\xbb\xbf", "utf-8-sig"),
         (b"\xfe\xff", "utf-16-be"), (b"\xff\xfe", "utf-16-le"))
#: Without a BOM, the first characters ``<?`` in a 2- or 4-byte encoding (XML 1.0, appendix F).
_SIGNATURES = ((b"\x00\x00\x00<", "utf-32-be"), (b"<\x00\x00\x00", "utf-32-le"), (b"\x00<\x00?", "utf-16-be"),
               (b"<\x00?\x00", "utf-16-le"))
_DECLARATION = re.compile(r"""\A\s*<\?xml[^>]*?\bencoding\s*=\s*["']([A-Za-z][A-Za-z0-9._\-]*)["']""")


def _svg_text(path: Path, data: bytes) -> str:
    """Decode an SVG as XML does: byte-order mark, else the declaration's encoding, else UTF-8.

    The declaration is rewritten to say UTF-8 afterwards, since the text handed on (to expat
    and resvg) is Unicode, no longer bytes in the declared encoding.
    """
    import codecs

    encoding = next((name for bom, name in _BOMS if data.startswith(bom)), None)
    encoding = encoding or next((name for sig, name in _SIGNATURES if data.startswith(sig)), None)
    declared = None
    if encoding is None:
        found = _DECLARATION.match(data[:512].decode("latin-1"))
        declared = found[1] if found else None
        encoding = declared or "utf-8"
    try:
        codec = codecs.lookup(encoding)
    except LookupError:
        raise InputImageError(f"{path}: SVG declares an unknown encoding {encoding!r}") from None
    if declared is not None and codec.name.startswith(("utf-16", "utf-32")):
        # "UTF-16" declared in ASCII bytes: the bytes contradict the declaration.
        raise InputImageError(f"{path}: SVG declares encoding {declared!r} but is written in a 1-byte encoding")
    try:
        text = data.decode(codec.name)
    except UnicodeDecodeError as exc:
        raise InputImageError(f"{path}: SVG is not valid {declared or codec.name} text (byte {exc.start})") from None
    text = text.lstrip("\ufeff")
    found = _DECLARATION.match(text)
    return text[: found.start(1)] + "UTF-8" + text[found.end(1):] if found else text


def _io_reason(exc: OSError) -> str:
    """One line for an OSError reading an input: 'no such file', 'a FIFO (named pipe), not a regular file'."""
    if isinstance(exc, FileNotFoundError):
        return "no such file"
    if isinstance(exc, NotRegularFile):
        return exc.strerror
    return f"cannot read ({exc.strerror or exc})"


_URL = re.compile(r"[A-Za-z][A-Za-z0-9+.\-]*:")
_LENGTH = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(px|in|cm|mm|pt|pc|em|ex|%)?\s*")
_UNITS = {None: 1.0, "px": 1.0, "in": 96.0, "cm": 96 / 2.54, "mm": 96 / 25.4, "pt": 4 / 3, "pc": 16.0, "em": 16.0,
          "ex": 8.0}


def _check_svg(path: Path, text: str, folder: Path, max_pixels: int = MAX_INPUT_PIXELS) -> tuple[float, float] | None:
    """Refuse references outside ``folder``; return the SVG's declared size (None if it gives none).

    Every ``href`` counts (``xlink:href`` or SVG 2's plain one, on any element but ``<a>``,
    entities expanded): a fragment (``#id``) or a ``data:`` URI is fine, a relative path must
    stay inside ``folder`` once links are resolved, and anything else is refused. (SVGs that
    an ``<image>`` embeds load no images of their own in resvg, so they need no check.) A
    raster image that a ``data:`` URI holds or a file reference names is refused when its
    header declares more than ``max_pixels`` pixels: resvg would decode it whole.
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
                        problem = _reference_problem(value, folder) or _image_problem(value, folder, max_pixels)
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


#: Raster formats resvg decodes in an ``<image>`` (an SVG it renders itself, at the element's size).
_SVG_IMAGE_FORMATS = ["PNG", "JPEG", "GIF", "WEBP"]


def _image_problem(href: str, folder: Path, max_pixels: int) -> str | None:
    """Why the raster image ``href`` names may not be drawn (over ``max_pixels``), or None.

    Only its header is read (Pillow's lazy open): a ``data:`` URI's payload is decoded (at
    most :data:`MAX_SVG_BYTES`, the SVG's own limit), a file beside the SVG is opened as a
    regular file. Anything that is not a raster image Pillow recognises is left to resvg.
    """
    import base64
    import binascii
    from urllib.parse import unquote_to_bytes

    ref = href.strip()
    try:
        if ref[:5].lower() == "data:":
            meta, comma, payload = ref[5:].partition(",")
            if not comma:
                return None
            if meta.lower().rstrip().endswith(";base64"):
                raw = base64.b64decode("".join(payload.split()) + "==", validate=False)
            else:
                raw = unquote_to_bytes(payload)
            source = io.BytesIO(raw)
        elif not ref or ref.startswith("#") or _URL.match(ref):
            return None
        else:
            target = (folder / ref).resolve()
            if not target.is_file():
                return None
            source = open_regular(target)
    except (binascii.Error, ValueError, OSError, RuntimeError):
        return None
    try:
        with source, warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(source, formats=_SVG_IMAGE_FORMATS) as img:
                width, height = img.size
    except Image.DecompressionBombError as exc:  # over Pillow's own guard, which says only how many pixels
        found = re.search(r"\((\d+) pixels\)", str(exc))
        return f"an image of {found[1] if found else 'too many'} pixels, over the limit of {max_pixels} pixels"
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, struct.error):
        return None
    if width * height > max_pixels:
        return f"a {width}x{height} image, over the limit of {max_pixels} pixels"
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
        frames=raster_frames,
    )
    register("source", "svg", load_svg, description="SVG through resvg", suffixes=(".svg",))
