"""``exr``: one OpenEXR file holding every channel of a ``.mcdf``, for compositing and DCC tools.

``spec/exports.md#exr`` is the normative description. One module per format, as Pillow's
format plugins: :func:`write_exr`, :func:`read_exr` (the exact inverse) and :func:`accept`.

Channels use layer names that Nuke, Blender and other tools group into layers:
``fields.R/G/B/A`` (region fields 1-4), ``outline.Y`` and, for a file with corner channels
(``cRNR``), ``corners.R/G`` (K1, K2) as FLOAT samples ``q / (2^bits - 1)``
(binary32 holds every 8- and 16-bit level exactly, and ``round(v * (2^bits - 1))`` gives ``q``
back), ``indices.R/G/B/A`` (region indices 1-4) and ``outline_index.Y`` as UINT samples. The
CLUT, parameters, sample precision, source size and ``info`` are one JSON string attribute,
``mcdf``. ZIP compression (lossless). Written and read with the ``OpenEXR`` package (3.3+
API: ``OpenEXR.File``).

The OpenEXR binding prints its errors and warnings (to ``sys.stdout``, and from its C++ core
straight to file descriptors 1 and 2) and then often returns an empty part instead of
raising; :func:`read_exr` catches that output (:func:`_library_output`) and turns it into one
McdfFormatError line.
"""

from __future__ import annotations

import ctypes
import io
import json
import os
import sys
import tempfile
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np

from mcdf import budget
from mcdf.atomic import atomic_output
from mcdf.fileio import NotRegularFile, open_regular
from mcdf.errors import McdfError
from mcdf.formats.mcdf_container import MAX_FILE_BYTES
from mcdf.formats.sidecar import (
    CORNERS_FORMAT_VERSION,
    STROKE_CORNERS_FORMAT_VERSION,
    corners_format_version,
    WRITER,
    check_dimensions,
    check_format_version,
    check_info,
    check_keys,
    check_str,
    fail,
    is_int,
    loads_json,
    params_from_dict,
    source_size_from,
)
from mcdf.model import McdfImage

FORMAT = "exr"
SUFFIX = ".exr"
LAYOUTS: tuple[str, ...] = ()  # one file of named channels, no texture layouts
DEFAULT_LAYOUT = None

#: First four bytes of every OpenEXR file.
MAGIC = b"\x76\x2f\x31\x01"
ATTRIBUTE = "mcdf"
FIELD_CHANNELS = tuple(f"fields.{c}" for c in "RGBA")  # region fields 1-4
INDEX_CHANNELS = tuple(f"indices.{c}" for c in "RGBA")  # region indices 1-4
OUTLINE_CHANNEL = "outline.Y"
OUTLINE_INDEX_CHANNEL = "outline_index.Y"
CORNER_CHANNELS = ("corners.R", "corners.G")  # corner channels K1, K2 (spec/exports.md#corners)
#: Peak bytes an import takes per texel for the two corner channels, beyond budget.EXR_BYTES_PER_TEXEL:
#: 4 bytes each as decoded, and the image's own 2 bytes.
CORNER_EXR_BYTES_PER_TEXEL = 10
_META_KEYS = ("format", "format_version", "writer", "params", "lut", "sample_bits", "source_size", "info")


def _openexr():
    import OpenEXR  # imported on first use: ``import mcdf`` stays light

    return OpenEXR


def _lossless(OpenEXR) -> set:
    """Compressions that keep FLOAT and UINT samples exactly (PXR24, B44, DWA round or drop bits)."""
    names = ("NO_COMPRESSION", "RLE_COMPRESSION", "ZIPS_COMPRESSION", "ZIP_COMPRESSION", "PIZ_COMPRESSION",
             "ZSTD_COMPRESSION")
    return {getattr(OpenEXR, n) for n in names if hasattr(OpenEXR, n)}


def accept(path) -> bool:
    """Is ``path`` an OpenEXR file (by its first four bytes)?"""
    try:
        with open_regular(path) as f:  # a FIFO named x.exr must not block the sniffing
            return f.read(4) == MAGIC
    except OSError:
        return False


