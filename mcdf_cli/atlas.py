"""Sprite sheets: many sprites encoded separately, packed into one set of fields (``mcdf atlas``).

Each input is encoded on its own (exactly as ``mcdf encode`` would) and its channels are
copied into a rectangle of one sheet; the packer is rectpack's MaxRects (best short side
fit). Around every frame ``padding`` texels repeat the frame's edge texels (clamp-to-edge made
explicit), so that a renderer sampling the sheet inside a frame's rectangle, bilinear taps,
derivatives and shadow offsets up to ``padding`` included, reads exactly what it reads from
the sprite alone. The frames keep their own region IDs: their padded rectangles never touch,
so IDs need to be consistent only within a frame, where the encoder made them so. Their LUT
indices are remapped into one merged LUT (region colours first, as the encoder orders them);
texels outside every padded frame are transparent. A sheet has corner channels (``cRNR``,
``spec/mcdf-v1.md#chunk-crnr``) when any frame has them: each such frame's are copied (and
padded) as its fields are, and every other texel is neutral (255, 0), which draws as without.

The frame table (name, rectangle, source size and the frame's own calibrated cutoff) is the
``fRMS`` chunk (``spec/mcdf-v1.md#chunk-frms``); :func:`frame_image` cuts one frame back out
as an :class:`~mcdf.model.McdfImage` that renders as the sprite encoded alone.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcdf.errors import InputImageError, McdfError
from mcdf.model import MAX_FRAMES, Frame, McdfImage, RenderParameters

#: Default sheet side limit (texels): what every WebGL2 implementation must support is 2048,
#: desktop GPUs 16384; 4096 is what nearly all do.
DEFAULT_MAX_SIZE = 4096
#: The corner channels' neutral texel (K1, K2): median(1, -1, S) = S (spec #chunk-crnr).
NEUTRAL_CORNER = (255, 0)
#: Suffixes whose files may hold several frames (animated GIF, APNG, animated WebP).
ANIMATED_SUFFIXES = (".gif", ".png", ".apng", ".webp")


class AtlasError(McdfError, ValueError):
    """A sheet that cannot be made: frames that do not fit, clash, or need more than 256 colours."""


@dataclass
class Item:
    """One frame to be: its name and what to encode (a path, an RGBA array, or an encoded image)."""

    name: str
    source: object
    frame_index: int | None = None


def expand_inputs(inputs) -> list[Path]:
    """Files, folders (their files whose suffix a source stage reads, sorted) and globs, as paths.

    Raises
    ------
    InputImageError
        A path that does not exist or a glob that matches nothing.
    """
    from mcdf.pluginmanager import default_registry

    registry = default_registry()
    suffixes = {s for n in registry.names("source") for s in registry.get("source", n).attributes.get("suffixes", ())}
    out: list[Path] = []
    for item in inputs:
        path = Path(item)
        if path.is_dir():
            out += sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in suffixes)
        elif not path.exists() and glob.has_magic(str(item)):
            matches = sorted(Path(p) for p in glob.glob(str(item)) if Path(p).is_file())
            if not matches:
                raise InputImageError(f"{item}: no file matches")
            out += matches
        elif not path.exists():
            raise InputImageError(f"{path}: no such file")
        else:
            out.append(path)
    return out


def frame_count(path: Path) -> int:
    """Frames in an animated GIF, APNG or WebP (1 for any other file, or one Pillow cannot open)."""
    if path.suffix.lower() not in ANIMATED_SUFFIXES:
        return 1
    try:  # plugins/sources.py may list frames itself one day; Pillow's header read is cheap
        from PIL import Image

        with Image.open(path) as img:
            return int(getattr(img, "n_frames", 1))
    except Exception:
        return 1  # the source stage reports what is wrong with the file


def _frame_rgba(path: Path, index: int, max_pixels: int | None) -> np.ndarray:
    """Frame ``index`` of an animated file as (H, W, 4) uint8 RGBA, composited as a viewer shows it."""
    from PIL import Image, ImageSequence

    from mcdf.limits import MAX_INPUT_PIXELS

    try:
        with Image.open(path) as img:
            limit = max_pixels or MAX_INPUT_PIXELS
            if img.width * img.height > limit:
                raise InputImageError(f"{path}: {img.width}x{img.height} image exceeds the limit of {limit} pixels")
            for i, frame in enumerate(ImageSequence.Iterator(img)):
                if i == index:
                    return np.array(frame.convert("RGBA"), np.uint8)
    except InputImageError:
        raise
    except (OSError, ValueError, SyntaxError) as exc:
        raise InputImageError(f"{path}: cannot decode frame {index} ({exc})") from None
    raise InputImageError(f"{path}: has no frame {index}")


def atlas_items(inputs) -> list[Item]:
    """Frames to pack from ``inputs``: paths (every frame of an animated file: NAME-0, NAME-1, ...),
    (H, W, 4) RGBA arrays (``frame-0``, ...), McdfImage objects, or ``(name, any of those)`` pairs."""
    items: list[Item] = []
    paths: list = []
    for number, entry in enumerate(inputs):
        name = None
        if isinstance(entry, tuple) and len(entry) == 2 and isinstance(entry[0], str):
            name, entry = entry
        if isinstance(entry, (np.ndarray, McdfImage)):
            items.append(Item(name or f"frame-{number}", entry))
        else:
            paths.append((name, entry))
    for name, entry in paths:
        for path in expand_inputs([entry]):
            n = frame_count(path)
            stem = name or path.stem
            if n == 1:
                items.append(Item(stem, path))
            else:
                items += [Item(f"{stem}-{i}", path, i) for i in range(n)]
    return items


def _encode_item(item: Item, settings: dict) -> McdfImage:
    import mcdf

    if isinstance(item.source, McdfImage):
        return item.source
    if isinstance(item.source, np.ndarray):
        keys = {"merge_threshold": "flatten_options", "line_colours": "outline_options"}
        plain = {k: v for k, v in settings.items() if k not in keys and k not in ("input_size", "max_pixels")}
        for key, group in keys.items():
            if settings.get(key) is not None:
                plain.setdefault(group, {})[key] = settings[key]
        return mcdf.encode(item.source, **plain)
    if item.frame_index is None:
        return mcdf.encode_file(item.source, **settings)
    rgba = _frame_rgba(Path(item.source), item.frame_index, settings.get("max_pixels"))
    size = settings.get("size", 256)
    work = settings.get("input_size") or 2 * size
    if max(rgba.shape[:2]) > work:  # the source stage's own reduction (area filter on premultiplied colour)
        rgba = _reduce(rgba, work)
    options = {k: v for k, v in settings.items() if k not in ("input_size", "max_pixels")}
    image = _encode_item(Item(item.name, rgba), options)
    image.info["source"] = f"{Path(item.source).name}#{item.frame_index}"
    return image


def _reduce(rgba: np.ndarray, longest: int) -> np.ndarray:
    import cv2

    h, w = rgba.shape[:2]
    scale = longest / max(w, h)
    size = max(1, round(w * scale)), max(1, round(h * scale))
    a = rgba[..., 3:4].astype(np.float32) / 255
    pre = np.concatenate([rgba[..., :3] * a, a * 255], axis=2)
    small = cv2.resize(pre, size, interpolation=cv2.INTER_AREA)
    cover = small[..., 3:4]
    rgb = np.where(cover > 0, small[..., :3] * 255 / np.maximum(cover, 1e-6), 0)
    return np.clip(np.concatenate([rgb, cover], axis=2) + 0.5, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- packing


def pack_rectangles(sizes, max_size: int) -> tuple[int, int, list[tuple[int, int]]]:
    """Place rectangles ``(w, h)`` without overlap in the smallest sheet found, each side <= ``max_size``.

    rectpack's MaxRects (best short side fit, offline, largest area first, no rotation) packs
    into a bin of each of a range of widths around the square root of the total area; the
    sheet of least area (then the squarest) wins, trimmed to what the rectangles use.

    Returns
    -------
    width, height : int
    positions : list of (x, y), in the order of ``sizes``

    Raises
    ------
    AtlasError
        Some rectangle cannot be placed within ``max_size`` x ``max_size``.
    """
    import rectpack

    sizes = [(int(w), int(h)) for w, h in sizes]
    widest, tallest = max(w for w, _ in sizes), max(h for _, h in sizes)
    area = sum(w * h for w, h in sizes)
    if widest > max_size or tallest > max_size:
        raise AtlasError(f"a frame of {widest}x{tallest} texels with its padding is larger than --max-size {max_size}")
    side = int(np.ceil(np.sqrt(area)))
    candidates = {min(max_size, max(widest, int(side * f))) for f in np.linspace(0.85, 1.6, 16)}
    candidates |= {min(max_size, max(widest, w)) for w in (side, max_size)}
    best = None
    for bin_width in sorted(candidates):
        packer = rectpack.newPacker(mode=rectpack.PackingMode.Offline, pack_algo=rectpack.MaxRectsBssf,
                                    sort_algo=rectpack.SORT_AREA, rotation=False)
        for i, (w, h) in enumerate(sizes):
            packer.add_rect(w, h, rid=i)
        packer.add_bin(bin_width, max_size)
        packer.pack()
        placed = packer.rect_list()
        if len(placed) != len(sizes):
            continue
        positions = [None] * len(sizes)
        for _, x, y, w, h, rid in placed:
            positions[rid] = (int(x), int(y))
        used_w = max(positions[i][0] + sizes[i][0] for i in range(len(sizes)))
        used_h = max(positions[i][1] + sizes[i][1] for i in range(len(sizes)))
        key = (used_w * used_h, max(used_w, used_h))
        if best is None or key < best[0]:
            best = (key, used_w, used_h, positions)
    if best is None:
        raise AtlasError(f"{len(sizes)} frames ({area} texels with padding) do not fit in {max_size}x{max_size} "
                         f"texels; raise --max-size or lower --size")
    return best[1], best[2], best[3]


# --------------------------------------------------------------------------- the sheet


def _colour_key(lut: np.ndarray) -> np.ndarray:
    return lut.astype(np.int64) @ np.array([1 << 24, 1 << 16, 1 << 8, 1], np.int64)


def _merged_lut(images: list[McdfImage], inks: list[int | None]) -> tuple[np.ndarray, list[np.ndarray], int]:
    """One LUT for every frame: region colours (by texels of use), transparent, then outline colours.

    Returns the LUT, each frame's old-to-new index map, and the index of the transparent entry.
    """
    region_use: dict[int, int] = {}
    outline_only: list[int] = []
    for image in images:
        keys = _colour_key(image.lut)
        counts = np.bincount(image.region_indices.ravel(), minlength=len(image.lut))
        for k, c in zip(keys[counts > 0].tolist(), counts[counts > 0].tolist()):
            region_use[k] = region_use.get(k, 0) + c
    for image, ink in zip(images, inks):
        keys = _colour_key(image.lut)
        used = image.outline_colours().tolist() if image.outline_indices is not None else []
        for k in [int(keys[i]) for i in used] + ([ink] if ink is not None else []):
            if k not in region_use and k not in outline_only:
                outline_only.append(k)
    ordered = sorted(region_use, key=lambda k: (-region_use[k], k))
    clear = [k for k in ordered + outline_only if k & 0xFF == 0]
    if not clear:
        ordered.append(0)  # transparent black, for the texels no frame covers
    clear_key = clear[0] if clear else 0
    keys = ordered + outline_only
    if len(keys) > 256:
        raise AtlasError(f"the frames use {len(keys)} distinct colours, more than the 256 one LUT holds; "
                         f"make several sheets (or raise merge_threshold to flatten colours together)")
    lut = np.array([[(k >> 24) & 255, (k >> 16) & 255, (k >> 8) & 255, k & 255] for k in keys], np.uint8)
    where = {k: i for i, k in enumerate(keys)}
    maps = []
    for image in images:
        old = _colour_key(image.lut).tolist()
        maps.append(np.array([where.get(k, where[clear_key]) for k in old], np.uint8))
    return lut, maps, where[clear_key]


def _check_compatible(names: list[str], images: list[McdfImage]) -> None:
    first = images[0]
    same = ("outline_metric", "relsdf_base", "relsdf_rate", "outline_spread", "region_spread")
    for name, image in zip(names, images):
        for attr in same:
            if getattr(image.params, attr) != getattr(first.params, attr):
                raise AtlasError(f"frame {name!r} has {attr} {getattr(image.params, attr)}, frame {names[0]!r} "
                                 f"{getattr(first.params, attr)}: a sheet needs one setting for all")
        if image.region_fields.dtype != first.region_fields.dtype:
            raise AtlasError(f"frame {name!r} has {8 * image.region_fields.dtype.itemsize}-bit fields, frame "
                             f"{names[0]!r} {8 * first.region_fields.dtype.itemsize}-bit")
        if image.outline is not None and image.outline.dtype != first.outline.dtype:
            raise AtlasError(f"frame {name!r} has an outline of another sample type than frame {names[0]!r}")
        if image.frames:
            raise AtlasError(f"frame {name!r} is a sprite sheet itself")


def make_atlas(images_or_paths, *, size: int = 256, padding: int | None = None,
               max_size: int = DEFAULT_MAX_SIZE, progress=None, **settings) -> McdfImage:
    """Encode sprites and pack them into one sprite sheet (one set of fields, one LUT, a frame table).

    Parameters
    ----------
    images_or_paths : iterable
        Paths (files, folders, globs; each frame of an animated GIF/APNG/WebP becomes
        ``NAME-0``, ``NAME-1``, ...), (H, W, 4) uint8 RGBA arrays, already encoded
        :class:`McdfImage` objects, or ``(name, any of these)`` pairs. Frames are named after
        the file's stem, or ``frame-N``.
    size : int
        Longest side of each frame's fields, in texels (``mcdf encode --size``).
    padding : int, optional
        Texels around each frame that repeat its edge texels; default the spread rounded
        up. A renderer may sample up to this far outside a frame (shadow offsets included)
        and read exactly what the sprite alone gives.
    max_size : int
        Largest side of the sheet in texels.
    progress : callable, optional
        Called as ``progress(name, image)`` after each frame is encoded.
    **settings
        Any other setting of :data:`mcdf.options.ENCODE` (``spread``, ``outline_metric``, ...).

    Returns
    -------
    McdfImage
        With ``frames`` (in input order) and ``frame_padding``; ``info["warnings"]`` holds the
        frames' warnings, each prefixed by the frame's name.

    Raises
    ------
    AtlasError
        No inputs, two frames of one name, frames encoded with different settings, more than
        256 colours in all, or a sheet that does not fit ``max_size``.
    """
    from mcdf import __version__
    from mcdf.formats.mcdf_container import MAX_DIMENSION, MAX_PIXELS

    items = atlas_items(images_or_paths)
    if not items:
        raise AtlasError("no inputs to pack")
    if len(items) > MAX_FRAMES:
        raise AtlasError(f"{len(items)} frames, more than the {MAX_FRAMES} a frame table holds")
    names = [item.name for item in items]
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in seen:
            raise AtlasError(f"two frames would be named {name!r} ({_label(items[seen[name]])} and "
                             f"{_label(items[i])}); rename one or pass (name, path) pairs")
        seen[name] = i
    if not 1 <= max_size <= MAX_DIMENSION:
        raise AtlasError(f"max_size must lie in 1..{MAX_DIMENSION}, got {max_size}")
    spread = float(settings.get("spread", 4.0))
    padding = int(np.ceil(spread)) if padding is None else int(padding)
    if not 0 <= padding <= 1024:
        raise AtlasError(f"padding must lie in 0..1024 texels, got {padding}")
    images = []
    for item in items:
        image = _encode_item(item, {"size": size, **settings})
        images.append(image)
        if progress is not None:
            progress(item.name, image)
    _check_compatible(names, images)

    # one outline colour per frame without oIDX; oIDX for the sheet when they differ or any frame has one
    inks = [None if im.outline is None or im.outline_indices is not None else int(_colour_key(np.array([im.params.outline_colour], np.uint8))[0])
            for im in images]
    has_outline = images[0].outline is not None
    need_oidx = has_outline and (any(im.outline_indices is not None for im in images) or len({k for k in inks}) > 1)
    lut, maps, clear = _merged_lut(images, inks if need_oidx else [None] * len(images))
    where = {int(k): i for i, k in enumerate(_colour_key(lut).tolist())}

    sizes = [(im.width + 2 * padding, im.height + 2 * padding) for im in images]
    sheet_w, sheet_h, positions = pack_rectangles(sizes, max_size)
    if sheet_w * sheet_h > MAX_PIXELS:
        raise AtlasError(f"a {sheet_w}x{sheet_h} sheet exceeds the {MAX_PIXELS} texels a file holds")

    fields = np.zeros((4, sheet_h, sheet_w), images[0].region_fields.dtype)
    indices = np.full((4, sheet_h, sheet_w), clear, np.uint8)
    outline = np.zeros((sheet_h, sheet_w), images[0].outline.dtype) if has_outline else None
    outline_indices = np.zeros((sheet_h, sheet_w), np.uint8) if need_oidx else None
    corners = None
    if any(im.corners is not None for im in images):  # neutral (255, 0) where no frame has corners
        corners = np.empty((2, sheet_h, sheet_w), np.uint8)
        corners[0], corners[1] = NEUTRAL_CORNER
    pad3, pad2 = ((0, 0), (padding, padding), (padding, padding)), ((padding, padding), (padding, padding))
    frames, ink_use = [], {}
    for name, image, remap, (px, py), ink in zip(names, images, maps, positions, inks):
        rows = slice(py, py + image.height + 2 * padding)
        cols = slice(px, px + image.width + 2 * padding)
        fields[:, rows, cols] = np.pad(image.region_fields, pad3, mode="edge")
        indices[:, rows, cols] = np.pad(remap[image.region_indices], pad3, mode="edge")
        if has_outline:
            outline[rows, cols] = np.pad(image.outline, pad2, mode="edge")
        if image.corners is not None:
            corners[:, rows, cols] = np.pad(image.corners, pad3, mode="edge")
        if need_oidx:
            if image.outline_indices is not None:
                outline_indices[rows, cols] = np.pad(remap[image.outline_indices], pad2, mode="edge")
            else:
                outline_indices[rows, cols] = where[ink]
        if has_outline:  # the sheet's one outline colour (what a 1.0 reader draws): the most used
            colour = image.params.outline_colour
            ink_use[colour] = ink_use.get(colour, 0) + image.width * image.height
        sw, sh = image.source_size
        frames.append(Frame(name, px + padding, py + padding, image.width, image.height, sw, sh, image.params.cutoff))

    cutoffs = [f.cutoff for f in frames]
    params = RenderParameters(**{**images[0].params.__dict__,
                                 "cutoff": round(float(np.median(cutoffs)), 4),
                                 "outline_colour": max(ink_use, key=ink_use.get) if ink_use else (0, 0, 0, 255)})
    ratios = [im.source_size[0] / im.width for im in images if im.source_size[0]]
    ratio = float(np.median(ratios)) if ratios else 1.0
    warnings = [f"{name}: {w}" for name, im in zip(names, images) for w in im.info.get("warnings", [])]
    sheet = McdfImage(
        region_fields=fields,
        region_indices=indices,
        lut=lut,
        params=params,
        outline=outline,
        outline_indices=outline_indices,
        corners=corners,
        source_size=(max(1, round(sheet_w * ratio)), max(1, round(sheet_h * ratio))),
        info={"encoder": f"mcdf {__version__}", "atlas": {"frames": len(frames), "padding": padding,
                                                         "frame_texels": int(sum(f.width * f.height for f in frames))},
              "warnings": warnings[:256]},
        frames=frames,
        frame_padding=padding,
    )
    sheet.validate()
    return sheet


def _label(item: Item) -> str:
    if isinstance(item.source, (str, os.PathLike)):
        return str(item.source) + (f" frame {item.frame_index}" if item.frame_index is not None else "")
    return f"input of type {type(item.source).__name__}"


def frame_image(image: McdfImage, name: str) -> McdfImage:
    """Frame ``name`` of a sprite sheet as an image of its own: the fields of its rectangle.

    The rectangle holds exactly the texels the sprite was encoded to (the padding outside it
    only repeats them), so the result renders as the sprite encoded alone: at the frame's
    source size, with its own cutoff, and the same colours (the sheet's LUT, which holds the
    frame's), and its corner channels (None when every texel of the frame is neutral, as for
    a sprite without them). Raises ValueError naming the frames when there is no such frame.
    """
    f = image.frame(name)
    rows, cols = slice(f.y, f.y + f.height), slice(f.x, f.x + f.width)

    def cut(a):
        return None if a is None else np.ascontiguousarray(a[..., rows, cols])

    params = RenderParameters(**{**image.params.__dict__, "cutoff": f.cutoff})
    corners = cut(image.corners)
    if corners is not None and (corners[0] == NEUTRAL_CORNER[0]).all() and (corners[1] == NEUTRAL_CORNER[1]).all():
        corners = None
    return McdfImage(
        region_fields=cut(image.region_fields),
        region_indices=cut(image.region_indices),
        lut=image.lut.copy(),
        params=params,
        outline=cut(image.outline),
        outline_indices=cut(image.outline_indices),
        corners=corners,
        source_size=(f.source_width, f.source_height),
        info={"frame": f.name},
    )


def sheet_stats(image: McdfImage) -> dict:
    """Packing numbers of a sheet: its texels, its frames' texels and their ratio."""
    frame_texels = sum(f.width * f.height for f in image.frames)
    return {"frames": len(image.frames), "sheet_texels": image.width * image.height, "frame_texels": frame_texels,
            "ratio": round(image.width * image.height / max(frame_texels, 1), 4)}
