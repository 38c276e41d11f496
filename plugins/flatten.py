"""Colour flattening: an antialiased RGBA raster to flat colour regions plus a palette.

Cartoon art is flat colour regions joined by thin antialiased edges. The edges must not
become regions of their own (slivers would each need a field), so the palette is built
only from *flat* pixels (those whose 3x3 neighbourhood is nearly uniform). Every other
pixel is a blend: it is explained as a mix of the nearest flat pixel's colour A and the
palette colour B that fits best, and takes B if it is more than half B. That puts each
edge where the source's coverage crosses one half, and keeps antialiased strokes too thin
to have any flat pixel of their own (a 2-3 pixel line is all edge).

Colours are RGBA: a flat semi-transparent fill (``opacity=".4"``) is a palette colour like
any other, with its own alpha, and blends are unmixed on premultiplied colour, so an
antialiased edge between a semi-transparent fill and the transparent background (or an
opaque fill) is placed where its coverage crosses one half, as an opaque one is.
"""

from __future__ import annotations

import cv2
import numpy as np

from mcdf import hookimpl
from mcdf.distance import _edge_offset, nearest_value, premultiplied
from mcdf.errors import InputImageError
from mcdf.stages import FlatImage

MAX_PALETTE = 256


def flatten_colours(
    rgba: np.ndarray,
    *,
    merge_threshold: float | None = None,
    flat_tolerance: int = 10,
    alpha_threshold: int = 128,
    min_alpha: int = 8,
    min_area: int = 8,
    max_colours: int = MAX_PALETTE,
) -> FlatImage:
    """Flatten an RGBA image to a label map and palette.

    Parameters
    ----------
    rgba : (H, W, 4) ndarray of uint8
        sRGB colour with straight alpha.
    merge_threshold : float, optional
        Colours closer than this merge into one palette entry: CIE76 delta E in CIELAB, with
        alpha as a fourth term (:data:`ALPHA_WEIGHT` units per alpha level, so full alpha
        against none is as far as white from black). None (the default): automatic,
        :data:`MERGE_THRESHOLD` for clean art; for a lossy source (a JPEG, a lossy WebP),
        whose :func:`compression_noise` is over :data:`NOISE_LEVEL`, raised
        (:func:`noise_settings`), and flat pixels, blends and small colours judged with
        tolerances to match. A number is used as it is, noise or not.
    flat_tolerance : int, optional
        A pixel is flat if no channel (alpha included) in its 3x3 neighbourhood differs by
        more than this.
    alpha_threshold : int, optional
        Colours found only in edge pixels (strokes too thin to have a flat pixel) are
        opaque at this alpha or more and transparent background below it.
    min_alpha : int, optional
        Pixels with alpha below this are transparent background; flat pixels at or above
        it keep their alpha (semi-transparent flat colours).
    min_area : int, optional
        Palette colours covering fewer flat pixels than this are dropped (their pixels
        join a neighbour), so noise does not become regions.
    max_colours : int, optional
        Palette size cap; further colours join their nearest palette entry.

    Returns
    -------
    FlatImage
        ``labels`` (H, W) int32 and ``palette`` (P, 4) uint8 straight-alpha RGBA. A
        transparent background, if any, is the entry (0, 0, 0, 0). ``noise`` is the
        measured compression noise and ``settings`` the automatic settings it chose ({}
        for clean art or an explicit ``merge_threshold``).

    Notes
    -----
    Deterministic: palette entries are taken in order of decreasing pixel count, ties
    broken by colour value, and each entry is its most frequent member colour, so
    colours straight from a vector source are kept exactly.
    """
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise InputImageError(f"flatten needs an (H, W, 4) uint8 image, got {rgba.dtype} {rgba.shape}")
    rgba = np.ascontiguousarray(rgba)
    visible = rgba[..., 3] >= min_alpha
    # RGBA zeroed where transparent (OpenCV on all four channels at once: numpy's per-pixel
    # broadcasts over 4 channels cost several times as much).
    v8 = visible.view(np.uint8) * np.uint8(255)
    keyed = cv2.bitwise_and(rgba, cv2.merge((v8, v8, v8, v8)))
    # Flat: no channel of the 3x3 neighbourhood spreads over more than flat_tolerance.
    spread = cv2.morphologyEx(keyed, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
    noise = compression_noise(spread)
    chosen = {}
    automatic = merge_threshold is None
    if merge_threshold is None and rgba.shape[0] * rgba.shape[1] >= MIN_NOISE_PIXELS:
        near_edges = (compression_noise(spread, within=EDGE_NOISE_REACH, wobble=QUIET_SPREAD)
                      if noise <= NOISE_LEVEL else 0.0)
        if near_edges > EDGE_NOISE_LEVEL:  # lossy, or clean edges between close colours: which?
            near_edges = compression_noise(spread, within=EDGE_NOISE_REACH, wobble=QUIET_SPREAD, image=keyed)
        chosen = noise_settings(noise, near_edges)
        merge_threshold = chosen.get("merge_threshold", MERGE_THRESHOLD)
        flat_tolerance = max(flat_tolerance, chosen.get("flat_tolerance", flat_tolerance))
        min_area = max(min_area, chosen.get("min_area", min_area))
    if merge_threshold is None:
        merge_threshold = MERGE_THRESHOLD
    unmix_tolerance = chosen.get("unmix_tolerance", UNMIX_TOLERANCE)
    keep = None  # a lossy source's entries that are colours whatever _drop_codec_colours says
    flat = cv2.threshold(spread, flat_tolerance, 255, cv2.THRESH_BINARY)[1].view(np.uint32)[..., 0] == 0
    if not flat.any():  # e.g. noise or a 1x1 image: fall back to every pixel
        flat = np.ones_like(flat)

    # Pixel colour keys: a << 24 | r << 16 | g << 8 | b as uint32, 0 for transparent (BGRA
    # bytes read as a little-endian uint32 are that key); palette keys are int64, -1 for
    # transparent (:func:`_palette_keys`).
    key = cv2.cvtColor(keyed, cv2.COLOR_RGBA2BGRA).view("<u4")[..., 0].astype(np.uint32, copy=False)
    colours, counts, colour_of_pixel = _by_frequency(key[flat])
    colours = _palette_keys(colours)
    peaks = PEAK_DISTANCE if chosen else None  # a lossy source: a second peak is a colour, however near
    distinct = None
    if automatic and not chosen and noise <= NOISE_LEVEL:
        distinct = _exact_colours(colours, counts, colour_of_pixel, spread, flat, merge_threshold)
    representatives, palette_id = _merge_colours(colours, counts, merge_threshold, min_area, max_colours, peaks,
                                                 distinct)
    seeds = np.full(key.shape, -1, np.int32)
    seeds[flat] = palette_id[colour_of_pixel]
    palette_keys = colours[representatives]
    if chosen:
        seeds, palette_keys = _split_regions(keyed, seeds, palette_keys, min_area, max_colours)
    observed = premultiplied(rgba).reshape(-1, 4)

    # A lossy source's blend is first explained by the colours whose flat pixels are near it
    # (ringing is never a third colour), then by any.
    reach = LOSSY_REACH if chosen else None
    labels, unexplained = _label_blends(seeds, observed, _palette_rgba(palette_keys), unmix_tolerance, reach)
    if unexplained.size and len(palette_keys) < max_colours:
        # Colours that only occur in non-flat pixels (strokes too thin to have a flat
        # pixel): the most frequent of the pixels that no blend of two or three
        # palette colours explains (three meet where a stroke's edge crosses a fill's).
        # An edge pixel's alpha is its coverage, not its colour's: opaque from alpha_threshold.
        edge_keys = _opaque_keys(key.ravel()[unexplained], alpha_threshold)
        extra_keys, extra_counts, edge_rank = _by_frequency(edge_keys)
        extra_keys = _palette_keys(extra_keys)
        reps, group = _merge_colours(extra_keys, extra_counts, merge_threshold, min_area, max_colours - len(palette_keys))
        candidates = extra_keys[reps]
        to_known = np.linalg.norm(_to_lab(candidates)[:, None, :] - _to_lab(palette_keys)[None], axis=2)
        distinct = to_known.min(axis=1) > merge_threshold
        if not chosen:
            # Clean art: a thin band of a colour between two others (a white gap 1-3 px wide between
            # red and blue) has no flat pixel, and its edge pixels are mixes of the band's colour and
            # the fill beside it, a run of values each far from the others: only the band's colour is
            # a colour, the rest are its blends with a known one.
            known_pm = premultiplied(_palette_rgba(palette_keys))
            exactly = np.full(len(extra_keys), -1, np.int64)
            exactly[reps] = np.arange(len(reps))
            together = _sharing_parts(exactly[edge_rank], unexplained, key.shape, len(reps))
            distinct &= ~_mixes_of_others(premultiplied(_palette_rgba(candidates)), known_pm, unmix_tolerance,
                                          together)
            # ... and the band's colour is its purest pixels', not its most frequent mix's: a white band
            # 2 px wide beside light grey has as many pixels of (239, 239, 239) as of white, 6 delta E apart.
            candidates = _purest_members(extra_keys, extra_counts, group, reps, distinct, known_pm, min_area,
                                         unmix_tolerance)
        edge_lab = _to_lab(_palette_keys(edge_keys))
        banded = np.zeros_like(distinct)
        if chosen:
            # A lossy source: a colour within the merge threshold of a known one is still a colour
            # if its pixels lie in one connected band, not in the codec's scattered islands.
            banded = ~distinct & (to_known.min(axis=1) > PEAK_DISTANCE)
            banded[banded] = _banded_colours(edge_lab, _to_lab(candidates), banded, unexplained, key.shape,
                                             merge_threshold, min_area)
        new = candidates[distinct | banded]
        if new.size:
            near = np.linalg.norm(edge_lab[:, None, :] - _to_lab(new)[None], axis=2)
            if banded.any():  # a banded colour takes only the pixels nearer it than any known colour
                to_palette = np.linalg.norm(edge_lab[:, None, :] - _to_lab(palette_keys)[None], axis=2).min(axis=1)
                mine = banded[distinct | banded]
                near[:, mine] = np.where(near[:, mine] < to_palette[:, None], near[:, mine], np.inf)
            match = near.min(axis=1) <= merge_threshold
            seeds.ravel()[unexplained[match]] = len(palette_keys) + np.argmin(near[match], axis=1)
            if banded.any():
                # The band's flat pixels (where it is wide enough to have some) joined the known
                # colour near it: those nearer the band's colour than their entry's are the band's.
                entries = len(palette_keys) + np.flatnonzero(mine)
                flat_lab = _to_lab(colours)[colour_of_pixel]
                own = np.linalg.norm(flat_lab - _to_lab(palette_keys)[np.maximum(seeds[flat], 0)], axis=1)
                to_band = np.linalg.norm(flat_lab[:, None, :] - _to_lab(new[mine])[None], axis=2)
                moved = (seeds[flat] >= 0) & (to_band.min(axis=1) < own)
                flat_seeds = seeds[flat]
                flat_seeds[moved] = entries[np.argmin(to_band[moved], axis=1)]
                seeds[flat] = flat_seeds
                keep = np.zeros(len(palette_keys) + len(new), bool)
                keep[entries] = True
                first = np.full(len(keep), -1, np.int64)
                where = np.flatnonzero(np.isin(seeds.ravel(), entries))
                first[seeds.ravel()[where[::-1]]] = where[::-1]  # the first pixel of each
                probe = first[entries][first[entries] >= 0]
            palette_keys = np.concatenate([palette_keys, new])
            labels, _ = _label_blends(seeds, observed, _palette_rgba(palette_keys), unmix_tolerance, reach)
    if chosen:
        # A lossy source: its edges are blurred and ring, so neither the blend labels nor the
        # colours the sub-pixel distances read can be taken pixel by pixel (see _lossy_edges).
        seeds, labels, palette_keys = _drop_codec_colours(seeds, labels, palette_keys, merge_threshold,
                                                          2 * unmix_tolerance, keep)
        palette_keys = _median_colours(keyed, seeds, palette_keys)
        seeds, labels, palette_keys = _merge_near_colours(keyed, seeds, labels, palette_keys, merge_threshold)
        if keep is not None:  # the banded entries, renumbered: each one's first seed pixel says which it is now
            keep = np.isin(np.arange(len(palette_keys)), seeds.ravel()[probe])
        known = _shape_parts(labels, _palette_rgba(palette_keys), 2 * unmix_tolerance, keep)
        exact_alpha = _alpha_is_exact(spread)
        labels, edges = _lossy_edges(known, observed, _palette_rgba(palette_keys), exact_alpha=exact_alpha)
        # A colour with few pixels far from its edges has no unbiased flat pixels: it is fitted
        # to the source through a blur model on these labels, and the edges placed again.
        fitted = _fitted_colours(observed, labels, palette_keys)
        if (fitted != palette_keys).any():
            palette_keys = fitted
            labels, edges = _lossy_edges(known, observed, _palette_rgba(palette_keys), exact_alpha=exact_alpha)
        observed = edges
    return FlatImage(labels=labels, palette=_palette_rgba(palette_keys), source=rgba, observed=observed,
                     noise=noise, settings=chosen)


#: The merge threshold for clean art (CIE76 delta E).
MERGE_THRESHOLD = 8.0
#: Largest distance of a blend pixel from its two colours' mixing line (premultiplied, 0-1) for clean art.
UNMIX_TOLERANCE = 0.06
#: :func:`compression_noise` (per cent) above which a source counts as lossy. Clean rasterised
#: OpenMoji measure 0.00-0.02 at 128-512 pixels; q50-q90 JPEGs and q60-q90 lossy WebPs of the
#: same art 0.9-8.9.
NOISE_LEVEL = 0.5
#: :func:`compression_noise` above which the wobble is no codec's but smooth shading (a gradient
#: steps by a level or two from pixel to pixel everywhere): the clean-art settings stay.
SHADING_LEVEL = 50.0
#: Inputs of fewer pixels (a 16x16 icon is nearly all edge) are never judged lossy.
MIN_NOISE_PIXELS = 64 * 64
#: Largest 3x3 spread (levels) of a pixel counted in :func:`compression_noise`: larger is an edge.
QUIET_SPREAD = 24
#: Largest 3x3 spread (levels) of a wobble: a codec's quantisation noise, not antialiasing.
WOBBLE = 4


def compression_noise(spread: np.ndarray, within: int | None = None, wobble: int = WOBBLE,
                      image: np.ndarray | None = None) -> float:
    """The share (per cent) of the pixels that are no edge whose 3x3 neighbourhood wobbles.

    ``spread`` is the (H, W, 4) uint8 morphological gradient (3x3 max - min, per channel)
    of the input. Flat colour regions of clean art are exactly uniform and antialiasing
    spreads over many levels; a lossy codec's quantisation leaves flat regions and the
    pixels near every edge wobbling by 1 to :data:`WOBBLE` levels. Pixels whose spread
    exceeds :data:`QUIET_SPREAD` (edges), and those within 2 pixels of them (antialiasing),
    are left out of the count. ``within`` (pixels): count only the pixels this near an edge,
    where a codec's blocks carry the edge's error (a JPEG of large flat areas is exact in
    most of them: the share of all quiet pixels can be as low as clean art's); ``wobble``:
    the largest spread counted (ringing beside an edge is larger than a flat area's wobble);
    ``image``: the (H, W, 4) input the spread is of; given, a pixel within :data:`STEP_REACH`
    of two exactly flat pixels (spread 0) whose colours differ by more than :data:`WOBBLE`
    levels in some channel is not counted: it is the antialiasing of a clean edge between two
    close colours (cel shading, a translucent fill over another), which spreads over fewer
    levels than :data:`QUIET_SPREAD`, while a codec's wobble lies between flat pixels of one
    colour, or of colours a level or two apart (the blocks of a JPEG).
    """
    spread = np.ascontiguousarray(spread)

    def any_above(level: int) -> np.ndarray:  # per pixel: some channel spreads over ``level`` (4 bytes as one word)
        return cv2.threshold(spread, level, 255, cv2.THRESH_BINARY)[1].view(np.uint32)[..., 0] != 0

    edges = any_above(QUIET_SPREAD).view(np.uint8)
    # Antialiasing beside an edge spreads over a few levels too: only pixels 3 or more away count.
    away = cv2.dilate(edges, np.ones((5, 5), np.uint8)) == 0
    if within is not None:
        away &= cv2.dilate(edges, np.ones((2 * within + 1, 2 * within + 1), np.uint8)) > 0
    quiet = int(np.count_nonzero(away))
    wobbling = away & (spread.view(np.uint32)[..., 0] != 0) & ~any_above(wobble)
    if image is not None and wobbling.any():
        wobbling &= ~_between_close_flats(image, spread)
    wobbling = int(np.count_nonzero(wobbling))
    return 100.0 * wobbling / quiet if quiet else 0.0


#: Pixels within which two exactly flat pixels of different colours make a wobbling pixel a clean
#: edge's antialiasing (:func:`compression_noise`): a 1-2 px ramp and the 3x3 spread beside it.
STEP_REACH = 3


def _between_close_flats(image: np.ndarray, spread: np.ndarray) -> np.ndarray:
    """Per pixel: some two exactly flat pixels within :data:`STEP_REACH` differ by more than :data:`WOBBLE` levels."""
    exact = (spread.view(np.uint32)[..., 0] == 0).view(np.uint8)[..., None]
    window = np.ones((2 * STEP_REACH + 1, 2 * STEP_REACH + 1), np.uint8)
    highest = cv2.dilate(image * exact, window)  # non-flat pixels count as 0 for the highest, 255 for the lowest
    lowest = cv2.erode(image | ((1 - exact) * np.uint8(255)), window)
    return cv2.threshold(cv2.subtract(highest, lowest), WOBBLE, 255, cv2.THRESH_BINARY)[1].view(np.uint32)[..., 0] != 0


#: :func:`compression_noise` within :data:`EDGE_NOISE_REACH` pixels of an edge, of spreads up to
#: :data:`QUIET_SPREAD` (per cent), above which a source counts as lossy however flat the rest:
#: the 48 shared OpenMoji at 512 px measure 0.00-0.17 as PNGs (over white or not), 24-64 as q50
#: JPEGs (one of which measures 0.30 over all quiet pixels, under :data:`NOISE_LEVEL`), 15-75 at
#: q90-q95; a q50 JPEG of a few flat shapes on 256 px, 0.33 over all quiet pixels, 6.7. Clean
#: rasters of 68 SVGs (the 48, the corner shapes, the bundled; 128-1024 px, with alpha and over
#: white: 476 of at least 64 x 64) measure at most 0.23; 4:4:4 JPEGs of a few large flat shapes
#: ring least, 0.45-1.8 at q50-q75 (benchmarks/data/corners: chevrons, curved-leaf-on-square,
#: star-on-square; 300 other JPEGs of the shapes and half the 48 at q50-q95, 4:2:0 or 4:4:4, over
#: 2), and went the clean way under 2 (18 colours and 361 regions where the PNG gives 3). A clean
#: source taken for a lossy one loses a little sharpness; a JPEG taken for clean art, 10-15 dB.
EDGE_NOISE_LEVEL = 0.4
#: Pixels from an edge within which :func:`compression_noise` counts for :data:`EDGE_NOISE_LEVEL`
#: (one JPEG block beyond the antialiasing).
EDGE_NOISE_REACH = 8


def noise_settings(noise: float, near_edges: float = 0.0) -> dict:
    """The flatten settings for a source of :func:`compression_noise` ``noise`` ({} for clean art or shading).

    Lossy: ``noise`` over :data:`NOISE_LEVEL`, or the share ``near_edges`` (within
    :data:`EDGE_NOISE_REACH`) over :data:`EDGE_NOISE_LEVEL`; shading (``noise`` over
    :data:`SHADING_LEVEL`) is not.

    For a lossy source: ``merge_threshold`` 20 delta E (ringing beside edges is 10-15
    delta E off the true colour), ``flat_tolerance`` 24 (a flat region wobbles), colours
    of fewer than 64 flat pixels dropped, blends explained within twice the clean tolerance,
    and ``min_region_area`` 32 pixels (islands of ringing join their neighbours; the encoder
    reads it from :attr:`FlatImage.settings`).
    """
    if noise > SHADING_LEVEL or (noise <= NOISE_LEVEL and near_edges <= EDGE_NOISE_LEVEL):
        return {}
    return {"merge_threshold": 20.0, "flat_tolerance": QUIET_SPREAD, "min_area": 64,
            "unmix_tolerance": 2 * UNMIX_TOLERANCE, "min_region_area": 32}


#: sRGB to YCbCr (BT.601), alpha kept: the space lossy codecs quantise in.
_YCBCR = np.array([[0.299, 0.587, 0.114, 0.0], [-0.168736, -0.331264, 0.5, 0.0], [0.5, -0.418688, -0.081312, 0.0],
                   [0.0, 0.0, 0.0, 1.0]], np.float32)
#: Weight of the colour-difference channels against luma when a lossy source's edge pixels are
#: unmixed: codecs subsample and quantise chroma hardest, so luma places an edge best.
LOSSY_CHROMA_WEIGHT = 1.0
#: How far (pixels) the flat pixels of a lossy source's blend's third colour may lie, for a pixel
#: of three colours to take it (:func:`_label_blends`): a thin band between two others (OpenMoji
#: 1F31C's orange between black and yellow) has flat pixels somewhere along it, a colour a chroma
#: smear happens to fit is far away.
THREE_COLOUR_REACH = 16
#: How far (pixels) from a boundary between colours a lossy source's pixels count as blends.
LOSSY_REACH = 4
#: Smoothing (Gaussian sigma, pixels) of each colour's coverage before its edge is found.
LOSSY_SMOOTHING = 0.6
#: Smoothed coverage is clipped to [this, 1 - this] before its logit (noise far from the edge
#: would give logits without bound).
LOGIT_CLIP = 0.02


#: Largest inscribed radius (pixels) of a lossy source's colour that may be a codec's artefact.
CODEC_ARTEFACT_RADIUS = 3.0
#: Largest inscribed radius (pixels) of a part of a lossy source's colour that may be ringing.
RINGING_RADIUS = 2.0
#: Weight of chroma against luma in :func:`_codec_distance` (JPEG at q50 quantises chroma about
#: twice as coarsely as luma).
CODEC_CHROMA_WEIGHT = 0.5


def _codec_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (8-bit levels) of straight sRGB colours (..., 4) in YCbCr, chroma weighted :data:`CODEC_CHROMA_WEIGHT`."""
    weights = np.diag(np.array([1.0, CODEC_CHROMA_WEIGHT, CODEC_CHROMA_WEIGHT, 1.0], np.float32)) @ _YCBCR
    return np.linalg.norm((a.astype(np.float32) - b.astype(np.float32)) @ weights.T, axis=-1)


def _drop_codec_colours(seeds: np.ndarray, labels: np.ndarray, palette_keys: np.ndarray, threshold: float,
                        tolerance: float, keep: np.ndarray | None = None):
    """A lossy source's palette without the colours its codec made: ``(seeds, labels, palette_keys)``.

    Such a colour covers only a thin band (inscribed radius at most
    :data:`CODEC_ARTEFACT_RADIUS`) and is either the colour of a more frequent entry shifted
    mostly in chroma (ringing of a chroma edge, which codecs quantise hardest: a blue-black
    inside a black stroke beside yellow; within ``threshold`` levels by
    :func:`_codec_distance`), or a mix of two more frequent entries (within ``tolerance``,
    premultiplied, of the segment between them: a blurred edge wide enough to have flat
    pixels). A real colour differs from its neighbours in luma too, or covers more than a
    band. Its pixels become unlabelled (-1) in ``seeds`` and ``labels``; the most frequent
    entry (by labelled pixels, the order "more frequent" means here) always stays, and so do the
    entries ``keep`` marks (bool per entry: colours :func:`_banded_colours` found in one band), and
    so does a colour of which :data:`BAND_PART_SHARE` of the labelled pixels lie in parts of at least
    :data:`BAND_PART_PIXELS`: one long band (a white line 4 px wide beside light grey, 225, which is
    near the grey's end of the mixing line from grey to blue), where a codec's colours are islands.
    """
    palette = _palette_rgba(palette_keys)
    pm = premultiplied(palette)
    drop = np.zeros(len(palette_keys), bool)
    # By the pixels each labels, most first: colours found only in edge pixels (thin strokes) come
    # last in the palette, after the codec colours that are mixes of them (a dark red in black
    # strokes beside thin red ones, OpenMoji 1F4DA).
    counts = np.bincount(labels[labels >= 0], minlength=len(palette_keys))
    order = np.lexsort((np.arange(len(palette_keys)), -counts))
    for n, k in enumerate(order[1:], start=1):
        if palette_keys[k] < 0 or (keep is not None and keep[k]):
            continue
        earlier = order[:n]
        before = earlier[~drop[earlier] & (palette_keys[earlier] >= 0)]
        shifted = before.size and _codec_distance(palette[before], palette[k]).min() <= threshold
        mixed = False
        if not shifted and len(before) >= 2:
            i, j = np.triu_indices(len(before), 1)
            a, b = pm[before[i]], pm[before[j]]
            axis = b - a
            t = np.clip(np.einsum("ij,ij->i", pm[k] - a, axis) / np.maximum(np.einsum("ij,ij->i", axis, axis), 1e-12),
                        0, 1)
            mixed = bool((np.linalg.norm(pm[k] - a - t[:, None] * axis, axis=1) <= tolerance).any())
        if not (shifted or mixed):
            continue
        mine = (seeds == k).view(np.uint8)
        # Thin in its flat pixels and in the pixels it labels: a small fill inside a stroke (orange
        # eyebrows, 241, 179, 28, on OpenMoji 1F92F's yellow face, near the yellow-black line) has few
        # flat pixels in a lossy source, but the blends it explains make it as thick as it is drawn.
        drop[k] = all(_inscribed_radius(part) <= CODEC_ARTEFACT_RADIUS for part in (mine, (labels == k).view(np.uint8)))
        if drop[k]:
            # One long band of its own is the art's (a pale yellow line on cream, a white one beside
            # light grey), not the codec's: its ringing and chroma smears break into islands.
            in_parts, pixels = _pixels_in_large_parts((labels == k).view(np.uint8), BAND_PART_PIXELS)
            drop[k] = in_parts < BAND_PART_SHARE * pixels
    if not drop.any():
        return seeds, labels, palette_keys
    remap = np.append(np.where(drop, -1, np.cumsum(~drop) - 1), -1).astype(np.int32)  # [-1] stays -1
    return remap[seeds], remap[labels], palette_keys[~drop]


#: A lossy source's edge-only colour within the merge threshold of a known colour is a colour of its
#: own if at least this share of its pixels lie in connected parts of at least ``min_area`` pixels
#: (:func:`_banded_colours`).
BANDED_SHARE = 0.5


def _banded_colours(edge_lab: np.ndarray, candidate_lab: np.ndarray, asked: np.ndarray, unexplained: np.ndarray,
                    shape: tuple, threshold: float, min_area: int) -> np.ndarray:
    """Which ``asked`` candidate colours (bool per candidate) are a lossy source's real colours, not its codec's.

    A thin band of a colour near another (a white highlight 1-4 px wide between red and a light
    grey 16.5 delta E from it) has no flat pixels and lies within the lossy merge threshold of the
    grey; so does the ringing beside an edge. They differ in space: the band is one connected part
    along its length, the codec's colours are islands a few pixels long, broken by its blocks and
    its quantisation. A candidate's pixels are the unexplained pixels (indices ``unexplained`` into
    an image of ``shape``; CIELAB ``edge_lab``) nearest it and within ``threshold``; it is a colour
    if :data:`BANDED_SHARE` of them lie in 8-connected parts of at least ``min_area`` pixels. On
    q50 JPEGs and q60 WebPs such bands of white between red and grey keep 82-100 % of their pixels in
    one part; of 16 shared OpenMoji no codec colour has a part of more than 58 pixels, and none more
    than 7 % of its pixels in one.
    """
    d = np.linalg.norm(edge_lab[:, None, :] - candidate_lab[None], axis=2)
    owner = d.argmin(axis=1)
    within = d[np.arange(len(owner)), owner] <= threshold
    result = []
    for c in np.flatnonzero(asked):
        mask = np.zeros(shape[0] * shape[1], np.uint8)
        mask[unexplained[within & (owner == c)]] = 1
        in_parts, pixels = _pixels_in_large_parts(mask.reshape(shape), min_area)
        result.append(pixels > 0 and in_parts >= BANDED_SHARE * pixels)
    return np.array(result, bool)


def _mixes_of_others(candidates: np.ndarray, known: np.ndarray, tolerance: float,
                     together: np.ndarray | None = None) -> np.ndarray:
    """Which edge-only ``candidates`` (bool per candidate) are a mix of another candidate and a colour.

    ``candidates`` (C, 4) and ``known`` (K, 4) are premultiplied RGBA in [0, 1]. A candidate is a
    mix if it lies within ``tolerance`` of the segment from some other candidate to a known colour
    or a third candidate, strictly between the two (a mix of two known colours is no candidate:
    :func:`_label_blends` explained it), and, where ``together`` ((C, C) bool: most of the first's
    pixels lie in the same connected parts as the second's, :func:`_sharing_parts`) is given, its
    pixels lie with that other candidate's. Only a candidate that is the mix of none is the colour of
    a band: its blends with the fills beside it lie on the lines from it to them, and beside it. (Thin
    strokes of many colours apart from each other are each a colour, whatever mixes of each other
    their colours happen to be.)
    """
    n = len(candidates)
    mixed = np.zeros(n, bool)
    if n < 2:
        return mixed
    for i in range(n):
        others = np.delete(np.arange(n), i)
        if together is not None:
            others = others[together[i, others]]
            if not others.size:
                continue
        a = candidates[others][:, None, :]  # one end: another candidate (whose pixels lie with this one's)
        b = np.concatenate([candidates[others], known])[None]  # the other: a known colour or a third candidate
        axis = b - a
        length2 = np.einsum("ijk,ijk->ij", axis, axis)
        t = np.einsum("ijk,ijk->ij", candidates[i] - a, axis) / np.maximum(length2, 1e-12)
        residual = np.linalg.norm(candidates[i] - a - np.clip(t, 0, 1)[..., None] * axis, axis=2)
        mixed[i] = bool(_on_segment(residual, t, np.linalg.norm(candidates[i] - a, axis=2), tolerance).any())
    return mixed


#: Share of an edge-only candidate's pixels that must lie in the connected parts holding another's for the
#: two to count as one band's (:func:`_sharing_parts`).
SHARED_PARTS = 0.5


def _sharing_parts(candidate_of: np.ndarray, pixels: np.ndarray, shape: tuple, n: int) -> np.ndarray:
    """(n, n) bool: whether :data:`SHARED_PARTS` of candidate i's pixels lie in 8-connected parts that hold some of j's.

    ``candidate_of`` is the candidate (-1: none) of each of the flat indices ``pixels`` into an image of
    ``shape``: the pixels of exactly the candidate's colour (a colour merged into it may be another
    stroke's blend: a stroke of 179, 159, 87 and one of 131, 248, 119 on red, whose blends pass through
    the first). The parts are those of all of ``pixels`` together: a band with its blends is one.
    """
    mask = np.zeros(shape[0] * shape[1], np.uint8)
    mask[pixels] = 1
    mine = candidate_of >= 0
    count, parts = cv2.connectedComponents(mask.reshape(shape), connectivity=8)
    part = parts.ravel()[pixels[mine]].astype(np.int64)
    presence = np.bincount(candidate_of[mine].astype(np.int64) * count + part, minlength=n * count).reshape(n, count)
    shared = presence @ (presence > 0).T.astype(np.int64)  # [i, j]: i's pixels in parts that hold some of j's
    return shared >= SHARED_PARTS * np.maximum(presence.sum(axis=1), 1)[:, None]


#: A colour is a mix of two others (:func:`_on_segment`) only if its distance from their segment is at most
#: this share of its distance from the end it is measured from: a colour near that end is near it, whatever
#: the other end (a dark grey band's pixels of (36, 39, 40) beside its most frequent (33, 33, 33) lie within
#: the unmixing tolerance of the segment from them to transparent black).
MIX_OFFSET_SHARE = 0.25


def _on_segment(residual: np.ndarray, t: np.ndarray, travelled: np.ndarray, tolerance: float) -> np.ndarray:
    """Whether a colour lies strictly between the two ends of a segment: its ``residual`` distance from it within
    ``tolerance`` and :data:`MIX_OFFSET_SHARE` of its distance ``travelled`` from the first end, at ``t`` in (0, 1)."""
    return (residual <= np.minimum(tolerance, MIX_OFFSET_SHARE * travelled)) & (t > 0) & (t < 1)


def _purest_members(keys: np.ndarray, counts: np.ndarray, group: np.ndarray, reps: np.ndarray, asked: np.ndarray,
                    known: np.ndarray, min_area: int, tolerance: float) -> np.ndarray:
    """The ``asked`` edge-only candidates' colours, each its group's purest member: ``keys[reps]`` with those replaced.

    ``keys`` and ``counts`` are the edge-only colours by frequency, ``group`` the candidate (index into
    ``reps``) each joined (:func:`_merge_colours`), ``known`` the palette, premultiplied. A member of
    at least ``min_area`` pixels of which the candidate is a mix with a known colour (within
    ``tolerance`` of the segment from the member to it, strictly between) is purer: the band's colour
    that the candidate's pixels blend with the fill beside it. The farthest such member is taken.
    """
    candidates = keys[reps].copy()
    for j in np.flatnonzero(asked):
        members = np.flatnonzero((group == j) & (counts >= min_area))
        members = members[members != reps[j]]
        if not members.size:
            continue
        c = premultiplied(_palette_rgba(keys[reps[j] : reps[j] + 1]))[0]
        m = premultiplied(_palette_rgba(keys[members]))  # (M, 4)
        axis = known[None] - m[:, None, :]  # (M, K, 4): from the member to each known colour
        length2 = np.einsum("ijk,ijk->ij", axis, axis)
        t = np.einsum("ijk,ijk->ij", c - m[:, None, :], axis) / np.maximum(length2, 1e-12)
        residual = np.linalg.norm(c - m[:, None, :] - np.clip(t, 0, 1)[..., None] * axis, axis=2)
        purer = _on_segment(residual, t, np.linalg.norm(c - m, axis=1)[:, None], tolerance).any(axis=1)
        if purer.any():
            far = np.linalg.norm(m[purer] - c, axis=1)
            candidates[j] = keys[members[purer][np.argmax(far)]]
    return candidates


def _pixels_in_large_parts(mask: np.ndarray, min_pixels: int) -> tuple[int, int]:
    """(pixels in 8-connected parts of at least ``min_pixels``, all pixels) of a 0/1 uint8 ``mask``."""
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    area = stats[1:, cv2.CC_STAT_AREA]
    return int(area[area >= min_pixels].sum()), int(area.sum())


#: A thin lossy colour that :func:`_drop_codec_colours` would take for the codec's stays if this share of
#: the pixels it labels lie in 8-connected parts of at least :data:`BAND_PART_PIXELS`.
BAND_PART_SHARE = 0.9
BAND_PART_PIXELS = 256


def _inscribed_radius(mask: np.ndarray) -> float:
    """The largest distance (pixels, L2) of a pixel of the uint8 ``mask`` from its outside (the image's border counts as outside)."""
    return float(cv2.distanceTransform(cv2.copyMakeBorder(mask, 1, 1, 1, 1, cv2.BORDER_CONSTANT, 0), cv2.DIST_L2, 5).max())


#: A connected part of a lossy palette entry's flat pixels is a colour of its own if its median
#: lies farther than this (delta E) from the entry's colour (:func:`_split_regions`).
SPLIT_DISTANCE = MERGE_THRESHOLD


def _split_regions(keyed: np.ndarray, seeds: np.ndarray, palette_keys: np.ndarray, min_area: int, max_colours: int):
    """A lossy source's seeds and palette keys with the regions a colour absorbed given back their own colour.

    Noise scatters a small region's colour over many values, none of them frequent enough
    to be a peak of the histogram, so within the merge threshold it joins a larger colour
    (the blue, 620 pixels at 512, of OpenMoji 1F371 joined the light blue 17 delta E from it).
    Its pixels are still one connected part: each part of an entry's flat pixels of at least
    ``min_area`` pixels whose median is more than :data:`SPLIT_DISTANCE` from the entry's
    colour becomes an entry of that colour (parts of nearly the same median share one). The
    entry's largest part stays its own: noise moves a median by a level or two.
    """
    lab_keys = _to_lab(palette_keys)
    new_keys: list[int] = []
    new_lab: list[np.ndarray] = []
    seeds = seeds.copy()
    for k in range(len(palette_keys)):
        if palette_keys[k] < 0:
            continue
        count, parts, stats, _ = cv2.connectedComponentsWithStats((seeds == k).view(np.uint8), connectivity=8)
        area = stats[:, cv2.CC_STAT_AREA]
        big = np.flatnonzero(area[1:] >= min_area) + 1
        if len(big) < 2:
            continue
        for part in big[big != np.argmax(area[1:]) + 1]:  # the largest part is the entry's colour
            x, y, w, h = stats[part, :4]
            mine = np.zeros(seeds.shape, bool)
            mine[y : y + h, x : x + w] = parts[y : y + h, x : x + w] == part
            r, g, b, a = np.median(keyed[y : y + h, x : x + w][mine[y : y + h, x : x + w]], axis=0).round().astype(np.int64)
            colour = int(a << 24 | r << 16 | g << 8 | b)
            lab = _to_lab(np.array([colour]))[0]
            if np.linalg.norm(lab - lab_keys[k]) <= SPLIT_DISTANCE:
                continue
            if new_lab:
                d = np.linalg.norm(np.array(new_lab) - lab, axis=1)
                if d.min() <= SPLIT_DISTANCE:
                    seeds[mine] = len(palette_keys) + int(d.argmin())
                    continue
            if len(palette_keys) + len(new_keys) >= max_colours:
                break
            seeds[mine] = len(palette_keys) + len(new_keys)
            new_keys.append(colour)
            new_lab.append(lab)
    if new_keys:
        palette_keys = np.concatenate([palette_keys, np.array(new_keys, np.int64)])
    return seeds, palette_keys


def _median_colours(keyed: np.ndarray, seeds: np.ndarray, palette_keys: np.ndarray) -> np.ndarray:
    """Palette keys of a lossy source: each opaque or semi-transparent entry the per-channel median of its flat pixels.

    A codec's noise makes no single value of a flat region its colour (the most frequent one
    is off by a few levels, more in a small region whose flat pixels all lie near edges); the
    median of the region's pixels is the colour it wobbles around.
    """
    keys = palette_keys.copy()
    found = seeds >= 0
    entry, pixels = seeds[found].astype(np.int64), keyed[found]
    n = np.bincount(entry, minlength=len(keys))
    lower, upper = (n + 1) // 2, n // 2 + 1  # the ranks (from 1) of the middle pixel(s)
    median = np.zeros((len(keys), 4))
    for c in range(4):  # per channel, from the histogram of each entry's values
        cumulative = np.bincount(entry * 256 + pixels[:, c], minlength=256 * len(keys)).reshape(-1, 256).cumsum(axis=1)
        median[:, c] = 0.5 * (np.argmax(cumulative >= lower[:, None], axis=1) + np.argmax(cumulative >= upper[:, None], axis=1))
    r, g, b, a = np.round(median).astype(np.int64).T
    take = (keys >= 0) & (n > 0)
    keys[take] = (a << 24 | r << 16 | g << 8 | b)[take]
    return keys


def _merge_near_colours(keyed: np.ndarray, seeds: np.ndarray, labels: np.ndarray, palette_keys: np.ndarray,
                        threshold: float | None = None):
    """A lossy source's entries whose median colours lie within :data:`MERGE_THRESHOLD` of a more frequent one's, merged.

    Noise can give one flat colour two peaks of the histogram more than :data:`PEAK_DISTANCE`
    apart (OpenMoji 1F528's brown, 165, 121, 57, came out as 160, 122, 62 and 168, 120, 53); their
    medians then lie closer than clean art's merge threshold, which would have made them one.
    Entries within ``threshold`` (the lossy merge threshold) whose flat pixels are *interleaved*
    merge too: a codec's noise can split one flat colour into two values along its blocks'
    patterns (the narrow green cactus of 1F3DC, 92, 158, 49, in a q50 JPEG: stripes of 97, 155, 55
    and 87, 161, 43, medians 9.3 delta E apart, whose flat pixels touch each other 1.3 times per
    pixel of the smaller). Two real colours' flat pixels meet only along the boundary between
    them (if at all: a step of more than the flat tolerance leaves no flat pixel on it), far
    fewer times than the smaller has pixels (:data:`INTERLEAVED`).
    Returns ``(seeds, labels, palette_keys)``, the merged entries' colour the median of all their
    flat pixels.
    """
    if len(palette_keys) < 2:
        return seeds, labels, palette_keys
    lab = _to_lab(palette_keys)
    counts = np.bincount(labels[labels >= 0], minlength=len(palette_keys))
    interleaved = _interleaved(seeds, len(palette_keys)) if threshold is not None else None
    target = np.arange(len(palette_keys))
    for k in np.lexsort((np.arange(len(palette_keys)), -counts)):  # most frequent first
        if target[k] != k or palette_keys[k] < 0:
            continue
        distance = np.linalg.norm(lab - lab[k], axis=1)
        near = distance <= MERGE_THRESHOLD
        if interleaved is not None:
            near |= (distance <= threshold) & interleaved[k]
        near &= target == np.arange(len(target))
        near &= (counts < counts[k]) | ((counts == counts[k]) & (np.arange(len(target)) > k))
        target[near & (palette_keys >= 0)] = k
    if (target == np.arange(len(target))).all():
        return seeds, labels, palette_keys
    kept = np.flatnonzero(target == np.arange(len(target)))
    index = np.full(len(target), -1, np.int32)
    index[kept] = np.arange(len(kept))
    remap = np.append(index[target], -1).astype(np.int32)  # [-1] stays -1
    seeds, labels = remap[seeds], remap[labels]
    return seeds, labels, _median_colours(keyed, seeds, palette_keys[kept])


#: Two lossy palette entries are one colour split by noise if their flat pixels touch (8-neighbours)
#: at least this many times per flat pixel of the smaller (:func:`_merge_near_colours`). A region's
#: flat pixels touch another colour's only along their common boundary: a band 3 px wide between
#: two others, all of it flat, touches 2 per pixel, a 16 px one 0.19, a 1F3DC cactus split along a
#: q50 JPEG's blocks 1.3; of the 48 shared OpenMoji as q50 JPEGs and q60 WebPs no other pair of
#: entries within 20 delta E touches more than 0.06.
INTERLEAVED = 0.5


def _interleaved(seeds: np.ndarray, n: int) -> np.ndarray:
    """(n, n) bool: whether the flat pixels (``seeds`` >= 0) of entries i and j touch :data:`INTERLEAVED` times per pixel of the smaller."""
    h, w = seeds.shape
    touching = np.zeros(n * n, np.int64)
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):  # each 8-neighbour pair once
        a = seeds[: h - dy, max(-dx, 0) : w - max(dx, 0)]
        b = seeds[dy:, max(dx, 0) : w + min(dx, 0)]
        pair = (a >= 0) & (b >= 0) & (a != b)
        touching += np.bincount(a[pair].astype(np.int64) * n + b[pair], minlength=n * n)
    touching = touching.reshape(n, n)
    touching += touching.T
    size = np.bincount(seeds[seeds >= 0], minlength=n)
    smaller = np.minimum(size[:, None], size[None, :])
    return touching >= INTERLEAVED * np.maximum(smaller, 1)


def _shape_parts(labels: np.ndarray, palette: np.ndarray, tolerance: float, keep: np.ndarray | None = None) -> np.ndarray:
    """``labels`` with -1 on the 8-connected parts of one colour that a codec's ringing made rather than the art.

    Such a part is thin (no pixel more than :data:`RINGING_RADIUS` from its edge) and of a
    colour that continues the line between the two colours around it (within ``tolerance``,
    premultiplied, up to half the step beyond either: the overshoot beside a black stroke's
    edge on a grey fill is white, a blend between them is a mix). A thin shape of the art
    differs from what surrounds it. (Parts without any flat pixel are kept: at small sizes
    whole letters of a JPEG have none.) The entries ``keep`` marks (bool per entry: colours
    :func:`_banded_colours` found in one band, such as a white highlight between red and grey, which
    continues the line from red to grey) keep all their parts.
    """
    known = labels.copy()
    h, w = labels.shape
    pm = premultiplied(palette)
    ring = np.ones((5, 5), np.uint8)
    for colour in np.unique(labels):
        if colour < 0 or (keep is not None and keep[colour]):
            continue
        mask = (labels == colour).view(np.uint8)
        count, parts, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if count <= 2:
            continue
        inside = cv2.distanceTransform(cv2.copyMakeBorder(mask, 1, 1, 1, 1, cv2.BORDER_CONSTANT, 0), cv2.DIST_L2, 3)
        thick = np.zeros(count, bool)
        thick[parts[inside[1:-1, 1:-1] > RINGING_RADIUS]] = True
        drop = np.zeros(count, bool)
        for part in np.flatnonzero(~thick):
            if part == 0:  # the other colours
                continue
            x, y, bw, bh = stats[part, :4]
            y0, y1, x0, x1 = max(y - 2, 0), min(y + bh + 2, h), max(x - 2, 0), min(x + bw + 2, w)
            mine = (parts[y0:y1, x0:x1] == part).view(np.uint8)
            around = labels[y0:y1, x0:x1][(cv2.dilate(mine, ring) > mine) & (labels[y0:y1, x0:x1] >= 0)]
            tally = np.bincount(around, minlength=len(palette))
            neighbours = tally.argsort()[::-1][:2]
            if tally[neighbours[-1]] == 0 or (neighbours == colour).any():  # not between two other colours
                continue
            a, b = pm[neighbours[0]], pm[neighbours[1]]
            axis = b - a
            t = float(np.dot(pm[colour] - a, axis) / max(float(np.dot(axis, axis)), 1e-12))
            drop[part] = -0.5 <= t <= 1.5 and np.linalg.norm(pm[colour] - a - t * axis) <= tolerance
        drop[0] = False  # the other colours
        known[drop[parts]] = -1
    return known


#: A lossy source's edge pixel keeps its own unmixed coverage where the distance a sharp edge would
#: give it lies within this many pixels of the smoothed estimate (:func:`_lossy_edges`)...
SHARP_AGREEMENT = 0.1
#: ... and its unmixing residual (premultiplied YCbCr) is at most this: a clean two-colour mix.
SHARP_RESIDUAL = 0.02
#: Or, where its two colours' luma differ by at least this (premultiplied, 0-1), its luma's coverage
#: alone, read as a sharp edge's, lies within :data:`SHARP_AGREEMENT` of the smoothed estimate: 4:2:0
#: chroma smears an edge over two pixels where the codec keeps its luma sharp, so a saturated
#: colour's edge against black is no clean mix (1 disables it).
LUMA_STEP = 0.25


#: A lossy source's edge pixel between two colours whose luma differ by :data:`LUMA_STEP` or more keeps
#: its luma's coverage as it is where either colour is a thin part there: no pixel of it within 2 px
#: lies deeper than this (pixels) inside it in the pixels' own labels (a line up to 2 px wide, a
#: wedge's tip). The smoothing and the logit model an edge with one side: a thin part's two edges lie
#: within the smoothing's reach, its coverage fades below one half and the part is lost. (1.5, parts
#: up to 3-4 px, gained 0.2 dB more on the shared OpenMoji but drew q50 JPEG rings 2.6 px wide 1.9x
#: as far off the clean raster as without the rule; at 1.0 they are within 2 %. 0 disables it.)
THIN_DEPTH = 1.0


#: A lossy source's edge distances are averaged along the edge (:func:`_along_edge`) over the pixels
#: within this many pixels (0 disables it)...
ALONG_EDGE_REACH = 4
#: ... weighted by a Gaussian of this sigma (pixels) in their distance from the pixel...
ALONG_EDGE_SIGMA = 2.0
#: ... whose edge normals agree with the pixel's to this cosine (a corner's other side, a thin
#: stroke's far edge do not count; 0.95 cost q90 JPEGs near corners)...
ALONG_EDGE_COSINE = 0.98
#: ... and whose centres lie within this many pixels of the edge (farther, the clipped logit says
#: little about where the edge is).
ALONG_EDGE_LIMIT = 0.7


def _along_edge(inside: np.ndarray, ux: np.ndarray, uy: np.ndarray, ay: np.ndarray, ax: np.ndarray,
                other: np.ndarray, shape: tuple, fixed: np.ndarray | None = None) -> np.ndarray:
    """Distances ``inside`` of a lossy source's edge pixels to their edge, each the weighted mean of its neighbours' predictions.

    A codec quantises each 8 x 8 block's frequencies on its own, so an edge pixel's coverage is
    off by a few hundredths from pixel to pixel (a q50 JPEG of a black chevron on white: 0.05
    RMS against the clean raster, which the sharp-edge step keeps), while the edge itself is
    smooth. A neighbour q (within :data:`ALONG_EDGE_REACH`, the same other colour, normals
    within :data:`ALONG_EDGE_COSINE`, its centre within :data:`ALONG_EDGE_LIMIT` of the edge)
    predicts the pixel's distance as ``inside_q + (n_p + n_q) / 2 . (p - q)``: exact on a straight
    edge and, with the mean of the two normals, on a circle to second order. ``ay``, ``ax``
    are the pixels' rows and columns in a box of ``shape``, ``(ux, uy)`` their unit normals
    (towards the inside). Pixels farther than :data:`ALONG_EDGE_LIMIT`, and those ``fixed``
    (bool, thin parts' pixels: :data:`THIN_DEPTH`), keep their own and predict no other's.
    """
    h, w = shape
    valid = np.abs(inside) < ALONG_EDGE_LIMIT
    if fixed is not None:
        valid &= ~fixed
    distance = np.zeros(shape, np.float32)
    nx = np.zeros(shape, np.float32)
    ny = np.zeros(shape, np.float32)
    partner = np.full(shape, -2, np.int64)  # -2: no neighbour to take
    distance[ay, ax], nx[ay, ax], ny[ay, ax] = inside, ux, uy
    partner[ay[valid], ax[valid]] = other[valid]
    # Only the pixels near the edge move (the others keep their own): their rows of everything.
    index = np.flatnonzero(valid)
    ay, ax, ux, uy, other = ay[index], ax[index], ux[index], uy[index], other[index]
    total = np.zeros(index.size, np.float32)
    weight = np.zeros(index.size, np.float32)
    reach = ALONG_EDGE_REACH
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            if dy * dy + dx * dx > reach * reach:
                continue
            g = np.float32(np.exp(-(dy * dy + dx * dx) / (2 * ALONG_EDGE_SIGMA ** 2)))
            qy, qx = ay + dy, ax + dx
            there = (qy >= 0) & (qy < h) & (qx >= 0) & (qx < w)
            qy, qx = np.clip(qy, 0, h - 1), np.clip(qx, 0, w - 1)
            qnx, qny = nx[qy, qx], ny[qy, qx]
            there &= (partner[qy, qx] == other) & (qnx * ux + qny * uy >= ALONG_EDGE_COSINE)
            predicted = distance[qy, qx] - (0.5 * (ux + qnx) * dx + 0.5 * (uy + qny) * dy)
            total += np.where(there, g * predicted, 0)
            weight += np.where(there, g, 0)
    smoothed = inside.astype(np.float32, copy=True)
    smoothed[index] = np.where(weight > 0, total / np.maximum(weight, 1e-12), inside[index])
    return smoothed


#: A lossy palette entry with fewer than this many pixels at least :data:`LOSSY_REACH` inside its
#: labels has no flat pixels the codec's blur left alone: its colour is fitted (:func:`_fitted_colours`).
SHALLOW_PIXELS = 256
#: The codec's blur in the fit's model (Gaussian sigma, pixels): luma (and alpha), chroma (4:2:0
#: subsamples it and quantises it harder).
FIT_BLUR = (0.5, 1.5)


def _fitted_colours(observed: np.ndarray, labels: np.ndarray, palette_keys: np.ndarray) -> np.ndarray:
    """A lossy source's palette keys with each shallow entry's colour fitted to the source through a blur model.

    A small or thin shape (OpenMoji 1F409's red, 300 pixels between black strokes) has flat
    pixels only near its edges, where a codec's blur mixes in its neighbours' colour (its q50
    JPEG's median: (193, 100, 87) for (234, 90, 71), its chroma smeared into the black). The
    source is modelled as each label's mask blurred (:data:`FIT_BLUR`, in YCbCr) times its
    colour; the colours of the entries with fewer than :data:`SHALLOW_PIXELS` deep pixels are
    the least-squares solution over the box around them (the others' too, but those keep
    their medians), except channels whose median is at 0-2 or 253-255 (a codec clips its
    ringing there, which biases any mean). Premultiplied ``observed`` (H*W, 4) in [0, 1].
    """
    h, w = labels.shape
    keys = palette_keys.copy()
    cells = labels
    if labels.min() < 0:
        cells = labels.copy()
        unknown, nearest = _nearest_seeds(labels)
        cells.ravel()[unknown] = nearest
    counts = np.bincount(cells.ravel(), minlength=len(keys))
    shallow = []
    for k in np.flatnonzero((keys >= 0) & (counts > 0)):
        deep = _inscribed_depths((cells == k).view(np.uint8)) >= LOSSY_REACH
        if np.count_nonzero(deep) < SHALLOW_PIXELS:
            shallow.append(k)
    if not shallow:
        return keys
    margin = int(np.ceil(4 * max(FIT_BLUR))) + LOSSY_REACH
    ys, xs = np.nonzero(np.isin(cells, shallow))
    y0, y1 = max(int(ys.min()) - margin, 0), min(int(ys.max()) + margin + 1, h)
    x0, x1 = max(int(xs.min()) - margin, 0), min(int(xs.max()) + margin + 1, w)
    box = cells[y0:y1, x0:x1]
    present = np.flatnonzero((np.bincount(box.ravel(), minlength=len(keys)) > 0) & (keys >= 0))
    seen = observed.reshape(h, w, 4)[y0:y1, x0:x1].reshape(-1, 4).astype(np.float32) @ _YCBCR.T
    colours = premultiplied(_palette_rgba(keys)).astype(np.float32) @ _YCBCR.T
    for channels, sigma in (((0, 3), FIT_BLUR[0]), ((1, 2), FIT_BLUR[1])):
        masks = np.stack([cv2.GaussianBlur((box == k).astype(np.float32), (0, 0), sigma).ravel() for k in present])
        solution = np.linalg.lstsq((masks @ masks.T).astype(np.float64), (masks @ seen[:, channels]).astype(np.float64),
                                   rcond=None)[0]
        colours[np.ix_(present, channels)] = solution
    fitted = np.clip(colours @ np.linalg.inv(_YCBCR).T, 0.0, 1.0)
    alpha = fitted[:, 3:4]
    straight = np.where(alpha > 0, fitted[:, :3] / np.maximum(alpha, 1e-6), 0.0)
    fitted = np.round(np.clip(np.concatenate([straight, alpha], axis=1), 0, 1) * 255).astype(np.int64)
    median = _palette_rgba(keys).astype(np.int64)
    for k in shallow:
        r, g, b, a = np.where((median[k] <= 2) | (median[k] >= 253), median[k], fitted[k])
        keys[k] = int(a) << 24 | int(r) << 16 | int(g) << 8 | int(b)
    return keys


def _inscribed_depths(mask: np.ndarray) -> np.ndarray:
    """Each pixel's distance (pixels, L2) from the outside of the uint8 ``mask`` (the image's border counts as outside)."""
    return cv2.distanceTransform(cv2.copyMakeBorder(mask, 1, 1, 1, 1, cv2.BORDER_CONSTANT, 0), cv2.DIST_L2, 5)[1:-1, 1:-1]


def _thin_edge_pixels(cells: np.ndarray, band: np.ndarray, own: np.ndarray, other: np.ndarray,
                      cover: np.ndarray) -> np.ndarray:
    """Which of a lossy source's ``band`` pixels (flat indices) lie on the edge of a thin part of ``own`` or ``other``.

    The pixels' own labels (``own`` where ``cover``, its unmixed coverage, is at least one half,
    ``other`` else; ``cells`` beyond the band): a pixel on a boundary of them (a 3 x 3 neighbour
    labelled otherwise) between two colours, either of which lies at most :data:`THIN_DEPTH`
    inside its part everywhere within 2 px of the pixel (a line up to 2 px wide, a tip).
    """
    labels = cells.astype(np.int32)
    labels.ravel()[band] = np.where(cover >= 0.5, own, other)
    thin = np.zeros(len(band), bool)
    window = np.ones((5, 5), np.uint8)
    for colour in np.unique(np.concatenate([own[other != own], other[other != own]])):
        deepest = cv2.dilate(_inscribed_depths((labels == colour).view(np.uint8)), window).ravel()[band]
        thin |= ((own == colour) | (other == colour)) & (deepest > 0) & (deepest <= THIN_DEPTH)
    edge16 = labels.astype(np.uint16)
    k3 = np.ones((3, 3), np.uint8)
    return thin & (other != own) & (cv2.dilate(edge16, k3) != cv2.erode(edge16, k3)).ravel()[band]


def _alpha_is_exact(spread: np.ndarray) -> bool:
    """Whether a source's alpha channel is free of a codec's noise (a lossy WebP's alpha is lossless by default).

    ``spread`` as for :func:`compression_noise`, whose share of wobbling quiet pixels, taken on
    the alpha channel alone, is at most :data:`NOISE_LEVEL`. (An opaque source has no wobble:
    it has no edges against transparency either.)
    """
    alone = np.zeros_like(spread)
    alone[..., 3] = spread[..., 3]
    return compression_noise(alone) <= NOISE_LEVEL


def _lossy_edges(known: np.ndarray, observed: np.ndarray, palette: np.ndarray, *, exact_alpha: bool = False):
    """Labels and edge colours of a lossy source, from its flat pixels' colours and the edges' position.

    A codec blurs each edge over 2-4 pixels (chroma more, subsampled), rings beside it and
    shifts flat colours by a few levels. Pixel by pixel, an edge pixel's coverage is then
    wrong (a blurred ramp is read as several partly covered pixels, ringing as a third
    colour), and the sub-pixel edge, which reads the coverage of each edge pixel as a sharp
    edge's, moves. So, for pixels within :data:`LOSSY_REACH` of a boundary between the flat pixels'
    nearest-colour cells:

    1. each is unmixed as ``a A + (1 - a) B``: A its cell's colour, B the one of the colours
       of the cells within that reach whose line explains it best (only colours that are
       there: ringing is never a third colour), in YCbCr with chroma weighted
       :data:`LOSSY_CHROMA_WEIGHT`;
    2. each colour's edge is where its coverage, smoothed by :data:`LOSSY_SMOOTHING` (symmetric, so a
       straight edge stays where it is), crosses one half: the edge a low-pass filter keeps
       in place. A pixel's distance to it is the logit of the smoothed coverage over the
       logit's gradient (a blurred edge's coverage is a sigmoid across it, its logit linear,
       whatever the blur); its coverage is then that of a sharp edge there (the box filter
       of the pixel), as clean antialiasing has it, and its label the side it is more than
       half of. Where the pixel's own coverage, read as a sharp edge's, agrees with that
       (:data:`SHARP_AGREEMENT`), the pixel keeps it: its own unmixed coverage if it is a clean
       mix, else its luma's (:data:`LUMA_STEP`: 4:2:0 chroma smears what luma keeps sharp).

    Every other pixel is its cell's colour, exactly. With ``exact_alpha`` (a lossy WebP keeps
    alpha losslessly), a pixel between two colours whose alphas differ by 0.5 or more takes its
    alpha's coverage as it is (the edge against transparency is then as exact as a PNG's, where
    the colours smear). Returns the labels and the premultiplied colours (``observed``'s layout)
    the sub-pixel distances then read.
    """
    chroma_weight, reach, smoothing = LOSSY_CHROMA_WEIGHT, LOSSY_REACH, LOSSY_SMOOTHING
    h, w = known.shape
    cells = known
    if known.min() < 0:
        cells = known.copy()
        unknown, nearest = _nearest_seeds(known)
        cells.ravel()[unknown] = nearest
    straight = premultiplied(palette)
    translucent = bool((palette[:, 3] < 255).any())  # edges against transparency (exact_alpha means something)
    weights = np.diag(np.array([1.0, chroma_weight, chroma_weight, 1.0], np.float32)) @ _YCBCR
    colours = straight @ weights.T
    cleaned = np.take(straight, cells.ravel(), axis=0)
    k = np.ones((2 * reach + 1, 2 * reach + 1), np.uint8)
    cells16 = cells.astype(np.uint16)
    band = np.flatnonzero(cv2.dilate(cells16, k) != cv2.erode(cells16, k))
    if not band.size:
        return cells.astype(np.int32), cleaned
    own = cells.ravel()[band]
    seen = cv2.transform(np.take(observed, band, axis=0)[:, None, :], weights)[:, 0, :]
    a_colour = np.take(colours, own, axis=0)
    best = np.full(len(band), np.inf, np.float32)
    cover = np.ones(len(band), np.float32)
    other = own.copy()
    for colour in np.unique(own):  # the pixels that have this colour within reach, and are not of it
        there = np.flatnonzero((cv2.dilate((cells == colour).view(np.uint8), k).ravel()[band] != 0) & (own != colour))
        if not there.size:
            continue
        axis = a_colour[there] - colours[colour]
        offset = seen[there] - colours[colour]
        a = np.clip(np.einsum("ij,ij->i", offset, axis) / np.maximum(np.einsum("ij,ij->i", axis, axis), 1e-12), 0, 1)
        residual = np.einsum("ij,ij->i", d := offset - a[:, None] * axis, d)
        better = residual < best[there]
        there = there[better]
        best[there], cover[there], other[there] = residual[better], a[better], colour
    # Against transparency an exact alpha is the coverage, whatever the colours do (chroma smear,
    # ringing, a fill and a stroke antialiased one over the other at the same edge): taken as it is.
    by_alpha = np.zeros(len(band), bool)
    if exact_alpha:
        opacity = straight[own, 3] - straight[other, 3]
        by_alpha = (other != own) & (np.abs(opacity) >= 0.5)
        alpha_cover = np.clip((np.take(observed, band, axis=0)[:, 3] - straight[other, 3])
                              / np.where(by_alpha, opacity, 1.0), 0.0, 1.0)
        cover = np.where(by_alpha, alpha_cover, cover).astype(np.float32)
    # Luma alone, own's share: a codec keeps a luma edge sharp where it smears chroma (4:2:0).
    step_y = np.take(colours[:, 0], own) - np.take(colours[:, 0], other)
    luma_valid = np.abs(step_y) >= LUMA_STEP
    luma_cover = np.clip((seen[:, 0] - np.take(colours[:, 0], other)) / np.where(luma_valid, step_y, 1.0), 0.0, 1.0)
    # Where it is large, luma's is the coverage: 4:2:0 chroma is a quarter of the resolution and
    # smeared over two pixels or more, and with chroma weighed as much as luma a pixel of lime
    # beside dark blue read as 0.0 covered where it is 0.9 (a q50 JPEG: RMS of the edge coverage
    # against the PNG's 0.09 -> 0.04 together with the three-colour rule in _label_blends).
    cover = np.where(luma_valid & ~by_alpha, luma_cover, cover).astype(np.float32)
    thin = _thin_edge_pixels(cells, band, own, other, cover) & luma_valid if THIN_DEPTH else np.zeros(len(band), bool)
    # Each colour's coverage field, smoothed; the edge where it crosses one half.
    sharp = cover.copy()
    by, bx = np.divmod(band, w)
    margin = int(np.ceil(4 * smoothing)) + 3  # more than the smoothing and the gradient at a pixel read
    for colour in np.unique(own[other != own]):
        mine = own == colour
        involved = mine | (other == colour)
        # On the box around the pixels it is involved in (beyond them its coverage is 0 or 1).
        y0, y1 = max(int(by[involved].min()) - margin, 0), min(int(by[involved].max()) + margin + 1, h)
        x0, x1 = max(int(bx[involved].min()) - margin, 0), min(int(bx[involved].max()) + margin + 1, w)
        coverage = (cells[y0:y1, x0:x1] == colour).astype(np.float32)
        coverage[by[involved] - y0, bx[involved] - x0] = np.where(mine, cover, 1 - cover)[involved]
        ay, ax = by[mine] - y0, bx[mine] - x0
        raw = coverage[ay, ax]
        if smoothing:
            coverage = cv2.GaussianBlur(coverage, (0, 0), smoothing)
        # A blurred straight edge's coverage is a sigmoid across it; its logit is linear in the
        # distance, whatever the blur, so the distance is the logit over its gradient. (The
        # coverage's own gradient, flattest away from the crossing, read a pixel a quarter
        # inside as one a tenth inside: every edge drawn towards the pixel grid.)
        clipped = np.clip(coverage, LOGIT_CLIP, 1 - LOGIT_CLIP)
        logit = cv2.log(clipped / (1 - clipped))
        sx = cv2.Sobel(logit, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
        sy = cv2.Sobel(logit, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
        gx, gy, f = sx[ay, ax], sy[ay, ax], logit[ay, ax]
        slope = np.hypot(gx, gy)
        inside = f / np.maximum(slope, 1e-3)  # > 0: the centre is inside
        steep = slope > 1e-6
        ux = np.where(steep, gx / np.where(steep, slope, 1), 1.0)
        uy = np.where(steep, gy / np.where(steep, slope, 1), 0.0)
        # Where the pixel's own coverage, read as a sharp edge's, says nearly the same and the pixel
        # is a clean mix, the edge is sharp there (a codec keeps most of a high-contrast luma edge):
        # its own coverage is exact, while the smoothed logit draws such an edge up to 0.025 px
        # towards the pixel grid, which the 8-bit outline field turns into a step of R / 255 in
        # f / w (0.14 px on a line 14 px wide) along a whole straight edge. A pixel that is a clean
        # mix in luma only (chroma smeared: LUMA_STEP) keeps its luma's coverage on the same terms.
        if SHARP_AGREEMENT:
            at_pixel = -_edge_offset(ux, uy, raw)
            agree = (np.abs(at_pixel - inside) < SHARP_AGREEMENT) & (best[mine] <= SHARP_RESIDUAL ** 2)
            if LUMA_STEP < 1:  # a clean mix in luma only: the pixel's luma is exact where its chroma smears
                at_luma = -_edge_offset(ux, uy, luma_cover[mine])
                by_luma = ~agree & luma_valid[mine] & (np.abs(at_luma - inside) < SHARP_AGREEMENT)
                inside = np.where(by_luma, at_luma, inside)
            inside = np.where(agree, at_pixel, inside)
        # A thin part's edge pixel: its luma's coverage as it is (OpenMoji 1F496's wedge tips, 1-2 px
        # wide, faded under the smoothing and came out 2-3 px short).
        thin_here = thin[mine]
        if thin_here.any():
            inside = np.where(thin_here, -_edge_offset(ux, uy, luma_cover[mine]), inside)
        if ALONG_EDGE_REACH:
            fixed = thin_here
            if exact_alpha and translucent:
                # A lossy WebP with its exact alpha: the pixels whose own alpha, or luma read as a
                # sharp edge's, gives their coverage keep it and predict no other's (averaged, OpenMoji
                # 1F3F7's long straight edges on the pixel grid went soft: -1.5 dB over white, -5.1 over
                # black); the rest are averaged as a JPEG's are (they were left as they were).
                fixed = fixed | by_alpha[mine] | (by_luma if SHARP_AGREEMENT and LUMA_STEP < 1 else False)
            inside = _along_edge(inside, ux, uy, ay, ax, other[mine], coverage.shape, fixed=fixed)
        sharp[mine] = _box_coverage(inside, ux, uy)
    sharp = np.where(other == own, 1.0, np.where(by_alpha, cover, sharp)).astype(np.float32)
    cleaned[band] = straight[other] + sharp[:, None] * (straight[own] - straight[other])
    labels = cells.astype(np.int32)
    labels.ravel()[band] = np.where(sharp >= 0.5, own, other)
    # A pixel that changed sides without touching the side it joined is noise: it stays.
    for colour in np.unique(other[sharp < 0.5]):
        count, parts = cv2.connectedComponents((labels == colour).view(np.uint8), connectivity=8)
        anchored = np.zeros(count, bool)
        anchored[parts[cells == colour]] = True
        anchored[0] = True  # the other colours
        stray = np.flatnonzero(~anchored[parts].ravel())
        labels.ravel()[stray] = cells.ravel()[stray]
        cleaned[stray] = straight[cells.ravel()[stray]]
    return labels, cleaned


def _box_coverage(inside: np.ndarray, ux: np.ndarray, uy: np.ndarray) -> np.ndarray:
    """How much of a pixel a straight edge of unit normal (ux, uy) covers, its centre ``inside`` pixels inside.

    The inverse of :func:`mcdf.distance._edge_offset` (Gustavson and Strand 2011, eq. 4):
    linear in the middle, quadratic where the edge clips a corner.
    """
    gx, gy = np.abs(ux), np.abs(uy)
    hi, lo = np.maximum(gx, gy), np.minimum(gx, gy)
    hi = np.where(hi < 1e-6, 1.0, hi)
    corner = 0.5 * (hi + lo)
    twice_area = np.maximum(2 * hi * lo, 1e-12)
    linear = 0.5 + inside / hi
    outside_corner = np.square(np.maximum(corner + inside, 0)) / twice_area
    inside_corner = 1 - np.square(np.maximum(corner - inside, 0)) / twice_area
    half = 0.5 * (hi - lo)
    a = np.where(inside < -half, outside_corner, np.where(inside > half, inside_corner, linear))
    return np.clip(a, 0.0, 1.0)


def _three_colour_fit(observed: np.ndarray, nearest: np.ndarray, palette: np.ndarray, *,
                      tolerance: float = 0.06, max_colours: int = 24, chunk: int = 2048):
    """Fit each pixel as a mix of its nearest flat colour A and two palette colours B, C.

    Solves ``c - A = u (B - A) + v (C - A)`` with u, v >= 0, u + v <= 1, for every pair
    (B, C) of the ``max_colours`` first palette entries (the most frequent), and keeps the
    closest fit. Returns whether it fits within ``tolerance`` and the colour with the
    largest share in it.
    """
    n = min(len(palette), max_colours)
    pairs = np.array([(b, c) for b in range(n) for c in range(b + 1, n)], np.int64).reshape(-1, 2)
    fits = np.zeros(len(observed), bool)
    dominant = nearest.copy()
    if not len(pairs):
        return fits, dominant
    for start in range(0, len(observed), chunk):
        a = palette[nearest[start : start + chunk]]  # (N, 4)
        d = observed[start : start + chunk] - a
        e1 = palette[pairs[:, 0]][None] - a[:, None]  # (N, Q, 4)
        e2 = palette[pairs[:, 1]][None] - a[:, None]
        g11 = np.einsum("nqk,nqk->nq", e1, e1)
        g22 = np.einsum("nqk,nqk->nq", e2, e2)
        g12 = np.einsum("nqk,nqk->nq", e1, e2)
        r1 = np.einsum("nk,nqk->nq", d, e1)
        r2 = np.einsum("nk,nqk->nq", d, e2)
        det = g11 * g22 - g12 * g12
        ok = np.abs(det) > 1e-9
        u = np.where(ok, (r1 * g22 - r2 * g12) / np.where(ok, det, 1), 0.0)
        v = np.where(ok, (r2 * g11 - r1 * g12) / np.where(ok, det, 1), 0.0)
        inside = ok & (u >= -0.02) & (v >= -0.02) & (u + v <= 1.02)
        residual = np.linalg.norm(d[:, None, :] - u[..., None] * e1 - v[..., None] * e2, axis=2)
        residual = np.where(inside, residual, np.inf)
        best = np.argmin(residual, axis=1)
        rows = np.arange(len(d))
        fits[start : start + chunk] = residual[rows, best] <= tolerance
        shares = np.stack([1 - u[rows, best] - v[rows, best], u[rows, best], v[rows, best]], axis=1)
        choices = np.stack([nearest[start : start + chunk], pairs[best, 0], pairs[best, 1]], axis=1)
        dominant[start : start + chunk] = choices[rows, np.argmax(shares, axis=1)]
    return fits, dominant


def _by_frequency(keys: np.ndarray):
    """Distinct colour keys by decreasing count (ties by value), their counts, and each key's rank."""
    # np.unique(return_inverse=True) argsorts every pixel. Flat colour comes in runs along the
    # rows, so only each run's key is sorted (a few thousand of a 512 emoji's 250,000 flat
    # pixels), its distinct keys found, and each run's looked up through a collision-free hash.
    keys = np.ascontiguousarray(keys)
    starts = np.flatnonzero(keys[1:] != keys[:-1]) + 1
    if 4 * starts.size < keys.size:
        starts = np.concatenate(([0], starts))
        run_keys = keys[starts]
        lengths = np.diff(np.append(starts, keys.size))
    else:  # no runs to speak of (noise): every key on its own
        run_keys, lengths = keys, None
    ordered = np.sort(run_keys)
    unique = ordered[np.concatenate(([True], ordered[1:] != ordered[:-1]))]
    lookup = _perfect_hash(unique)
    if lookup is None:
        inverse = np.searchsorted(unique, run_keys)
    else:
        multiplier, table = lookup
        inverse = table[_hash(run_keys, multiplier).astype(np.intp)]  # (np.take and uint32 indices: a slow path)
    counts = np.bincount(inverse, lengths, minlength=len(unique))
    if lengths is not None:
        counts = counts.astype(np.int64)  # sums of run lengths: exact in float64
    order = np.lexsort((unique, -counts))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    ranks = rank[inverse] if lengths is None else np.repeat(rank[inverse], lengths)
    return unique[order], counts[order], ranks


# Odd 32-bit multipliers (Knuth's golden ratio one first) for multiplicative hashing.
_HASH_MULTIPLIERS = (2654435769, 2246822519, 3266489917, 668265263, 374761393, 2870177450 | 1, 1640531527, 4021214137)


def _hash(keys: np.ndarray, multiplier: int) -> np.ndarray:
    """16-bit multiplicative hash of 32-bit keys (the top half of ``keys * multiplier`` mod 2**32)."""
    keys = np.ascontiguousarray(keys)
    bits = keys.view(np.uint32) if keys.dtype.itemsize == 4 else keys.astype(np.uint32)
    return (bits * np.uint32(multiplier)) >> np.uint32(16)


def _perfect_hash(unique: np.ndarray):
    """``(multiplier, table)`` with ``table[_hash(k, multiplier)]`` the index of each key of ``unique``.

    ``unique`` must be distinct 32-bit keys; None when none of the multipliers tried keeps
    them apart (or there are too many keys for that to be likely).
    """
    if len(unique) > 4096:
        return None
    for multiplier in _HASH_MULTIPLIERS:
        slot = _hash(unique, multiplier)
        if len(np.unique(slot)) == len(unique):
            table = np.zeros(1 << 16, np.int64)
            table[slot] = np.arange(len(unique))
            return multiplier, table
    return None


def _nearest_seeds(seeds: np.ndarray):
    """The flat indices of the pixels of ``seeds`` below 0, and the value of ``seeds`` at the nearest pixel at 0 or more of each
    (:func:`mcdf.distance.nearest_value`, looked up for those pixels alone)."""
    assigned = seeds >= 0
    blends = np.flatnonzero(~assigned)
    if not assigned.any() or blends.size == 0:  # no pixel to take a seed from, or none to give one
        return blends, np.full(blends.size, -1, seeds.dtype)
    return blends, nearest_value(assigned, seeds[assigned], of=blends)


def _label_blends(seeds: np.ndarray, observed: np.ndarray, palette: np.ndarray, tolerance: float = UNMIX_TOLERANCE,
                  reach: int | None = None):
    """Give every unlabelled pixel of ``seeds`` a label (see module notes).

    ``reach`` (pixels, for a lossy source): a blend that a colour with flat pixels within this
    distance explains (within ``tolerance``) takes the best such colour, not the best of all
    (a grey's ringing beside black, a mix of black and white as well as the grey itself, stays
    grey). Returns the labels and the flat indices of pixels no blend of two or three palette
    colours explains.
    """
    if (seeds >= 0).all():
        return seeds, np.zeros(0, np.int64)
    blends, nearest = _nearest_seeds(seeds)
    labels = seeds.copy()
    pm = premultiplied(palette)
    present = None
    if reach is not None:
        k = np.ones((2 * reach + 1, 2 * reach + 1), np.uint8)
        present = np.stack([cv2.dilate((seeds == p).view(np.uint8), k).ravel()[blends] for p in range(len(palette))],
                           axis=1).astype(bool)
    labels.ravel()[blends], explained = _unmix(np.take(observed, blends, axis=0), nearest, pm, tolerance=tolerance,
                                               present=present)
    # Three colours meet where a stroke's edge crosses a fill's: such a pixel takes the
    # colour with the largest share, and is no sign of a colour missing from the palette.
    rest, rest_nearest = blends[~explained], nearest[~explained]
    fits, dominant = _three_colour_fit(np.take(observed, rest, axis=0), rest_nearest, pm, tolerance=tolerance)
    take = fits
    if reach is not None:
        # A lossy source: the largest share goes to a colour whose flat pixels lie within
        # THREE_COLOUR_REACH, else the pixel keeps its two-colour label. A 4:2:0 chroma smear
        # between two colours is no mix of them, and a mix of them and some far colour fits it
        # (white, 60 px away, for lime beside dark blue: dashes of white along the edge). A
        # pixel it fits is still explained: it is no sign of a colour missing from the palette.
        k = np.ones((2 * THREE_COLOUR_REACH + 1, 2 * THREE_COLOUR_REACH + 1), np.uint8)
        near = np.zeros(len(rest), bool)
        for colour in np.unique(dominant[fits]):
            mine = fits & (dominant == colour)
            near[mine] = cv2.dilate((seeds == colour).view(np.uint8), k).ravel()[rest[mine]] > 0
        take = fits & near
    labels.ravel()[rest[take]] = dominant[take]
    return labels, rest[~fits]


def _first_minimum(planes: np.ndarray):
    """``(np.argmin(planes, axis=0), planes.min(axis=0))`` of a (P, m) array without NaNs, row by row (no transposed copy)."""
    best = np.zeros(planes.shape[1], np.intp)
    value = planes[0].copy()
    lower = np.empty(planes.shape[1], bool)
    for p in range(1, len(planes)):
        np.less(planes[p], value, out=lower)  # strictly: ties keep the first, as argmin does
        np.copyto(best, p, where=lower)
        np.minimum(value, planes[p], out=value)
    return best, value


def _palette_keys(pixel_keys: np.ndarray) -> np.ndarray:
    """uint32 pixel keys (0: transparent) as int64 palette keys ``a << 24 | r << 16 | g << 8 | b`` (-1: transparent)."""
    keys = pixel_keys.astype(np.int64)
    keys[keys == 0] = -1
    return keys


def _opaque_keys(pixel_keys: np.ndarray, alpha_threshold: int) -> np.ndarray:
    """uint32 pixel keys with alpha snapped: 255 from ``alpha_threshold``, else transparent (0)."""
    opaque = (pixel_keys >> np.uint32(24)) >= alpha_threshold
    return np.where(opaque, pixel_keys | np.uint32(0xFF000000), np.uint32(0)).astype(np.uint32)


def _palette_rgba(keys: np.ndarray) -> np.ndarray:
    """(P, 4) uint8 straight RGBA of int64 palette keys (alpha from the key; -1: (0, 0, 0, 0))."""
    keys = np.asarray(keys, np.int64)
    shifts = np.array([16, 8, 0, 24], np.int64)
    palette = ((keys[:, None] >> shifts) & 255).astype(np.uint8)
    palette[keys < 0] = 0
    return palette


def _unmix(observed: np.ndarray, nearest: np.ndarray, palette: np.ndarray, *, tolerance: float = UNMIX_TOLERANCE,
           chunk: int = 1 << 16, present: np.ndarray | None = None) -> np.ndarray:
    """Label blend pixels: B if the pixel is best explained as a mix of A (its nearest flat colour) and B, over half B.

    ``observed`` and ``palette`` are premultiplied RGBA in [0, 1]; ``tolerance`` is the
    largest distance from the A-B mixing line for B to count. ``present`` (n, P) bool, optional:
    the colours near each pixel, whose best fit is taken where it is within ``tolerance`` or where
    no colour's is (a colour not near a pixel must explain it). Returns the labels and whether
    any blend (or A alone) explains each pixel.

    The pixels are taken by their colour A, so that the P lines from A are one (P, 4) table
    and every step is a (P, m) plane: no (n, P, 4) temporaries. Dot products over the four
    channels are summed pairwise, ``(x0 + x1) + (x2 + x3)``, as ``np.einsum`` sums them, and
    the residual's squares in the channels' order, as ``np.linalg.norm`` does (the labels and
    fits are those of the (n, P, 4) formulation bit for bit: ``test_unmix_is_the_first_one``).
    """
    out = nearest.copy()
    explained = np.zeros(len(observed), bool)
    if not len(observed):
        return out, explained
    n_colours = len(palette)
    if n_colours > 16:
        order = np.argsort(nearest, kind="stable")
        bounds = np.concatenate(([0], np.cumsum(np.bincount(nearest, minlength=n_colours))))
        groups = {colour: order[bounds[colour] : bounds[colour + 1]] for colour in range(n_colours)}
    else:
        groups = {colour: np.flatnonzero(nearest == colour) for colour in range(n_colours)}
    step = max(chunk // n_colours, 256)  # pixels per (P, m) plane
    for colour, members in groups.items():
        if not members.size:
            continue
        a = palette[colour]
        towards = palette - a  # (P, 4): from A to each B
        t = [np.ascontiguousarray(towards[:, k, None]) for k in range(4)]
        norm2 = (t[0] * t[0] + t[1] * t[1]) + (t[2] * t[2] + t[3] * t[3])
        scale = np.maximum(norm2, 1e-12)
        # B = A, or a repeat of it: no line, the residual is |c - A|, which is A's own row (its
        # line from A to A is 0, so its alpha is 0 and its squares are the offset's).
        repeats = np.flatnonzero(norm2[:, 0] < 1e-6)
        for start in range(0, members.size, step):
            index = members[start : start + step]
            # (4, m): c - A, one row per channel (np.take: a row gather several times as fast as indexing)
            o = np.ascontiguousarray(np.take(observed, index, axis=0).T) - a[:, None]
            alpha = np.add(np.add(t[0] * o[0], t[1] * o[1]), np.add(t[2] * o[2], t[3] * o[3]))
            alpha /= scale
            np.clip(alpha, 0.0, 1.0, out=alpha)
            residual = None
            for k in range(4):  # the squares summed in the channels' order, as the norm does
                d = np.multiply(alpha, t[k])
                np.subtract(o[k], d, out=d)
                d *= d
                residual = d if residual is None else np.add(residual, d, out=residual)
            np.sqrt(residual, out=residual)
            residual[repeats] = residual[colour]
            best, fit = _first_minimum(residual)
            if present is not None:  # the best of the colours near it where one of them explains it
                near = np.where(present[index].T, residual, np.inf)
                best_near, fit_near = _first_minimum(near)
                # ... or where no colour explains it: a colour that is not near the pixel only where it
                # explains it (a thin stroke's own colour), never as the least bad of poor fits (a
                # 4:2:0 chroma smear between lime and dark blue fits white better than either)
                take = (fit_near <= tolerance) | (fit > tolerance)
                best, fit = np.where(take, best_near, best), np.where(take, fit_near, fit)
            explained[index] = fit <= tolerance
            # Even a pixel no two-colour mix fits well (a stroke's edge over a fill's edge)
            # goes to the side its best fit says it is more than half of.
            best[alpha[best, np.arange(index.size)] <= 0.5] = colour
            out[index] = best
    return out, explained


#: For a lossy source's wide merge threshold: a colour is a peak of the colour histogram if
#: at least ``min_area`` flat pixels have exactly that colour and no more frequent colour lies
#: within this distance (delta E) of it. A representative takes no peak beyond this distance:
#: noise spreads a colour's pixels over many nearby values, each rarer than the colour itself,
#: while a second flat colour near it (light grey beside white, 17 delta E) is a peak of its own.
PEAK_DISTANCE = MERGE_THRESHOLD


def _merge_colours(colours, counts, threshold, min_area, max_colours, peaks=None, distinct=None):
    """Group colours (sorted by decreasing count) around representatives.

    Returns the representatives' indices into ``colours`` (in palette order) and, per
    colour, its palette entry (-1 for colours dropped for covering too few pixels).
    ``peaks`` (see :data:`PEAK_DISTANCE`, a lossy source): no colour that is a peak of the
    histogram joins a representative farther than this, and each member then joins the
    nearest representative that may take it (not the first, most frequent, within the
    threshold). ``distinct`` (bool per colour, see :func:`_exact_colours`): colours that join
    no other, the same way.
    """
    lab = _to_lab(colours)
    palette_id = np.full(len(colours), -1, np.int32)
    peak = np.zeros(len(colours), bool)
    if peaks is not None:
        frequent = np.flatnonzero(counts[: 4 * max_colours] >= max(min_area, 1))
        near = np.linalg.norm(lab[frequent][:, None, :] - lab[frequent][None, :, :], axis=2) <= peaks
        peak[frequent[~np.tril(near, -1).any(axis=1)]] = True  # no more frequent colour near it
    if distinct is not None:
        peak |= distinct
        peaks = 0.0 if peaks is None else peaks
    representatives: list[int] = []
    # One vectorised pass per palette entry; bounded so that noisy photos stay fast.
    for i in range(min(len(colours), 4 * max_colours)):
        if palette_id[i] >= 0 or counts[i] == 0:
            continue
        if len(representatives) >= max_colours:
            break
        distance = np.linalg.norm(lab - lab[i], axis=1)
        members = (palette_id < 0) & (distance <= threshold)
        if peaks is not None:
            members &= (distance <= peaks) | ~peak
        members[:i] = False
        members[i] = True
        if counts[members].sum() < min_area and representatives:
            counts = np.where(members, 0, counts)  # too small: these pixels join neighbours
            continue
        palette_id[members] = len(representatives)
        representatives.append(i)
    if peaks is not None and len(representatives) > 1:
        # Each member joins its nearest representative, not the first (most frequent) one within
        # reach: the ringing of a light grey beside black (225, 20 delta E from white but 7 from the
        # grey) is the grey's.
        member = np.flatnonzero(palette_id >= 0)
        reps = np.array(representatives)
        d = np.linalg.norm(lab[member][:, None, :] - lab[reps][None, :, :], axis=2)
        allowed = (d <= threshold) & ((d <= peaks) | ~peak[member][:, None])
        allowed[np.arange(len(member)), palette_id[member]] = True
        palette_id[member] = np.argmin(np.where(allowed, d, np.inf), axis=1)
    # Past the palette cap, the remaining colours join their nearest representative.
    rest = (palette_id < 0) & (counts > 0)
    if rest.any():
        reps = np.array(representatives)
        d = np.linalg.norm(lab[rest][:, None, :] - lab[reps][None, :, :], axis=2)
        palette_id[rest] = np.argmin(d, axis=1)
    return np.array(representatives, np.int64), palette_id


#: Exactly flat pixels (3x3 neighbourhood of one colour) that make a clean source's colour a colour of its
#: own, however near another (:func:`_exact_colours`).
EXACT_AREA = 16
#: CIELAB delta E under which two drawn colours of clean art are one (:func:`_exact_colours`): about the
#: smallest difference a viewer sees between two flat patches.
JUST_NOTICEABLE = 2.3


def _exact_colours(colours: np.ndarray, counts: np.ndarray, colour_of_pixel: np.ndarray, spread: np.ndarray,
                   flat: np.ndarray, threshold: float) -> np.ndarray | None:
    """Which flat colours of clean art are colours, not blends, however near another: a bool per colour, or None.

    ``colours`` and ``counts`` are the flat pixels' colours by frequency, ``colour_of_pixel`` each
    flat pixel's, ``spread`` the image's 3x3 spread and ``flat`` its flat pixels. A colour of at
    least :data:`EXACT_AREA` exactly flat pixels (spread 0) was drawn: antialiasing never fills a
    3x3 neighbourhood with one blend. A cel shade 8-16 levels darker than its fill, or black
    strokes on a near-black sky, are such pairs, under the merge ``threshold`` (delta E) apart.
    Of two drawn colours a viewer cannot tell apart (:data:`JUST_NOTICEABLE`: a fill over itself
    at 80 % opacity, a level off by rounding) the less frequent is not one. None where no two are
    near: the merge then goes as it always has.
    """
    def distances(which):  # CIELAB delta E between the colours ``which``
        lab = _to_lab(colours[which])
        return np.linalg.norm(lab[:, None, :] - lab[None, :, :], axis=2)

    frequent = np.flatnonzero(counts >= EXACT_AREA)[: 4 * MAX_PALETTE]
    if frequent.size < 2 or not np.triu(distances(frequent) <= threshold, 1).any():
        return None  # (the usual case, without counting exact pixels)
    exact = (spread.view(np.uint32)[..., 0] == 0)[flat]
    drawn = np.bincount(colour_of_pixel[exact], minlength=len(colours)) >= EXACT_AREA
    which = np.flatnonzero(drawn)
    if which.size < 2:
        return None
    distance = distances(which)
    same = np.tril(distance <= JUST_NOTICEABLE, -1).any(axis=1)
    drawn[which[same]] = False
    distance = distance[~same][:, ~same]
    return drawn if np.triu(distance <= threshold, 1).any() else None


#: Colour-distance units per alpha level: alpha 0 to 255 spans 100, as CIELAB L from black to white.
ALPHA_WEIGHT = 100 / 255


def _to_lab(keys: np.ndarray) -> np.ndarray:
    """(N, 4) float32 CIELAB plus weighted alpha of int64 palette keys: Euclidean distance is the colour distance.

    Opaque colours differ in L, a, b only (CIE76 delta E); alpha adds
    :data:`ALPHA_WEIGHT` per level; transparent (-1) is far from every colour.
    """
    keys = np.asarray(keys, np.int64)
    rgb = np.stack([(keys >> 16) & 255, (keys >> 8) & 255, keys & 255], axis=1).astype(np.float32) / 255
    lab = np.empty((len(keys), 4), np.float32)
    lab[:, :3] = cv2.cvtColor(rgb[None], cv2.COLOR_RGB2Lab)[0]
    lab[:, 3] = ((keys >> 24) & 255).astype(np.float32) * np.float32(ALPHA_WEIGHT)
    lab[keys < 0] = (-1000.0, 0.0, 0.0, 0.0)  # transparent: far from every colour
    return lab


@hookimpl
def mcdf_register_stages(register):
    register("flatten", "default", flatten_colours, description="Flat colours from flat pixels; edges join the nearest")