def write_exr(image: McdfImage, path, *, layout: str | None = None) -> None:
    """Write ``image`` to the OpenEXR file ``path`` atomically (temporary file, then rename)."""
    if layout is not None:
        raise McdfError(f"the {FORMAT} format holds the channels themselves, it has no texture layouts "
                        f"(got layout {layout!r})")
    image.validate()
    OpenEXR = _openexr()
    field_max = np.iinfo(image.region_fields.dtype).max
    channels = {name: _unorm_to_float(image.region_fields[k], field_max) for k, name in enumerate(FIELD_CHANNELS)}
    channels.update({name: image.region_indices[k].astype(np.uint32) for k, name in enumerate(INDEX_CHANNELS)})
    bits = {"fields": 8 * image.region_fields.dtype.itemsize}
    if image.outline is not None:
        channels[OUTLINE_CHANNEL] = _unorm_to_float(image.outline, np.iinfo(image.outline.dtype).max)
        bits["outline"] = 8 * image.outline.dtype.itemsize
    if image.outline_indices is not None:
        channels[OUTLINE_INDEX_CHANNEL] = image.outline_indices.astype(np.uint32)
    if image.corners is not None:
        channels.update({name: _unorm_to_float(image.corners[k], 255) for k, name in enumerate(CORNER_CHANNELS)})
    meta = {
        "format": FORMAT,
        "format_version": corners_format_version(image.params) if image.corners is not None else 1,
        "writer": WRITER,
        "params": image.params.to_dict(),
        "lut": image.lut.tolist(),
        "sample_bits": bits,
        "source_size": [int(v) for v in image.source_size],
        "info": image.info,
    }
    check_info(path, image.info)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              ATTRIBUTE: json.dumps(meta, separators=(",", ":"), allow_nan=False)}
    with atomic_output(path, suffix=SUFFIX) as tmp:
        try:
            with OpenEXR.File(header, channels) as exr:
                exr.write(str(tmp))
        except (RuntimeError, ValueError, TypeError) as exc:
            raise McdfError(f"{path}: cannot write OpenEXR file ({exc})") from None


def _unorm_to_float(samples: np.ndarray, top: int) -> np.ndarray:
    return (samples.astype(np.float64) / top).astype(np.float32)


def _float_to_unorm(where, name: str, values: np.ndarray, dtype) -> np.ndarray:
    top = np.iinfo(dtype).max
    if not np.all(np.isfinite(values)) or values.min(initial=0.0) < 0.0 or values.max(initial=0.0) > 1.0:
        raise fail(where, f"channel {name} holds values outside [0, 1] (or NaN)")
    return np.rint(values.astype(np.float64) * top).astype(dtype)


class _Captured:
    text = ""


@contextmanager
def _library_output():
    """Collect what the OpenEXR binding prints while the block runs, instead of showing it.

    It prints at two levels: its Python layer through ``sys.stdout`` (``Warning: Exception
    raised reading pixel data ...``) and the C++ core to file descriptors 1 and 2 (``...
    (EXR_ERR_CORRUPT_CHUNK) ...``). Both are caught; the text is in the yielded object's
    ``text`` afterwards. Where the descriptors cannot be duplicated (closed), only the Python
    level is. Output of other threads in the meantime is caught too (a read is short, and
    mcdf's batches run in processes, not threads).
    """
    captured = _Captured()
    python_level = io.StringIO()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:
        saved = None
    with tempfile.TemporaryFile() as sink:
        try:
            if saved is not None:
                os.dup2(sink.fileno(), 1)
                os.dup2(sink.fileno(), 2)
            with redirect_stdout(python_level), redirect_stderr(python_level):
                yield captured
        finally:
            if saved is not None:
                _flush_c_streams()  # C stdio buffers: flush them while fd 1 is still the sink
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
                os.close(saved[0])
                os.close(saved[1])
            sink.seek(0)
            captured.text = python_level.getvalue() + sink.read(8192).decode("utf-8", "replace")


def _flush_c_streams() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no C library to call (not a POSIX platform)
        pass


def _first_line(text: str) -> str:
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    # the library's own message ("... (EXR_ERR_CORRUPT_CHUNK) ...") says most; drop the file name it starts with
    for line in lines:
        if "EXR_ERR" in line:
            return line.split(": ", 1)[-1]
    return lines[0] if lines else ""


def _open(where: Path, OpenEXR, **options):
    """``OpenEXR.File(path, ...)`` that fails with one McdfFormatError line, whatever the library prints."""
    exr = None
    error = None
    with _library_output() as out:
        try:
            exr = OpenEXR.File(str(where), **options)
            parts = exr.parts
            channels = exr.channels() if not options.get("header_only") else None
            header = exr.header()
        except Exception as exc:  # RuntimeError, ValueError, UnicodeDecodeError from a corrupt header ...
            error = exc
    noise = _first_line(out.text)
    if error is not None or noise:
        if isinstance(error, UnicodeDecodeError):  # the binding decodes names and string attributes as UTF-8
            detail = f"a channel name or string attribute is not UTF-8 text (byte {error.start})"
        elif isinstance(error, MemoryError):
            detail = "the header declares more than can be allocated"
        else:
            detail = noise or " ".join(f"{error}".split()) or type(error).__name__
        raise fail(where, f"corrupt or unreadable OpenEXR file ({detail})")
    return parts, header, channels


