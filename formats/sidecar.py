"""What the exporters share: the ``mcdf.json`` sidecar, strict metadata checks, atomic folders.

The folder formats (``png-set``, ``ktx2``; ``spec/exports.md``) hold one file per texture of a
layout (:mod:`mcdf.layouts`) and a JSON sidecar, ``mcdf.json``, that says what each texture
holds and how a shader samples it. This module writes and checks that sidecar, turns the
textures read back into an :class:`~mcdf.model.McdfImage` (through :func:`mcdf.layouts.unpack`,
then a re-pack that proves the textures were in the layout's canonical form, so the inverse
is exact), and writes a folder atomically. The OpenEXR format shares the checks of the
parameters, source size and ``info`` it keeps in its header.

A file's corner channels (``cRNR``, spec/mcdf-v1.md#chunk-crnr) travel in one more texture,
``mcdf_corners`` (RG8: K1, K2; linear), last in every layout, the paper layout included
(spec/exports.md#corners): :func:`pack` and :func:`export_specs` add it to what
:func:`mcdf.layouts.pack` gives. An export with corner channels has ``format_version`` 2 and
the uniform ``mcdf_has_corners``; one without is byte for byte a version 1 export.

Every problem in what is read raises :class:`~mcdf.errors.McdfFormatError` naming the file.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import stat
import tempfile
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

import mcdf
from mcdf import layouts
from mcdf.errors import McdfError, McdfFormatError
from mcdf.fileio import FileTooLarge, NotRegularFile, read_regular
from mcdf.formats.mcdf_container import (
    MAX_DIMENSION,
    MAX_FILE_BYTES,
    MAX_INFO_BYTES,
    MAX_PIXELS,
    MAX_SOURCE_DIMENSION,
    _finite_float,
    _reject_constant,
)
from mcdf.model import OUTLINE_METRICS, RELSDF2_RANGE, RELSDF3_RANGE, McdfImage, RenderParameters

SIDECAR_NAME = "mcdf.json"
#: Version of the exports' own metadata (sidecar, EXR header attribute); spec/exports.md. A writer
#: writes 3 when the export carries corner channels of a RelSDF 3 file or holds them in the paper
#: layout's mcdf_outline, 2 when it carries other corner channels, and 1 otherwise.
FORMAT_VERSION = 3
#: The first version with corner channels (spec/exports.md#corners).
CORNERS_FORMAT_VERSION = 2
#: The first version with outline corners (a RelSDF 3 file's corner channels in outline mode,
#: spec/mcdf-v1.md#chunk-crnr 1.7) and with corners in the paper layout's mcdf_outline B, A.
STROKE_CORNERS_FORMAT_VERSION = 3


def corners_format_version(params: RenderParameters, corners_in_outline: bool = False) -> int:
    """``format_version`` of an export with corner channels (spec/exports.md#corners)."""
    return STROKE_CORNERS_FORMAT_VERSION if params.outline_metric == "relsdf3" or corners_in_outline \
        else CORNERS_FORMAT_VERSION
#: The sidecar's ``colour_space`` value: how every texture must be sampled.
COLOUR_SPACE = "linear data, never sRGB, no mipmaps, no compression"
#: Largest sidecar read: the limit on ``info`` (as in the container) plus room for indentation and the rest.
MAX_SIDECAR_BYTES = 4 * MAX_INFO_BYTES
WRITER = f"mcdf {mcdf.__version__}"
#: Channel counts of the texture format names (TextureSpec.format): R8, RG16, RGBA8, ...
_CHANNEL_NAMES = ("R", "RG", "RGB", "RGBA")
_FORMAT_RE = re.compile(r"^(R|RG|RGB|RGBA)(8|16)$")
_PARAM_FIELDS = tuple(f.name for f in fields(RenderParameters))


def fail(where, message: str) -> McdfFormatError:
    """The error for a problem in ``where`` (a path or name)."""
    return McdfFormatError(f"{where}: {message}")


def texture_format(array: np.ndarray) -> str:
    """The format name of an (H, W, C) uint8 or uint16 texture: ``RGBA8``, ``RG16``, ..."""
    return f"{_CHANNEL_NAMES[array.shape[2] - 1]}{8 * array.dtype.itemsize}"


def parse_format(name: str) -> tuple[int, int]:
    """(channels, bits) of a format name; ValueError for one that is not R/RG/RGB/RGBA 8/16."""
    m = _FORMAT_RE.match(name) if isinstance(name, str) else None
    if not m:
        raise ValueError(f"unknown texture format {name!r}")
    return len(m.group(1)), int(m.group(2))


#: The texture of a file's corner channels K1, K2 (spec/exports.md#corners), the same in every layout.
CORNERS_SPEC = layouts.TextureSpec("mcdf_corners", ("K1", "K2"), "linear")
CORNERS = CORNERS_SPEC.name


def export_specs(layout: str, *, has_outline: bool = True, field_bits: int = 8,
                 has_corners: bool = False, corners_in_outline: bool = False) -> tuple[layouts.TextureSpec, ...]:
    """The textures of ``layout`` as the folder exports hold them: the layout's, then ``mcdf_corners``
    (not when the paper layout holds the corners in ``mcdf_outline``, ``corners_in_outline``)."""
    specs = tuple(s for s in layouts.texture_specs(layout, has_outline=has_outline, field_bits=field_bits,
                                                   has_corners=corners_in_outline,
                                                   outline_indices=not corners_in_outline)
                  if s.name != CORNERS)
    return specs + ((CORNERS_SPEC,) if has_corners and not corners_in_outline else ())


def pack(image: McdfImage, layout: str) -> layouts.TextureSet:
    """:func:`mcdf.layouts.pack`, with the corner channels (if any) as ``mcdf_corners`` in every
    layout but ``paper`` of a file without ``oIDX``, which holds them in ``mcdf_outline`` B, A."""
    textures = layouts.pack(image, layout)
    if image.corners is not None and not textures.corners_in_outline:
        textures.textures[CORNERS] = np.ascontiguousarray(np.moveaxis(image.corners, 0, -1))
    else:
        textures.textures.pop(CORNERS, None)
    return textures


def specs_of(textures: layouts.TextureSet) -> tuple[layouts.TextureSpec, ...]:
    """The export's textures of a :func:`pack` result, in the sidecar's order."""
    field_bits = 8 * textures.textures["mcdf_fields"].dtype.itemsize
    return export_specs(textures.layout, has_outline=textures.has_outline, field_bits=field_bits,
                        has_corners=textures.has_corners, corners_in_outline=textures.corners_in_outline)


def texture_size(name: str, width: int, height: int, lut_size: int) -> tuple[int, int]:
    """(width, height) of texture ``name``: the fields' size, or N x 1 for the CLUT texture."""
    return (lut_size, 1) if name == "mcdf_lut" else (width, height)


def check_dimensions(where, width: int, height: int) -> None:
    """Refuse a texture beyond the container's limits (before anything is decoded)."""
    if not (1 <= width <= MAX_DIMENSION and 1 <= height <= MAX_DIMENSION):
        raise fail(where, f"impossible texture size {width}x{height} (each side must be 1..{MAX_DIMENSION})")
    if width * height > MAX_PIXELS:
        raise fail(where, f"texture size {width}x{height} exceeds the limit of {MAX_PIXELS} texels")


def read_limited(path: Path, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of the file ``path`` inside an export; McdfFormatError if it cannot be read or exceeds ``limit``.

    Only a regular file is read, opened without blocking (a FIFO named ``mcdf.json`` would
    block for ever) and not through a symbolic link: an export folder's files are its own,
    and a link in it must not make ``mcdf import`` read a file elsewhere.
    """
    try:
        return read_regular(path, limit, follow_links=False)
    except FileTooLarge as exc:
        raise fail(path, exc.strerror) from None
    except NotRegularFile as exc:
        if stat_mode_is_dir(path):
            raise fail(path, "is a folder, not a file") from None
        raise fail(path, f"is {exc.strerror}" if exc.strerror.startswith("a ") else exc.strerror) from None
    except FileNotFoundError:
        raise fail(path, "no such file") from None
    except IsADirectoryError:
        raise fail(path, "is a folder, not a file") from None
    except OSError as exc:
        raise fail(path, f"cannot read ({exc.strerror or exc})") from None


def stat_mode_is_dir(path) -> bool:
    """Is ``path`` itself (not a link's target) a folder? Never raises."""
    try:
        return stat.S_ISDIR(os.lstat(path).st_mode)
    except OSError:
        return False


# --------------------------------------------------------------------------- metadata checks


def loads_json(where, text: bytes | str):
    """RFC 8259 JSON: NaN, Infinity and numbers beyond binary64 are refused, as in ``iNFO``."""
    try:
        if isinstance(text, bytes):
            text = text.decode("utf-8")
        return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)
    except (ValueError, RecursionError) as exc:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise fail(where, f"not UTF-8 JSON ({exc})") from None


def check_keys(where, obj, required: tuple[str, ...], optional: tuple[str, ...] = (), what: str = "") -> dict:
    """``obj`` must be a JSON object with exactly the ``required`` keys (and maybe ``optional`` ones)."""
    label = f"{what} " if what else ""
    if not isinstance(obj, dict):
        raise fail(where, f"{label}must be a JSON object, got {type(obj).__name__}")
    missing = [k for k in required if k not in obj]
    extra = sorted(k for k in obj if k not in required and k not in optional)
    if missing:
        raise fail(where, f"{label}misses key{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}")
    if extra:
        raise fail(where, f"{label}has unknown key{'s' if len(extra) > 1 else ''} {', '.join(map(repr, extra))}")
    return obj


def is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_int(where, value, name: str, low: int, high: int) -> int:
    if not is_int(value) or not low <= value <= high:
        raise fail(where, f"{name} must be an integer in {low}..{high}, got {value!r}")
    return value


def check_str(where, value, name: str, allowed=None) -> str:
    if not isinstance(value, str) or (allowed is not None and value not in allowed):
        wanted = f"one of {', '.join(map(repr, allowed))}" if allowed is not None else "a string"
        raise fail(where, f"{name} must be {wanted}, got {value!r}")
    return value


def check_format_version(where, obj: dict) -> None:
    version = obj["format_version"]
    if not is_int(version) or version < 1:
        raise fail(where, f"format_version must be a positive integer, got {version!r}")
    if version > FORMAT_VERSION:
        raise fail(where, f"format_version {version} is newer than this reader ({FORMAT_VERSION})")


def params_from_dict(where, obj) -> RenderParameters:
    """:class:`RenderParameters` from its :meth:`~RenderParameters.to_dict` form, checked."""
    check_keys(where, obj, _PARAM_FIELDS, what="params")
    check_str(where, obj["outline_metric"], "params.outline_metric", OUTLINE_METRICS)
    for name in _PARAM_FIELDS:
        if name not in ("outline_metric", "outline_colour") and not is_number(obj[name]):
            raise fail(where, f"params.{name} must be a number, got {obj[name]!r}")
    colour = obj["outline_colour"]
    if not (isinstance(colour, list) and len(colour) == 4 and all(is_int(c) and 0 <= c <= 255 for c in colour)):
        raise fail(where, f"params.outline_colour must be 4 integers in 0..255, got {colour!r}")
    try:
        return RenderParameters(**{**obj, "outline_colour": tuple(colour)})
    except (ValueError, OverflowError) as exc:
        raise fail(where, f"invalid params: {exc}") from None


def source_size_from(where, value) -> tuple[int, int]:
    if not (isinstance(value, list) and len(value) == 2):
        raise fail(where, f"source_size must be [width, height], got {value!r}")
    return tuple(check_int(where, v, "source_size", 0, MAX_SOURCE_DIMENSION) for v in value)


def check_info(where, info) -> dict:
    """``info`` must be what an ``iNFO`` chunk can hold: a JSON object of text, within the size limit."""
    if not isinstance(info, dict):
        raise fail(where, f"info must be a JSON object, got {type(info).__name__}")
    try:  # "\ud800" escapes a lone surrogate, which is not text (and no .mcdf can hold it)
        json.dumps(info, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError:
        raise fail(where, "info holds a lone surrogate, which is not text") from None
    size = len(json.dumps(info, sort_keys=True, separators=(",", ":")).encode("utf-8"))
    if size > MAX_INFO_BYTES:
        raise fail(where, f"info of {size} bytes exceeds the iNFO limit of {MAX_INFO_BYTES}")
    return info


def shader_uniforms(params: RenderParameters, outline_from_lut: bool, has_corners: bool = False,
                    corners_in_outline: bool = False) -> dict:
    """The reference shader's uniforms that come from the file (spec/mcdf-v1.md#reference-shader).

    ``mcdf_has_corners`` is there only for an export with corner channels (and then true), so
    that an export without them is a version 1 export; ``mcdf_corners_in_outline`` (true) only
    for a paper layout that holds them in ``mcdf_outline`` B, A.
    """
    metric = params.outline_metric
    relsdf = [params.relsdf_base, params.relsdf_rate] if metric in ("relsdf", "relsdf2", "relsdf3") else [0.0, 0.0]
    # the range R of RelSDF 2 and 3 (metrics 4 and 5), only for those: older exports stay as they were
    extra = ({"mcdf_relsdf2_range": RELSDF2_RANGE} if metric == "relsdf2" else
             {"mcdf_relsdf3_range": RELSDF3_RANGE} if metric == "relsdf3" else {})
    return {
        "mcdf_cutoff": params.cutoff,
        "mcdf_has_outline": params.outline_metric != "none",
        "mcdf_outline_from_lut": bool(outline_from_lut),
        "mcdf_outline_colour": [c / 255 for c in params.outline_colour],
        "mcdf_region_spread": params.region_spread,
        "mcdf_outline_spread": params.outline_spread,
        "mcdf_relsdf": relsdf,
        **extra,
        **({"mcdf_has_corners": True} if has_corners else {}),
        **({"mcdf_corners_in_outline": True} if corners_in_outline else {}),
    }


def _same_value(a, b) -> bool:
    if isinstance(b, bool) or isinstance(a, bool):
        return type(a) is type(b) and a == b
    if isinstance(b, list):
        return isinstance(a, list) and len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b))
    return is_number(a) and abs(a - b) <= 1e-6 * max(1.0, abs(b))


def check_uniforms(where, obj, params: RenderParameters, has_corners: bool = False,
                   corners_in_outline: bool = False) -> bool:
    """Check the sidecar's uniforms against its params (and whether the export has corner
    channels, and where); return ``mcdf_outline_from_lut``."""
    expected = shader_uniforms(params, False, has_corners, corners_in_outline)
    check_keys(where, obj, tuple(expected), what="uniforms")
    from_lut = obj["mcdf_outline_from_lut"]
    if not isinstance(from_lut, bool):
        raise fail(where, f"uniforms.mcdf_outline_from_lut must be true or false, got {from_lut!r}")
    if from_lut and params.outline_metric == "none":
        raise fail(where, "uniforms.mcdf_outline_from_lut is true but the file has no outline")
    for name, value in expected.items():
        if name != "mcdf_outline_from_lut" and not _same_value(obj[name], value):
            raise fail(where, f"uniforms.{name} is {obj[name]!r}, but params make it {value!r}")
    return from_lut


# --------------------------------------------------------------------------- the sidecar


@dataclass
class TextureEntry:
    """One texture as the sidecar declares it."""

    sampler: str
    file: str
    format: str
    filter: str
    width: int
    height: int
    channels: tuple[str, ...]

    @property
    def channel_count(self) -> int:
        return parse_format(self.format)[0]

    @property
    def bits(self) -> int:
        return parse_format(self.format)[1]


@dataclass
class Sidecar:
    """A checked ``mcdf.json``."""

    format: str
    layout: str
    width: int
    height: int
    textures: list[TextureEntry]
    params: RenderParameters
    outline_from_lut: bool
    lut_size: int
    source_size: tuple[int, int]
    info: dict
    frames: list = field(default_factory=list)
    frame_padding: int = 0
    format_version: int = 1
    corners_in_outline: bool = False


#: The TexturePacker "JSON hash" frames file beside a sprite sheet's textures (Phaser, PixiJS).
FRAMES_FILE = "mcdf_frames.json"
_FRAME_KEYS = ("name", "x", "y", "width", "height", "source_width", "source_height", "cutoff")

_SIDECAR_KEYS = ("format", "format_version", "writer", "layout", "layout_code", "width", "height", "colour_space",
                 "textures", "uniforms", "params", "lut_size", "source_size", "info")
_TEXTURE_KEYS = ("sampler", "file", "format", "filter", "width", "height", "channels")


def build_sidecar(fmt: str, textures: layouts.TextureSet, image: McdfImage, suffix: str) -> dict:
    """The sidecar of ``textures`` (packed from ``image``) in files ``<sampler><suffix>``."""
    check_info(fmt, image.info)  # what a reader would refuse is not written
    entries = []
    has_corners = textures.has_corners
    for spec in specs_of(textures):
        array = textures.textures[spec.name]
        entries.append({
            "sampler": spec.name,
            "file": spec.name + suffix,
            "format": texture_format(array),
            "filter": spec.filter,
            "width": int(array.shape[1]),
            "height": int(array.shape[0]),
            "channels": list(spec.channels),
        })
    return {
        "format": fmt,
        "format_version": corners_format_version(textures.params, textures.corners_in_outline) if has_corners else 1,
        "writer": WRITER,
        "layout": textures.layout,
        "layout_code": layouts.LAYOUT_CODES[textures.layout],
        "width": image.width,
        "height": image.height,
        "colour_space": COLOUR_SPACE,
        "textures": entries,
        "uniforms": shader_uniforms(textures.params, textures.outline_from_lut, has_corners,
                                    textures.corners_in_outline),
        "params": textures.params.to_dict(),
        "lut_size": textures.lut_size,
        "source_size": [int(v) for v in image.source_size],
        "info": image.info,
        # a sprite sheet's frame table (spec/exports.md#sidecar-frames); absent for one sprite
        **({"frames": [f.to_dict() for f in image.frames], "frame_padding": image.frame_padding}
           if image.frames else {}),
    }


def texturepacker_json(image: McdfImage, texture_file: str) -> bytes:
    """The frames of a sheet as a TexturePacker JSON-hash file (what Phaser and PixiJS load).

    Rectangles are in texels of the textures; ``sourceSize`` is the frame's size in texels
    (nothing is trimmed or rotated); each frame also carries ``mcdf``: its source size and cutoff.
    """
    frames = {}
    for f in image.frames:
        frames[f.name] = {
            "frame": {"x": f.x, "y": f.y, "w": f.width, "h": f.height},
            "rotated": False,
            "trimmed": False,
            "spriteSourceSize": {"x": 0, "y": 0, "w": f.width, "h": f.height},
            "sourceSize": {"w": f.width, "h": f.height},
            "mcdf": {"source_size": [f.source_width, f.source_height], "cutoff": f.cutoff},
        }
    meta = {"app": "mcdf", "version": mcdf.__version__, "image": texture_file, "format": "RGBA8888",
            "size": {"w": image.width, "h": image.height}, "scale": "1", "mcdf_padding": image.frame_padding}
    return (json.dumps({"frames": frames, "meta": meta}, indent=2, ensure_ascii=False) + "\n").encode("utf-8")


def frames_from(where, value, padding, width: int, height: int) -> tuple[list, int]:
    """The checked ``frames`` and ``frame_padding`` of a sidecar."""
    from mcdf.model import MAX_FRAMES, Frame, frame_table_problem

    if not isinstance(value, list) or not 1 <= len(value) <= MAX_FRAMES:
        raise fail(where, f"frames must be a list of 1 to {MAX_FRAMES} objects")
    padding = check_int(where, padding, "frame_padding", 0, 0xFFFF)
    frames = []
    for i, obj in enumerate(value):
        check_keys(where, obj, _FRAME_KEYS, what=f"frame {i}")
        for key in _FRAME_KEYS[1:7]:
            check_int(where, obj[key], f"frame {i} {key}", 0, 1 << 20 if key.startswith("source") else MAX_DIMENSION)
        if not isinstance(obj["name"], str) or not is_number(obj["cutoff"]):
            raise fail(where, f"frame {i}: name must be a string and cutoff a number")
        frames.append(Frame(**{k: obj[k] for k in _FRAME_KEYS}))
    why = frame_table_problem(frames, width, height, padding)
    if why:
        raise fail(where, why)
    return frames, padding


def sidecar_bytes(sidecar: dict) -> bytes:
    try:
        return (json.dumps(sidecar, indent=2, ensure_ascii=False, allow_nan=False) + "\n").encode("utf-8")
    except UnicodeEncodeError:
        raise ValueError("info holds a lone surrogate (a name that is not UTF-8?), which is not text") from None


def read_sidecar_json(folder: Path):
    """The parsed ``mcdf.json`` of ``folder`` (any JSON value), or McdfFormatError."""
    path = folder / SIDECAR_NAME
    if not folder.is_dir():
        raise fail(folder, "no such folder" if not folder.exists() else "not a folder")
    if not os.path.lexists(path):
        raise fail(path, "missing (every export folder has an mcdf.json sidecar)")
    return loads_json(path, read_limited(path, MAX_SIDECAR_BYTES))


def sniff_format(folder) -> str | None:
    """The ``format`` an export folder's sidecar names, or None; cheap, never raises.

    A sidecar too broken to parse is still recognised by its ``"format": "NAME"`` text, so that
    reading it reports what is wrong instead of "not a known format".
    """
    try:
        raw = read_regular(Path(folder) / SIDECAR_NAME, MAX_SIDECAR_BYTES, follow_links=False)
    except (OSError, ValueError):
        return None
    try:
        obj = json.loads(raw.decode("utf-8"))
        value = obj.get("format") if isinstance(obj, dict) else None
        return value if isinstance(value, str) else None
    except (ValueError, RecursionError):
        m = re.search(rb'"format"\s*:\s*"([a-z0-9-]+)"', raw)
        return m.group(1).decode() if m else None


def parse_sidecar(folder, fmt: str, suffix: str) -> Sidecar:
    """Read and check ``folder/mcdf.json`` of format ``fmt`` whose texture files end in ``suffix``."""
    folder = Path(folder)
    where = folder / SIDECAR_NAME
    obj = check_keys(where, read_sidecar_json(folder), _SIDECAR_KEYS, ("frames", "frame_padding"))
    if obj["format"] != fmt:
        raise fail(where, f"format must be {fmt!r}, got {obj['format']!r}")
    check_format_version(where, obj)
    check_str(where, obj["writer"], "writer")
    layout = check_str(where, obj["layout"], "layout", layouts.LAYOUTS)
    if obj["layout_code"] != layouts.LAYOUT_CODES[layout] or not is_int(obj["layout_code"]):
        raise fail(where, f"layout_code must be {layouts.LAYOUT_CODES[layout]} for layout {layout!r}, "
                          f"got {obj['layout_code']!r}")
    width = check_int(where, obj["width"], "width", 1, MAX_DIMENSION)
    height = check_int(where, obj["height"], "height", 1, MAX_DIMENSION)
    check_dimensions(where, width, height)
    if obj["colour_space"] != COLOUR_SPACE:
        raise fail(where, f"colour_space must be {COLOUR_SPACE!r}, got {obj['colour_space']!r}")
    params = params_from_dict(where, obj["params"])
    in_outline = (layout == "paper" and isinstance(obj["uniforms"], dict)
                  and obj["uniforms"].get("mcdf_corners_in_outline") is True)
    has_corners = _declares_corners(obj["textures"]) or in_outline
    if has_corners and obj["format_version"] < CORNERS_FORMAT_VERSION:
        raise fail(where, f"{CORNERS} needs format_version {CORNERS_FORMAT_VERSION} "
                          f"(spec/exports.md#corners), got {obj['format_version']}")
    if in_outline and obj["format_version"] < STROKE_CORNERS_FORMAT_VERSION:
        raise fail(where, f"corner channels in mcdf_outline need format_version {STROKE_CORNERS_FORMAT_VERSION} "
                          f"(spec/exports.md#corners), got {obj['format_version']}")
    outline_from_lut = check_uniforms(where, obj["uniforms"], params, has_corners, in_outline)
    if in_outline and outline_from_lut:
        raise fail(where, "uniforms.mcdf_corners_in_outline and mcdf_outline_from_lut are both true: the paper "
                          "layout's B channel holds either the outline colour indices or K1")
    lut_size = check_int(where, obj["lut_size"], "lut_size", 1, 256)
    source_size = source_size_from(where, obj["source_size"])
    info = check_info(where, obj["info"])
    textures = _parse_textures(where, obj["textures"], layout, params, width, height, lut_size, suffix, has_corners,
                               in_outline)
    frames, padding = [], 0
    if "frames" in obj or "frame_padding" in obj:
        if "frames" not in obj or "frame_padding" not in obj:
            raise fail(where, "frames and frame_padding come together")
        frames, padding = frames_from(where, obj["frames"], obj["frame_padding"], width, height)
    return Sidecar(fmt, layout, width, height, textures, params, outline_from_lut, lut_size, source_size, info,
                   frames, padding, obj["format_version"], in_outline)


def _declares_corners(value) -> bool:
    """Does a sidecar's ``textures`` value name the corner channels' texture (anywhere: its place is checked later)?"""
    return isinstance(value, list) and any(isinstance(t, dict) and t.get("sampler") == CORNERS for t in value)


def _parse_textures(where, value, layout, params, width, height, lut_size, suffix,
                    has_corners=False, in_outline=False) -> list[TextureEntry]:
    has_outline = params.outline_metric != "none"
    specs = export_specs(layout, has_outline=has_outline, has_corners=has_corners, corners_in_outline=in_outline)
    # the formats a texture may have: what the layout gives it for 8- and for 16-bit fields
    allowed = [{export_specs(layout, has_outline=has_outline, field_bits=b, has_corners=has_corners,
                             corners_in_outline=in_outline)[i].format
                for b in (8, 16)} for i in range(len(specs))]
    if not isinstance(value, list):
        raise fail(where, f"textures must be a list, got {type(value).__name__}")
    names = [t.get("sampler") if isinstance(t, dict) else None for t in value]
    if names != [s.name for s in specs]:
        raise fail(where, f"textures must be {', '.join(s.name for s in specs)} in this order for layout "
                          f"{layout!r}{' without an outline' if not has_outline else ''}, got {names!r}")
    entries = []
    for spec, formats, t in zip(specs, allowed, value):
        label = f"texture {spec.name}"
        check_keys(where, t, _TEXTURE_KEYS, what=label)
        if t["file"] != spec.name + suffix:
            raise fail(where, f"{label}: file must be {spec.name + suffix!r}, got {t['file']!r}")
        if not isinstance(t["format"], str) or t["format"] not in formats:  # [] is unhashable
            raise fail(where, f"{label}: format must be {' or '.join(sorted(formats))}, got {t['format']!r}")
        if t["filter"] != spec.filter:
            raise fail(where, f"{label}: filter must be {spec.filter!r}, got {t['filter']!r}")
        if t["channels"] != list(spec.channels):
            raise fail(where, f"{label}: channels must be {list(spec.channels)!r}, got {t['channels']!r}")
        size = texture_size(spec.name, width, height, lut_size)
        if (t["width"], t["height"]) != size or not (is_int(t["width"]) and is_int(t["height"])):
            raise fail(where, f"{label}: size must be {size[0]}x{size[1]}, got {t['width']!r}x{t['height']!r}")
        entries.append(TextureEntry(spec.name, t["file"], t["format"], spec.filter, size[0], size[1], spec.channels))
    return entries


def image_from_textures(folder, sidecar: Sidecar, arrays: dict[str, np.ndarray]) -> McdfImage:
    """The image the checked textures hold; McdfFormatError unless they are exactly a packed image.

    After :func:`mcdf.layouts.unpack`, the image is packed again and compared with what was read,
    so that nothing the layout does not produce (a non-zero unused CLUT texel, a paper-layout
    alpha other than 255, an outline index that is not a multiple of 257 in a 16-bit texture)
    passes unnoticed: what is read is exactly what writing the image gives.
    """
    where = Path(folder) / SIDECAR_NAME
    texture_set = layouts.TextureSet(sidecar.layout, arrays, sidecar.params, sidecar.lut_size,
                                     sidecar.outline_from_lut, sidecar.corners_in_outline)
    try:
        image = layouts.unpack(texture_set, source_size=sidecar.source_size, info=sidecar.info)
        again = pack(image, sidecar.layout)
        image.frames, image.frame_padding = list(sidecar.frames), sidecar.frame_padding
    except ValueError as exc:
        raise fail(folder, f"textures do not form an image: {exc}") from None
    for entry in sidecar.textures:
        if not np.array_equal(again.textures[entry.sampler], arrays[entry.sampler]):
            raise fail(Path(folder) / entry.file,
                       f"not in the canonical form of the {sidecar.layout} layout (spec/exports.md#canonical-form): "
                       f"texels the layout leaves unused hold other values, or values do not match "
                       f"{where.name}")
    if (image.corners is not None and image.params.outline_metric == "relsdf3"
            and sidecar.format_version < STROKE_CORNERS_FORMAT_VERSION):
        # a version 2 export's region corners, in the 1.7 reading (spec/exports.md#corners)
        from mcdf.plugins.corners import legacy_corners

        image.corners = legacy_corners(image.corners, image.outline)
    return image


# --------------------------------------------------------------------------- atomic folders


def _owned(folder: Path) -> bool:
    """Does ``folder`` hold only what an mcdf export writes (an mcdf.json and ``mcdf_*`` files)?"""
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return False
    names = {e.name for e in entries}
    if SIDECAR_NAME not in names:
        return False
    return all(e.is_file(follow_symlinks=False)
               and (e.name == SIDECAR_NAME or re.fullmatch(r"mcdf_[A-Za-z0-9_.-]+", e.name))
               for e in entries)


def write_folder(path, files: dict[str, bytes], sidecar: dict) -> None:
    """Write ``files`` (name -> bytes; names ``mcdf_*``) and ``mcdf.json`` into the folder ``path`` atomically.

    Everything is written into a temporary sibling folder (``.NAME.XXXX.tmp``), flushed, then
    renamed into place, so ``path`` is never a partial export. An existing ``path`` is replaced
    only if it is an export folder itself (an ``mcdf.json`` and ``mcdf_*`` textures, nothing
    else); anything else there is refused, never deleted. Replacing takes two renames (the old
    folder aside, the new one in), so a crash between them leaves the old one as
    ``.NAME.XXXX.old`` beside it.
    """
    path = Path(path)
    if path.is_symlink() or (path.exists() and not path.is_dir()):
        raise McdfError(f"{path}: exists and is not a folder; not replacing it")
    if path.exists() and not _owned(path):
        raise McdfError(f"{path}: folder exists and holds files other than an mcdf export "
                        f"({SIDECAR_NAME} and mcdf_* textures); not replacing it")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    old = None
    try:
        for name, data in [*files.items(), (SIDECAR_NAME, sidecar_bytes(sidecar))]:
            with open(tmp / name, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)  # mkdtemp makes 0700; outputs get the usual permissions
        for name in [*files, SIDECAR_NAME]:
            os.chmod(tmp / name, 0o666 & ~mask)
        if path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=path.parent))
            os.replace(path, old)  # onto the empty folder mkdtemp made
        os.rename(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None:
            if not path.exists() and any(old.iterdir()):
                os.replace(old, path)  # put the previous export back
            else:
                shutil.rmtree(old, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def check_layout(image: McdfImage, layout: str) -> None:
    """McdfError with :func:`mcdf.layouts.unsupported_reason`'s one line when ``image`` does not fit ``layout``."""
    reason = layouts.unsupported_reason(image, layout)
    if reason:
        raise McdfError(reason)
