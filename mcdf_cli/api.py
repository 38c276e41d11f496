"""The library API: load an image, encode it to an :class:`McdfImage`, render one.

Each step runs a registered stage by name, so a plugin's stage is used exactly like a
built-in one.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from mcdf import __version__
from mcdf.errors import InputImageError, StageError
from mcdf.geometry import field_shape, per_pixel, texel_centres
from mcdf.limits import MAX_FIELD_SIZE
from mcdf.options import ENCODE, ENCODE_OUTLINE_METRICS, STORED_OUTLINE_METRIC, renamed
from mcdf.model import N_REGION_IDS, McdfImage, RenderParameters
from mcdf.pluginmanager import default_registry
from mcdf.stages import Colouring, FlatImage, Outline, StageRegistry, takes_keyword



def stage(kind: str, name: str, *, registry: StageRegistry | None = None):
    """The registered stage ``name`` of ``kind`` (a callable :class:`mcdf.stages.Stage`).

    The way for a plugin to build on another stage, a built-in one included, without
    importing its module: ``mcdf.stage("flatten", "default")(rgba, merge_threshold=8.0)``.

    Raises
    ------
    StageError
        No such stage; the message lists the names of that kind.
    """
    return (registry or default_registry()).get(kind, name)


def _source_stage(path: Path, registry: StageRegistry):
    suffix = path.suffix.lower()
    for name in registry.names("source"):
        stage = registry.get("source", name)
        if suffix in stage.attributes.get("suffixes", ()):
            return stage
    raise InputImageError(f"{path}: unsupported input type {suffix or '(no suffix)'!r}")


def input_frames(path: str | os.PathLike, *, registry: StageRegistry | None = None) -> list[tuple[int | None, str]]:
    """The items one input file makes, as ``(frame, name)``.

    A still image is one item, ``[(None, STEM)]``; an animated GIF, APNG or WebP of N frames
    is N, ``[(0, 'STEM-0'), ..., (N - 1, 'STEM-(N-1)')]``, each encoded on its own
    (``load_image(path, frame=k)``). The count comes from the source stage's ``frames``
    attribute (a function of the path; a stage without one reads still images only).
    """
    path = Path(path)
    stage = _source_stage(path, registry or default_registry())
    count = stage.attributes.get("frames")
    n = int(count(path)) if callable(count) else 1
    return [(None, path.stem)] if n <= 1 else [(k, f"{path.stem}-{k}") for k in range(n)]


def load_image(path: str | os.PathLike, *, input_size: int | None = 512, registry: StageRegistry | None = None,
               max_pixels: int | None = None, frame: int | None = None, **deprecated) -> np.ndarray:
    """Read an input image as (H, W, 4) uint8 RGBA with the source stage for its suffix.

    ``input_size`` is the longest side inputs are worked at: vector inputs are rasterised at
    it, rasters larger than it are reduced to it with an area filter on premultiplied colour
    (the antialiasing stays), smaller rasters are kept as they are; None: every input at its
    own size. Source stages take it as ``target_size`` (its old name here, which still works
    for one release). ``frame`` picks one frame of an animated input (:func:`input_frames`).
    """
    if deprecated:
        input_size = renamed(deprecated, ENCODE, "load_image", current=False).get("input_size", input_size)
    registry = registry or default_registry()
    path = Path(path)
    stage = _source_stage(path, registry)
    kwargs = {"target_size": input_size}
    if max_pixels is not None:
        kwargs["max_pixels"] = max_pixels
    if frame is not None:
        kwargs["frame"] = frame
    return _checked_rgba(stage, stage(path, **kwargs))


def encode_file(path: str | os.PathLike, *, input_size: int | None = None,
                max_pixels: int | None = None, merge_threshold: float | None = None,
                line_colours: str | None = None, frame: int | None = None, progress=None,
                registry: StageRegistry | None = None, **settings) -> McdfImage:
    """Load an input file (or one ``frame`` of an animated one) and encode it, with the settings of
    :data:`mcdf.options.ENCODE` by name.

    This is ``mcdf encode`` as a function: ``input_size`` (default twice ``size``) is the
    longest side inputs are worked at (SVGs rasterised at it, larger rasters reduced to it;
    a raster smaller than an explicit ``input_size`` is kept and a warning says so),
    ``merge_threshold`` (None: automatic, raised for lossy sources from their measured
    compression noise) and ``line_colours`` go to the
    default flatten and outline stages, the rest to :func:`encode`. The file's name is kept
    in ``info["source"]``. ``strict`` (see :func:`encode`) also fails on an SVG whose
    ``<text>`` is not drawn.
    """
    settings = renamed(settings, ENCODE, "encode_file")
    size = settings.get("size", ENCODE.size.default)
    rgba = load_image(path, input_size=input_size or 2 * size, max_pixels=max_pixels, frame=frame, registry=registry)
    notes = source_warnings(path)
    if notes and settings.get("strict"):
        raise InputImageError(f"{path}: {notes[0]} (strict)")
    if input_size is not None and max(rgba.shape[:2]) < input_size:
        notes.append(f"{Path(path).name}: input_size {input_size} is larger than the {rgba.shape[1]}x"
                     f"{rgba.shape[0]} input; worked at its own size (magnifying a raster adds no detail)")
    flatten_options = dict(settings.pop("flatten_options", None) or {})
    outline_options = dict(settings.pop("outline_options", None) or {})
    if merge_threshold is not None:
        flatten_options["merge_threshold"] = merge_threshold
    if line_colours is not None and line_colours != ENCODE.line_colours.default:
        outline_options["line_colours"] = line_colours
    image = encode(rgba, flatten_options=flatten_options or None, outline_options=outline_options or None,
                   progress=progress, registry=registry, **settings)
    # A name that is not UTF-8 gets U+FFFD, not lone surrogates, which iNFO cannot hold.
    image.info["source"] = Path(path).name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
    if frame is not None:
        image.info["frame"] = int(frame)
    image.info["warnings"] = notes + list(image.info.get("warnings", []))
    return image


def source_warnings(path: str | os.PathLike, data: bytes | None = None) -> list[str]:
    """Warnings about an input file that its pixels cannot show: an SVG's ``<text>``, drawn without fonts.

    ``data`` is the file's content when already read; otherwise an SVG is read (at most its
    size limit) and any other file gives none.
    """
    from mcdf.fit import svg_text_warning

    path = Path(path)
    if path.suffix.lower() != ".svg":
        return []
    if data is None:
        from mcdf.fileio import read_regular

        try:
            data = read_regular(path, 32 << 20)
        except OSError:
            return []
    found = svg_text_warning(data)
    return [found] if found else []


def encode(
    rgba: np.ndarray,
    *,
    size: int = ENCODE.size.default,
    outline_metric: str = ENCODE.outline_metric.default,
    relsdf_base: float = ENCODE.relsdf_base.default,
    relsdf_rate: float = ENCODE.relsdf_rate.default,
    spread: float = ENCODE.spread.default,
    reach: float = ENCODE.reach.default,
    cutoff: float | None = ENCODE.cutoff.default,
    bits: int = ENCODE.bits.default,
    min_region_area: int = ENCODE.min_region_area.default,
    flatten: str = "default",
    flatten_options: dict | None = None,
    outline: str = "dark",
    outline_options: dict | None = None,
    colouring: str = "graph",
    regions: str = "regsdf",
    strict: bool = ENCODE.strict.default,
    fit: bool = True,
    key_colour: str | tuple | None = ENCODE.key_colour.default,
    progress=None,
    registry: StageRegistry | None = None,
    corners=ENCODE.corners.default,
    **deprecated,
) -> McdfImage:
    """Encode an RGBA image into multi-colour distance fields.

    Parameters
    ----------
    rgba : (H, W, 4) ndarray of uint8
        The input, sRGB with straight alpha; fields are computed at this resolution.
    size : int
        Longest side of the field textures, in texels.
    outline_metric : {'relsdf', 'sdf', 'df', 'none'}
        Outline channel metric; 'none' keeps dark strokes as colour regions.
    relsdf_base, relsdf_rate : float
        b and r of eq. 1-2.
    spread : float
        Texels over which DF/SDF and region fields ramp from 0.5 to 0 or 1.
    reach : float
        Texels within which two regions of different colours must get different IDs.
    cutoff : float, optional
        Default outline cutoff stored in the file. None calibrates it: the cutoff at
        which the outline, rendered at input resolution, covers as many pixels as the
        input's outline (RelSDF thickens lines slightly when area-downsampled; the paper
        tuned this by hand between 0.45 and 0.55).
    bits : {8, 16}
        Field sample precision (``sample_bits``, its old name, works for one release).
    min_region_area : int
        Connected regions smaller than this many input pixels join their neighbours (raised
        for a lossy source when the flatten stage says so in ``FlatImage.settings``).
    flatten, outline, colouring, regions : str
        Names of the stages to use; ``*_options`` are passed to them as keywords.
    strict : bool
        Raise :class:`InputImageError` instead of warning when the input is not flat-colour
        art: gradients or shading, noise, a lossy source, a tiny input magnified
        (:func:`mcdf.fit.class_warnings`).
    fit : bool
        Compute ``info["fit"]`` (:func:`mcdf.fit.fit_score`: the image rendered and compared
        with the input) and the warnings that rely on it.
    key_colour : 'auto', colour or None
        Make the flat background of this colour transparent first (:mod:`mcdf.keying`: only
        the part connected to the border, its antialiased edge unmixed); 'auto' takes the
        border's colour when the border is flat, and warns when it is not. None: off.
    progress : callable, optional
        Called with the name of each step as it starts (``'flatten'``, ``'outline'``,
        ``'colouring'``, ``'regions'``, ``'fit'``), for progress displays.
    corners : str or callable, optional
        Corner channels for sharp region corners (spec ``#chunk-crnr``; opt-in, 2 bytes a
        texel): the name of a ``corners`` stage (``'polygon'``, the built-in), or a function
        of that stage's call; None (or ``'none'``) writes none.

    Returns
    -------
    McdfImage
        ``info["warnings"]`` lists anything the caller should tell the user (for example
        regions that four IDs could not separate); ``info["fit"]`` holds ``psnr`` (dB),
        ``off`` (share of pixels off by more than 8 levels) and ``size``.

    Raises
    ------
    InputImageError
        With ``strict``, the first sign that the input is not flat-colour art.
    """
    if deprecated:
        bits = renamed(deprecated, ENCODE, "encode", current=False).get("bits", bits)
    registry = registry or default_registry()
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise InputImageError(f"encode needs an (H, W, 4) uint8 image, got {rgba.dtype} {rgba.shape}")
    if outline_metric not in ENCODE_OUTLINE_METRICS:
        raise ValueError(f"outline_metric must be one of {', '.join(ENCODE_OUTLINE_METRICS)}, got {outline_metric!r}")
    outline_metric = STORED_OUTLINE_METRIC.get(outline_metric, outline_metric)  # 'relsdf' -> RelSDF 2
    if not 1 <= size <= MAX_FIELD_SIZE:
        raise ValueError(f"size must lie in 1..{MAX_FIELD_SIZE}, got {size}")
    if bits not in (8, 16):
        raise ValueError(f"bits must be 8 or 16, got {bits}")
    h, w = rgba.shape[:2]
    out_w, out_h = field_shape(w, h, size)
    px_per_texel = 0.5 * (w / out_w + h / out_h)
    params = RenderParameters(
        outline_metric=outline_metric,
        relsdf_base=relsdf_base,
        relsdf_rate=relsdf_rate,
        outline_spread=spread,
        region_spread=spread,
        cutoff=0.5 if cutoff is None else cutoff,
    )
    warnings: list[str] = []

    step = progress or (lambda name: None)
    keyed = None
    if key_colour is not None:
        rgba, keyed = _keyed(rgba, key_colour, warnings)
    step("flatten")
    flat_stage = registry.get("flatten", flatten)
    flat = flat_stage(rgba, **(flatten_options or {}))
    _check_flat(flat_stage, flat, (h, w))
    chosen = getattr(flat, "settings", None) or {}
    doubts: list[str] = []  # signs that the input is not flat-colour art (errors when strict)
    if chosen:  # a lossy source: the flatten stage chose its settings from the measured noise
        min_region_area = max(min_region_area, int(chosen.get("min_region_area", min_region_area)))
        doubts.append(f"lossy source ({getattr(flat, 'noise', 0.0):.1f} % of flat pixels wobble): merge_threshold "
                        f"{chosen.get('merge_threshold')} and min_region_area {min_region_area} chosen "
                        f"automatically (give merge_threshold to choose yourself)")

    outline_samples = None
    outline_colours = None
    layer = flat
    if outline_metric != "none":
        step("outline")
        outline_stage = registry.get("outline", outline)
        found = outline_stage(flat, **(outline_options or {}))
        if not isinstance(found, Outline):
            raise StageError(f"outline stage {outline!r} (plugin {outline_stage.plugin}) returned {type(found).__name__}, not Outline")
        _check_flat(outline_stage, found.regions, (h, w))
        metric = registry.get("field_metric", outline_metric)
        measured = relsdf3_widths(found, px_per_texel) if outline_metric == "relsdf3" else found
        field = metric(measured, spread=spread * px_per_texel, base=relsdf_base, rate=relsdf_rate)
        _check_field(metric, field, (h, w))
        small = cv2.resize(field, (out_w, out_h), interpolation=cv2.INTER_AREA)
        if outline_metric == "relsdf2":
            small = _relsdf2_centre_values(small, found, px_per_texel, (out_w, out_h))
        elif outline_metric == "relsdf3":  # the texel-centre f / (w R), linear (spec metric 5)
            from mcdf.model import RELSDF3_RANGE

            small = np.sqrt(np.maximum(_relsdf2_centre_values(small, measured, px_per_texel, (out_w, out_h),
                                                              RELSDF3_RANGE), 0.0))
            small = _least_relative_distance(np.minimum(small, 1.0), measured, px_per_texel, (out_w, out_h),
                                             RELSDF3_RANGE)
        outline_samples = _quantise(small, bits)
        changes = {"outline_colour": found.colour}
        outline_colours = outline_colour_labels(outline_stage, found, (h, w))
        if outline_colours is not None:
            changes["outline_colour"] = tuple(int(c) for c in found.regions.palette[outline_colours[1][0]])
        if cutoff is None and outline_metric not in ("relsdf2", "relsdf3"):  # they draw the edge at 0.5 as it is
            changes["cutoff"] = calibrated_cutoff(outline_samples, found.mask)
        params = RenderParameters(**{**params.__dict__, **changes})
        layer = found.regions

    region_map, region_colour = connected_regions(layer.labels, min_area=min_region_area)
    used, lut_index = np.unique(region_colour, return_inverse=True)
    lut = layer.palette[used]
    if len(lut) > 256:
        raise StageError(f"{len(lut)} colours after flattening; the LUT holds at most 256")
    outline_indices = None
    if outline_colours is not None:
        from mcdf.distance import nearest_source

        outline_labels, ordered = outline_colours
        lut, lut_of_label = _lut_with_outline_colours(lut, layer.palette, ordered)
        rows, cols = texel_centres(h, out_h), texel_centres(w, out_w)
        nearest = nearest_source(found.mask, at=(rows, cols))
        outline_indices = lut_of_label[outline_labels.ravel()[nearest]].astype(np.uint8)

    step("colouring")
    colour_stage = registry.get("colouring", colouring)
    result = colour_stage(region_map, lut_index, reach=reach * px_per_texel)
    if not isinstance(result, Colouring) or result.ids.shape != region_colour.shape:
        raise StageError(f"colouring stage {colouring!r} (plugin {colour_stage.plugin}) returned no ID per region")
    if result.ids.size and not (1 <= int(result.ids.min()) and int(result.ids.max()) <= N_REGION_IDS):
        raise StageError(f"colouring stage {colouring!r} returned IDs outside 1..{N_REGION_IDS}")
    unreported = touching_conflicts(region_map, result.ids, lut_index) - {(a, b) for a, b, _ in result.conflicts}
    if unreported:
        raise StageError(f"colouring stage {colouring!r} (plugin {colour_stage.plugin}) gave touching regions of "
                         f"different colours one ID without reporting it: {sorted(unreported)[:5]}")
    if result.conflicts:
        pixels = sum(c[2] for c in result.conflicts)
        warnings.append(
            f"{len(result.conflicts)} pairs of nearby regions had to share a region ID "
            f"({pixels} pixel pairs); colours may bleed there (fallback: {result.method})"
        )

    step("regions")
    region_stage = registry.get("regions", regions)
    fields, indices = region_stage(layer, region_map, result.ids, lut_index, spread=spread * px_per_texel,
                                   size=(out_w, out_h))
    if fields.shape != (N_REGION_IDS, out_h, out_w) or indices.shape != fields.shape:
        raise StageError(f"regions stage {regions!r} returned channels of shape {fields.shape}, not {(4, out_h, out_w)}")
    # The slots in the order that draws no seam through a fill where one can (mcdf.slots); a
    # flip under the outline is never seen: samples well inside the outline's pixels do not count.
    from mcdf.slots import slot_order

    hidden = None
    if outline_samples is not None and found.mask.any():
        inked = cv2.erode(found.mask.view(np.uint8), np.ones((3, 3), np.uint8))
        hidden = cv2.resize(inked.astype(np.float32), (2 * out_w, 2 * out_h), interpolation=cv2.INTER_AREA) > 0.99
    order = slot_order(np.asarray(fields, np.float32), hidden)
    fields, indices = np.ascontiguousarray(fields[order]), np.ascontiguousarray(indices[order])
    region_fields = _quantise(fields, bits)
    corner_channels = None
    if corners is not None and corners != "none":
        step("corners")
        corner_stage = corners if callable(corners) else registry.get("corners", corners)
        new_slot = np.argsort(order)[np.asarray(result.ids, np.int64) - 1]  # each region's slot, 0-3
        strokes = {}  # the strokes' corners too (spec #chunk-crnr 1.7): RelSDF 3 outlines
        if outline_samples is not None and outline_metric == "relsdf3" and takes_keyword(corner_stage, "outline"):
            strokes = {"outline": found, "outline_field": outline_samples}  # may lower saturated samples
        found = corner_stage(layer, new_slot[region_map], region_fields / np.float32(2**bits - 1), spread=spread,
                             **strokes)
        if found is not None:
            corner_channels = _quantise(np.asarray(found, np.float32), 8)

    image = McdfImage(
        region_fields=region_fields,
        region_indices=indices.astype(np.uint8),
        lut=np.ascontiguousarray(lut, np.uint8),
        params=params,
        outline=outline_samples,
        outline_indices=outline_indices,
        source_size=(w, h),
        corners=corner_channels,
        info={
            "encoder": f"mcdf {__version__}",
            "stages": {"flatten": flatten, "outline": outline if outline_metric != "none" else None,
                       "colouring": colouring, "regions": regions},
            "regions": int(region_colour.size),
            "colouring": {"method": result.method, "conflicts": [list(c) for c in result.conflicts[:64]]},
            "warnings": warnings,
        },
    )
    if outline_indices is not None:  # only then: single-colour outlines encode exactly as before
        image.info["outline_colours"] = len(outline_colours[1])
    if keyed is not None:
        image.info["key_colour"] = "#%02x%02x%02x" % keyed
    image.validate()
    if fit:
        from mcdf.fit import class_warnings, fit_score

        step("fit")
        image.info["fit"] = fit_score(rgba, image, registry)
        doubts += class_warnings(rgba, image, image.info["fit"], size=size)
    if doubts and strict:
        raise InputImageError(f"{doubts[0]} (strict)")
    image.info["warnings"] = doubts + warnings
    return image


def outline_colour_labels(stage, found: Outline, shape) -> tuple[np.ndarray, np.ndarray] | None:
    """The outline's colours when it has more than one, else None (one colour: ``found.colour``).

    Returns the outline stage's ``colour_labels`` (indices into ``found.regions.palette``)
    and the labels of the distinct outline colours (one label per colour value) by
    decreasing pixel count, ties to the lower label: the first is the main outline colour,
    the one a format 1.0 reader draws everywhere.
    """
    labels = found.colour_labels
    if labels is None or not found.mask.any():
        return None
    palette = found.regions.palette
    if not isinstance(labels, np.ndarray) or labels.shape != shape or labels.dtype.kind not in "iu":
        raise StageError(f"outline stage {stage.name!r} (plugin {stage.plugin}) returned colour_labels that are not "
                         f"an integer array of shape {shape}")
    on = labels[found.mask]
    if on.min() < 0 or on.max() >= len(palette):
        raise StageError(f"outline stage {stage.name!r} (plugin {stage.plugin}) returned colour_labels outside "
                         f"its regions' palette (0..{len(palette) - 1}) on outline pixels")
    counts = np.bincount(on, minlength=len(palette))
    present = np.flatnonzero(counts)
    # one entry per colour value: a palette may hold a colour twice
    key = palette[present].astype(np.int64) @ np.array([1 << 24, 1 << 16, 1 << 8, 1], np.int64)
    _, first, group = np.unique(key, return_index=True, return_inverse=True)
    if len(first) < 2:
        return None
    per_colour = np.bincount(group.ravel(), weights=counts[present]).astype(np.int64)
    order = np.lexsort((present[first], -per_colour))
    return labels, present[first][order]


def _lut_with_outline_colours(lut: np.ndarray, palette: np.ndarray, ordered: np.ndarray):
    """Append the outline colours ``palette[ordered]`` to the region LUT, reusing equal entries.

    Region colours come first, so region indices stay small (the packed texture layout
    holds them in 4 bits). Returns the LUT and, per palette label, the LUT index of its
    colour (0 for colours in neither).
    """
    entries = [tuple(int(c) for c in row) for row in lut]
    index: dict[tuple, int] = {}
    for i, colour in enumerate(entries):
        index.setdefault(colour, i)
    for label in ordered:
        colour = tuple(int(c) for c in palette[label])
        if colour not in index:
            index[colour] = len(entries)
            entries.append(colour)
    if len(entries) > 256:
        raise StageError(f"{len(lut)} region colours and {len(entries) - len(lut)} more outline colours: the LUT "
                         f"holds at most 256 (outline_options line_colours='dark' takes fewer outline colours)")
    lut_of_label = np.array([index.get(tuple(int(c) for c in row), 0) for row in palette], np.int64)
    return np.array(entries, np.uint8).reshape(-1, 4), lut_of_label


def touching_conflicts(regions: np.ndarray, ids: np.ndarray, colours: np.ndarray) -> set[tuple[int, int]]:
    """Pairs of 8-neighbouring regions of different colours that share an ID (a colouring's errors)."""
    # Each region has one ID and one colour: per pixel, the two maps (one byte each where
    # they fit), compared with each 8-neighbour. A valid colouring has no such pixel pair, so
    # the regions are looked up only where one is found.
    h, w = regions.shape
    ids, colours = np.asarray(ids), np.asarray(colours)
    if ids.size == 0:
        return set()
    id_map = per_pixel(_small_codes(ids), regions)
    colour_map = per_pixel(_small_codes(colours), regions)
    pairs = []
    small = id_map.dtype == np.uint8 and colour_map.dtype == np.uint8 and id_map.ndim == 2 and h > 1 and w > 2
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = (slice(0, h - dy), slice(max(0, -dx), w - max(0, dx)))
        b = (slice(dy, h), slice(max(0, dx), w - max(0, -dx)))
        if small:  # bytes: OpenCV's compares on the shifted views, and most often no pair at all
            same_id = cv2.compare(id_map[a], id_map[b], cv2.CMP_EQ)
            if not cv2.countNonZero(cv2.bitwise_and(same_id, cv2.compare(colour_map[a], colour_map[b], cv2.CMP_NE))):
                continue
        bad = (id_map[a] == id_map[b]) & (colour_map[a] != colour_map[b])
        if bad.any():
            pa, pb = regions[a][bad].astype(np.int64), regions[b][bad].astype(np.int64)
            pairs.append(np.stack([np.minimum(pa, pb), np.maximum(pa, pb)], axis=1))
    if not pairs:
        return set()
    return set(map(tuple, np.unique(np.concatenate(pairs), axis=0).tolist()))


def _small_codes(values: np.ndarray) -> np.ndarray:
    """``values`` as dense codes that compare as they do (equal stays equal): uint8 when few, else int64."""
    if values.dtype.kind in "iu" and values.size and 0 <= values.min() and values.max() < 256:
        return values.astype(np.uint8)
    _, codes = np.unique(values, return_inverse=True)
    return codes.reshape(values.shape).astype(np.uint8 if codes.max(initial=0) < 256 else np.int64)


def _relsdf2_centre_values(small: np.ndarray, found: Outline, px_per_texel: float, size,
                           scale: float | None = None) -> np.ndarray:
    """RelSDF 2's (and 3's) texel-centre values of ``(f / w)^2 / R^2`` from their area averages
    (spec #field-values, metrics 4 and 5; ``scale`` is R, RelSDF 2's by default).

    ``(f / w)^2`` is quadratic in the distance across a line, so its mean over a texel's k x k
    source pixels exceeds the centre value by the distance's variance over them,
    ``(k^2 - 1) / 12`` pixels^2, over ``w^2``: subtracted here, so that bicubic sampling draws
    lines at their width, thin ones included.
    """
    from mcdf.model import RELSDF2_RANGE

    scale = RELSDF2_RANGE if scale is None else scale
    variance = max(px_per_texel * px_per_texel - 1.0, 0.0) / 12.0
    if variance == 0.0 or not found.skeleton.any():
        return small
    inverse = 1.0 / (np.asarray(found.half_width, np.float32) ** 2 * np.float32(scale ** 2))
    bias = cv2.resize(inverse, size, interpolation=cv2.INTER_AREA) * np.float32(variance)
    saturated = small >= 1.0  # clamped far from lines: no quadratic to correct
    return np.where(saturated, small, np.maximum(small - bias, 0.0)).astype(np.float32)


#: RelSDF 3's largest half width, in texels: lines up to 8 texels wide keep their relative thickness
#: at every cutoff; wider shapes are drawn with the relative distance of a line this wide.
RELSDF3_MAX_HALF_WIDTH = 4.0


def relsdf3_widths(found: Outline, px_per_texel: float) -> Outline:
    """``found`` with RelSDF 3's half widths (spec #field-values, metric 5): at most
    :data:`RELSDF3_MAX_HALF_WIDTH` texels, and that much wherever the nearest edge is a wide shape's.

    - **The cap.** An 8-bit sample steps the edge by ``R w / 255`` texels: 0.2 texel on an eye
      20 texels across, which facets at 16x; with the cap at most 0.078. A cutoff moves the
      edge of a wider shape as far as that of a line of half width 4 texels instead of in
      proportion to its own ``w``, so eyes and filled shapes do not swell and shrink with the
      lines.
    - **Wide shapes keep their width up to their edge.** Pixels take ``w`` from the nearest line
      centre, and near the edge of a filled eye a thin stroke's centre a few pixels away is
      nearer than the eye's own: its small ``w`` made ``f / w`` too large there, which the
      bicubic sampling drew as a flat top on the eye and specks between it and the stroke.
      The shapes at least twice the cap wide are the union of the discs of radius ``cap``
      around their core (the pixels at least ``cap`` inside), whose edge lies ``cap`` outside
      the core: one distance transform of the core tells which pixels' nearest edge is theirs.
    """
    cap = np.float32(RELSDF3_MAX_HALF_WIDTH * px_per_texel)
    widths = np.minimum(found.half_width, cap)
    x, y, bw, bh = cv2.boundingRect((found.signed_distance >= cap).view(np.uint8))  # the core's box
    if bw:
        # Only where f / w is below the clamp (R - 1 = 4 caps from the edge) does w matter: the
        # core's box grown by 5 caps holds those pixels.
        grow = int(np.ceil(5 * cap)) + 2
        box = (slice(max(y - grow, 0), y + bh - 1 + grow + 1), slice(max(x - grow, 0), x + bw - 1 + grow + 1))
        sd = found.signed_distance[box]
        core = sd >= cap
        to_core = cv2.distanceTransform((~core).view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        # within a pixel of the wide shape's edge, or nearer to it than to any other edge
        theirs = to_core - cap <= np.maximum(-sd, 0.0) + np.float32(1.0)
        widths[box] = np.where(theirs, cap, widths[box])
    from dataclasses import replace

    return replace(found, half_width=widths)


#: Neighbour offsets and their lengths, for the chamfer passes of :func:`_least_relative_distance`.
_CHAMFER_STEPS = ((0, 1, 1.0), (0, -1, 1.0), (1, 0, 1.0), (-1, 0, 1.0),
                  (1, 1, 2 ** 0.5), (1, -1, 2 ** 0.5), (-1, 1, 2 ** 0.5), (-1, -1, 2 ** 0.5))
#: How far a pass's changes reach into the next pass of :func:`_least_relative_distance`: one
#: texel per step of the pass (each step reads the values the steps before it wrote) and one more.
_CHAMFER_REACH = len(_CHAMFER_STEPS) + 1
#: Jumps of RelSDF 3's ``f / (w R)`` larger than this (0.4 in ``f / w``) are closed by the passes.
RELSDF3_LARGEST_JUMP = 0.08


def _least_relative_distance(t: np.ndarray, found: Outline, px_per_texel: float, size, scale: float,
                             *, max_passes: int = 64) -> np.ndarray:
    """RelSDF 3's texel values ``t = f / (w R)`` with their jumps between lines closed.

    ``f / w`` is taken at the *nearest* line centre, so where the cells of a thin line and a
    thick one meet (a stroke beside a filled eye) it jumps, from about 1 on the thick line's
    side to the clamp on the thin one's, and the bicubic sampling overshoots such a jump by
    enough to draw specks of ink far from both lines (OpenMoji 1F92F: 217 per megapixel over
    its face at 2x). The relative distance to the *relatively* nearest line, ``min_i f_i / w_i``,
    is continuous and inks the same union of lines: each texel gets the least of its value and
    ``t(q) + |p - q| / (w_q R)`` over its neighbours ``q`` (``w_q`` the narrowest half width of
    ``q``'s square, in texels, so the bound never undercuts a line), by chamfer passes until
    nothing changes. Only drops of more than :data:`RELSDF3_LARGEST_JUMP` are taken: lines'
    own fields, whose steps are smaller, stay as measured.
    """
    if not found.skeleton.any():
        return t
    k = int(np.ceil(px_per_texel)) + 1
    narrowest = cv2.erode(np.asarray(found.half_width, np.float32), np.ones((k, k), np.uint8))
    slope = np.float32(px_per_texel / scale) / cv2.resize(narrowest, size, interpolation=cv2.INTER_AREA)
    h, w = t.shape
    value = np.full((h + 2, w + 2), np.inf, np.float32)  # a frame that never wins
    value[1:-1, 1:-1] = t
    rate = np.zeros((h + 2, w + 2), np.float32)
    rate[1:-1, 1:-1] = slope
    # After the first pass, a pass looks only at the box of the last pass's changes grown by
    # _CHAMFER_REACH: a texel whose neighbours kept their values since it was last compared
    # with them gets the same candidates, so nothing outside can change, and the passes make
    # the same updates in the same order as over the whole grid (most encodes change a few
    # dozen texels, in several passes, each of which used to cost a whole-grid pass).
    y0, y1, x0, x1 = 0, h, 0, w
    for _ in range(max_passes):
        changed = None
        core_value, core_rate = value[1 + y0 : 1 + y1, 1 + x0 : 1 + x1], rate[1 + y0 : 1 + y1, 1 + x0 : 1 + x1]
        for dy, dx, step in _CHAMFER_STEPS:
            near = (slice(1 + y0 + dy, 1 + y1 + dy), slice(1 + x0 + dx, 1 + x1 + dx))
            candidate = value[near] + np.float32(step) * rate[near]
            lower = candidate < core_value - np.float32(RELSDF3_LARGEST_JUMP)
            if lower.any():
                changed = lower if changed is None else changed | lower
                core_value[lower] = candidate[lower]
                core_rate[lower] = rate[near][lower]
        if changed is None:
            break
        rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
        y0, y1 = max(y0 + int(rows[0]) - _CHAMFER_REACH, 0), min(y0 + int(rows[-1]) + 1 + _CHAMFER_REACH, h)
        x0, x1 = max(x0 + int(cols[0]) - _CHAMFER_REACH, 0), min(x0 + int(cols[-1]) + 1 + _CHAMFER_REACH, w)
    return value[1:-1, 1:-1].copy()


def calibrated_cutoff(samples: np.ndarray, mask: np.ndarray, *, limits=(0.4, 0.6)) -> float:
    """The cutoff at which the outline channel, bilinearly magnified to the mask's size, covers the mask's area."""
    if not mask.any():
        return 0.5
    h, w = mask.shape
    top = float(np.iinfo(samples.dtype).max)
    magnified = cv2.resize(samples.astype(np.float32) / top, (w, h), interpolation=cv2.INTER_LINEAR)
    inked = int(mask.sum())
    value = float(np.partition(magnified.ravel(), magnified.size - inked)[magnified.size - inked])
    return round(min(max(value, limits[0]), limits[1]), 4)


def connected_regions(labels: np.ndarray, *, min_area: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Split a colour label map into 8-connected regions.

    Regions smaller than ``min_area`` pixels are given to their nearest larger region.

    Returns
    -------
    regions : (H, W) ndarray of int32, labels 0..R-1
    region_colour : (R,) ndarray of int, the colour label of each region
    """
    from mcdf.distance import nearest_source

    regions = np.zeros(labels.shape, np.int32)
    next_label = 0
    # Palette labels are small non-negative ints: as bytes when they fit (one histogram finds
    # the colours present, one byte comparison each colour's pixels), else counted or sorted.
    # (Not for tiny maps: OpenCV may read an (n, 1) array with n <= 4 as a scalar.)
    small_labels = labels.size > 64 and labels.dtype.kind in "iu" and labels.min() >= 0 and labels.max() < 256
    labels8 = labels.astype(np.uint8) if small_labels else None
    if labels8 is not None:
        colours = np.flatnonzero(cv2.calcHist([labels8], [0], None, [256], [0, 256]).ravel())
    else:
        colours = np.flatnonzero(np.bincount(labels.ravel())) if labels.size and labels.min() >= 0 else np.unique(labels)
    colour_of_region = []
    for colour in colours:
        # On the colour's bounding box only, from even coordinates: OpenCV scans 2x2 blocks
        # and numbers components in that scan's order, which the box then keeps.
        mask = cv2.compare(labels8, int(colour), cv2.CMP_EQ) if labels8 is not None else (labels == colour).view(np.uint8)
        x, y, bw, bh = cv2.boundingRect(mask)
        box = (slice(y & ~1, y + bh), slice(x & ~1, x + bw))
        count, comp = cv2.connectedComponents(mask[box], connectivity=8, ltype=cv2.CV_32S)
        # This colour's pixels of the box get their component's number from next_label on
        # (OpenCV writes into the view, where the mask is set; tiny boxes go to numpy).
        target = regions[box]
        written = cv2.add(comp, next_label - 1, dst=target, mask=mask[box]) if comp.size > 64 else None
        if written is not target:
            np.copyto(target, comp + (next_label - 1), where=comp > 0)
        next_label += count - 1
        colour_of_region += [colour] * (count - 1)
    colour_of_region = np.array(colour_of_region, labels.dtype)
    areas = np.bincount(regions.ravel(), minlength=next_label)
    present = np.ones(next_label, bool)
    too_small = areas < min_area
    if too_small.any():
        small = per_pixel(too_small, regions)
        if not small.all():
            # Each pixel of a small region takes the region of its nearest pixel in a large
            # one (so whole small regions go, and no large one loses a pixel).
            moved = np.flatnonzero(small)
            flat = regions.ravel()
            flat[moved] = flat[nearest_source(~small).ravel()[moved]]
            present = ~too_small
    # Close the gaps left by absorbed regions; the order (by colour, then raster order
    # within a colour, as connectedComponents numbers them) is deterministic. An absorbed
    # pixel takes its region and colour from the same pixel, so each region keeps its colour.
    if not present.all():
        renumber = (np.cumsum(present) - 1).astype(np.int32)
        regions = per_pixel(renumber, regions)
    return regions, colour_of_region[present]


def render(
    image: McdfImage,
    *,
    width: int | None = None,
    height: int | None = None,
    scale: float | None = None,
    cutoff: float | None = None,
    background: tuple[int, int, int, int] | None = None,
    renderer: str = "cpu",
    registry: StageRegistry | None = None,
    outline_colour=None,
    shadow=None,
    palette=None,
    layout: str | None = None,
    max_memory: int | None = None,
    frame: str | None = None,
) -> np.ndarray:
    """Render ``image`` to (height, width, 4) uint8 RGBA with the named renderer stage.

    Give ``width``, ``height``, both, or ``scale`` (relative to the source size); the
    missing side follows the source's aspect ratio. By default the source size.

    Effects (spec ``#effects``), passed to the renderer only when given:
    ``outline_colour`` (r, g, b[, a]) or '#rrggbb[aa]' replaces the file's outline colour;
    ``shadow`` (dx, dy, softness, colour) draws a drop shadow (a glow at offset 0) under the
    sprite, offset and softness in texels; ``palette`` {LUT index or '#rrggbb[aa]': colour}
    swaps LUT colours without re-encoding. ``layout`` ('separate', 'paper', 'packed')
    draws from the textures of that layout (spec ``#layouts``). ``max_memory`` (bytes; default
    :func:`mcdf.budget.max_memory`, 1.5 GiB) refuses, before allocating, a render that would
    need more (:class:`mcdf.budget.MemoryBudgetError`). ``frame`` draws one frame of a sprite
    sheet (``mcdf atlas``) as that sprite encoded alone looks: sizes and ``scale`` are then
    the frame's, and its own cutoff is the default (ValueError naming the frames when the
    sheet has no such frame, or when the image has no frame table).
    """
    registry = registry or default_registry()
    if frame is not None:
        from mcdf.atlas import frame_image

        image = frame_image(image, frame)
    width, height = output_size(image, width=width, height=height, scale=scale)
    # Before any allocation: a 4 KB file declaring an 8192x8192 source would take 7.5 GB at
    # that size. ``max_memory`` (default mcdf.budget.max_memory()) refuses it in one line.
    from mcdf import budget

    budget.check(None, budget.RENDER_BYTES_PER_PIXEL * width * height, f"rendering at {width}x{height}", max_memory)
    stage = registry.get("renderer", renderer)
    effects = {k: v for k, v in (("outline_colour", outline_colour), ("shadow", shadow), ("palette", palette),
                                 ("layout", layout)) if v is not None}
    missing = [k for k in effects if not takes_keyword(stage, k)]
    if missing:
        raise StageError(f"renderer {renderer!r} (plugin {stage.plugin}) does not support {', '.join(missing)}")
    pixels = stage(image, width=width, height=height, cutoff=cutoff, background=background, **effects)
    if not isinstance(pixels, np.ndarray) or pixels.shape != (height, width, 4) or pixels.dtype != np.uint8:
        raise StageError(f"renderer {renderer!r} (plugin {stage.plugin}) did not return a ({height}, {width}, 4) uint8 image")
    return pixels


def output_size(image: McdfImage, *, width=None, height=None, scale=None) -> tuple[int, int]:
    """Resolve a render size from any of width, height and scale."""
    sw, sh = image.source_size
    if not (sw and sh):
        sw, sh = image.width, image.height
    if scale is not None:
        if width is not None or height is not None:
            raise ValueError("give either scale or width/height, not both")
        if not scale > 0:
            raise ValueError(f"scale must be > 0, got {scale}")
        width, height = round(sw * scale), round(sh * scale)
    elif width is None and height is None:
        width, height = sw, sh
    elif height is None:
        height = round(width * sh / sw)
    elif width is None:
        width = round(height * sw / sh)
    width, height = max(1, int(width)), max(1, int(height))
    if width > 32768 or height > 32768 or width * height > 1 << 28:
        raise ValueError(f"render size {width}x{height} is too large")
    return width, height


def _keyed(rgba: np.ndarray, key_colour, warnings: list[str]) -> tuple[np.ndarray, tuple | None]:
    """``rgba`` with its flat background keyed out (:mod:`mcdf.keying`), and the key used (None: none)."""
    from mcdf.colours import parse_colour
    from mcdf.keying import border_key, key_background

    if isinstance(key_colour, str) and key_colour.strip().lower() == "auto":
        key = border_key(rgba)
        if key is None:
            warnings.append("key_colour auto: the border is not one flat opaque colour; nothing was keyed out "
                            "(give the colour: key_colour='#ffffff')")
            return rgba, None
    else:
        colour = parse_colour(key_colour) if isinstance(key_colour, str) else tuple(key_colour)
        if colour is None or len(colour) < 3:
            raise ValueError(f"key_colour must be 'auto' or a colour, got {key_colour!r}")
        key = tuple(int(c) for c in colour[:3])
    return key_background(rgba, key), key


def _quantise(field: np.ndarray, bits: int) -> np.ndarray:
    top = (1 << bits) - 1
    samples = np.rint(field * top)
    np.maximum(np.float32(0), samples, out=samples)  # np.clip's bits (fields are finite), in half its time
    np.minimum(samples, np.float32(top), out=samples)
    return samples.astype(np.uint8 if bits == 8 else np.uint16)


def _checked_rgba(stage, rgba) -> np.ndarray:
    if not isinstance(rgba, np.ndarray) or rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise StageError(f"source stage {stage.name!r} (plugin {stage.plugin}) did not return an (H, W, 4) uint8 image")
    return rgba


def _check_flat(stage, flat, shape) -> None:
    if (
        not isinstance(flat, FlatImage)
        or flat.labels.shape != shape
        or flat.palette.ndim != 2
        or flat.palette.shape[1] != 4
        or flat.labels.min(initial=0) < 0
        or flat.labels.max(initial=0) >= len(flat.palette)
    ):
        raise StageError(f"{stage.kind} stage {stage.name!r} (plugin {stage.plugin}) returned an invalid FlatImage")


def _check_field(stage, field, shape) -> None:
    if not isinstance(field, np.ndarray) or field.shape != shape or not np.isfinite(field).all():
        raise StageError(f"field metric {stage.name!r} (plugin {stage.plugin}) returned an invalid field")