def read_exr(path) -> McdfImage:
    """Read an OpenEXR file written by :func:`write_exr`; McdfFormatError naming the file on any problem.

    The header is read and checked first (one single-part scanline or tiled image at the
    origin, within the texel limits, lossless compression, the ``mcdf`` attribute, exactly the
    expected channels with the expected types) before any pixel is decoded, and the samples'
    memory is checked against the budget (:mod:`mcdf.budget`) before they are.
    """
    path = Path(path)
    try:
        return _read_exr(path)
    except UnicodeDecodeError as exc:  # the binding decodes channel names lazily, as UTF-8
        raise fail(path, f"corrupt OpenEXR header: a channel name or string attribute is not UTF-8 text "
                         f"(byte {exc.start})") from None
    except MemoryError:
        raise fail(path, "corrupt OpenEXR file: it declares more than can be allocated") from None


def _read_exr(path: Path) -> McdfImage:
    try:
        with open_regular(path) as f:  # regular files only: a FIFO would block the library's open
            size = os.fstat(f.fileno()).st_size
            magic = f.read(4)
    except FileNotFoundError:
        raise fail(path, "no such file") from None
    except IsADirectoryError:
        raise fail(path, "is a folder, not an OpenEXR file") from None
    except NotRegularFile as exc:
        if os.path.isdir(path):
            raise fail(path, "is a folder, not an OpenEXR file") from None
        raise fail(path, f"is {exc.strerror}") from None
    except OSError as exc:
        raise fail(path, f"cannot read ({exc.strerror or exc})") from None
    if magic != MAGIC:
        raise fail(path, "not an OpenEXR file (bad magic number)")
    if size > MAX_FILE_BYTES:
        raise fail(path, f"file of {size} bytes exceeds the limit of {MAX_FILE_BYTES}")
    OpenEXR = _openexr()
    parts, header, _ = _open(path, OpenEXR, header_only=True)
    if len(parts) != 1:
        raise fail(path, f"has {len(parts)} parts; an mcdf OpenEXR file has one")
    if header.get("type") not in (OpenEXR.scanlineimage, OpenEXR.tiledimage):
        raise fail(path, f"is a {header.get('type')} image; an mcdf OpenEXR file is a flat scanline image")
    (x0, y0), (x1, y1) = (tuple(int(v) for v in corner) for corner in header["dataWindow"])
    if (x0, y0) != (0, 0):
        raise fail(path, f"data window starts at ({x0}, {y0}), not at the origin")
    width, height = x1 + 1, y1 + 1
    check_dimensions(path, width, height)
    if header.get("compression") not in _lossless(OpenEXR):
        raise fail(path, f"{header.get('compression')} is lossy; mcdf OpenEXR files use lossless compression")
    meta, params, lut, source_size, info, bits = _parse_meta(path, header.get(ATTRIBUTE))
    expected = {**{n: np.float32 for n in FIELD_CHANNELS}, **{n: np.uint32 for n in INDEX_CHANNELS}}
    if params.outline_metric != "none":
        expected[OUTLINE_CHANNEL] = np.float32
    optional = {OUTLINE_INDEX_CHANNEL: np.uint32} if params.outline_metric != "none" else {}
    names = [c.name for c in header.get("channels", [])]
    has_corners = any(n in names for n in CORNER_CHANNELS)
    if has_corners:  # both or neither (spec/exports.md#corners)
        expected.update({n: np.float32 for n in CORNER_CHANNELS})
        if meta["format_version"] < CORNERS_FORMAT_VERSION:
            raise fail(path, f"corner channels need format_version {CORNERS_FORMAT_VERSION}, "
                             f"got {meta['format_version']}")
    missing = sorted(set(expected) - set(names))
    extra = sorted(set(names) - set(expected) - set(optional))
    if missing:
        raise fail(path, f"missing channel{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    if extra:
        raise fail(path, f"unexpected channel{'s' if len(extra) > 1 else ''} {', '.join(extra)}")
    if ("outline" in bits) != (params.outline_metric != "none"):
        raise fail(path, "sample_bits.outline must be present exactly when the file has an outline")

    # The samples are decoded whole (9 channels of 4 bytes a texel, then converted): a 1.2 MB
    # ZIP-compressed file of constant channels can declare 2 GB of them.
    per_texel = budget.EXR_BYTES_PER_TEXEL + (CORNER_EXR_BYTES_PER_TEXEL if has_corners else 0)
    budget.check(path, per_texel * width * height, f"importing {width}x{height} texels")
    _, _, channels = _open(path, OpenEXR, separate_channels=True)
    expected.update({n: t for n, t in optional.items() if n in names})
    pixels = {}
    for name, dtype in expected.items():
        channel = channels.get(name)
        values = None if channel is None else channel.pixels
        if values is None or values.shape != (height, width):
            raise fail(path, f"channel {name} holds no {width}x{height} samples")
        if values.dtype != dtype or (channel.xSampling, channel.ySampling) != (1, 1):
            kind = "FLOAT" if dtype == np.float32 else "UINT"
            raise fail(path, f"channel {name} must be {kind} samples at full resolution, is {values.dtype} "
                             f"sampled {channel.xSampling}x{channel.ySampling}")
        pixels[name] = values
    field_type = np.uint8 if bits["fields"] == 8 else np.uint16
    fields = np.stack([_float_to_unorm(path, n, pixels[n], field_type) for n in FIELD_CHANNELS])
    indices = np.stack([_index_channel(path, n, pixels[n], len(lut)) for n in INDEX_CHANNELS])
    outline = outline_indices = None
    if params.outline_metric != "none":
        outline = _float_to_unorm(path, OUTLINE_CHANNEL, pixels[OUTLINE_CHANNEL],
                                  np.uint8 if bits["outline"] == 8 else np.uint16)
        if OUTLINE_INDEX_CHANNEL in pixels:
            outline_indices = _index_channel(path, OUTLINE_INDEX_CHANNEL, pixels[OUTLINE_INDEX_CHANNEL], len(lut))
    corners = (np.stack([_float_to_unorm(path, n, pixels[n], np.uint8) for n in CORNER_CHANNELS])
               if has_corners else None)
    if corners is not None and outline is not None and params.outline_metric == "relsdf3" \
            and meta["format_version"] < STROKE_CORNERS_FORMAT_VERSION:
        from mcdf.plugins.corners import legacy_corners  # a version 2 export's region corners, read as 1.7

        corners = legacy_corners(corners, outline)
    image = McdfImage(region_fields=fields, region_indices=indices, lut=lut, params=params, outline=outline,
                      outline_indices=outline_indices, source_size=source_size, info=info, corners=corners)
    try:
        image.validate()
    except ValueError as exc:
        raise fail(path, f"channels do not form an image: {exc}") from None
    return image


def _index_channel(where, name: str, values: np.ndarray, lut_size: int) -> np.ndarray:
    top = int(values.max(initial=0))
    if top >= lut_size:
        raise fail(where, f"channel {name} names CLUT entry {top}, the CLUT holds {lut_size}")
    return values.astype(np.uint8)


def _parse_meta(where, text):
    if not isinstance(text, str):
        raise fail(where, f"no {ATTRIBUTE!r} string attribute: not an OpenEXR file written by mcdf")
    meta = check_keys(where, loads_json(where, text), _META_KEYS, what=f"attribute {ATTRIBUTE!r}")
    if meta["format"] != FORMAT:
        raise fail(where, f"attribute {ATTRIBUTE!r}: format must be {FORMAT!r}, got {meta['format']!r}")
    check_format_version(where, meta)
    check_str(where, meta["writer"], "writer")
    params = params_from_dict(where, meta["params"])
    lut = meta["lut"]
    if not (isinstance(lut, list) and 1 <= len(lut) <= 256 and all(
            isinstance(c, list) and len(c) == 4 and all(is_int(v) and 0 <= v <= 255 for v in c) for c in lut)):
        raise fail(where, "lut must be a list of 1 to 256 colours, each 4 integers in 0..255")
    bits = check_keys(where, meta["sample_bits"], ("fields",), ("outline",), what="sample_bits")
    for name, value in bits.items():
        if value not in (8, 16) or not is_int(value):
            raise fail(where, f"sample_bits.{name} must be 8 or 16, got {value!r}")
    source_size = source_size_from(where, meta["source_size"])
    info = check_info(where, meta["info"])
    return meta, params, np.array(lut, np.uint8).reshape(-1, 4), source_size, info, bits

