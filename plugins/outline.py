"""Outline extraction: dark (optionally: thin) strokes, their Zhang-Suen skeleton and line thickness.

The outline is taken out of the colour regions (each outline pixel is given to the
nearest non-outline colour) so that regions meet beneath it (paper, Fig. 4): the outline
channel then draws over a seamless colour layer, and thinning the outline at render time
(a higher cutoff) reveals colour, never a gap.

Every outline pixel keeps its own palette colour (``Outline.colour_labels``), so
outlines may have several colours; the encoder stores them in the LUT and the
``outline_indices`` channel.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from mcdf import hookimpl
from mcdf.distance import nearest_source, nearest_value, neighbour_across, premultiplied
from mcdf.fills import with_edge_fills
from mcdf.stages import FlatImage, Outline


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Relative luminance (Rec. 709 weights) of sRGB colours in [0, 255], in [0, 1]."""
    linear = (np.asarray(rgb, np.float64) / 255.0) ** 2.2
    return linear @ np.array([0.2126, 0.7152, 0.0722])


def zhang_suen_skeleton(mask: np.ndarray, *, nearest_outside: np.ndarray | None = None,
                        outside_of_pixels: np.ndarray | None = None) -> np.ndarray:
    """Zhang-Suen skeleton (:func:`zhang_suen_thinning`), completed with the medial axis where thinning loses lines.

    Zhang-Suen thinning erases some shapes entirely (short or two-pixel-thick diagonal
    strokes) and prunes short branches (a stroke end poking out past another line), so
    those lines would vanish from any field built on the skeleton. Medial-axis pixels
    are added back: two neighbouring pixels straddle the medial axis when their nearest
    edge points lie in opposite directions (more than 90 degrees apart), which also
    leaves out the spurs of convex corners. Every added pixel is the
    centre of a disc inside the outline, so the additions never widen a line.

    Parameters
    ----------
    mask : (H, W) ndarray of bool
    nearest_outside : (H, W) ndarray of int, optional
        ``nearest_source(~mask)`` when the caller has it already (it is computed otherwise).
    outside_of_pixels : 1-D ndarray of int, optional
        Or only what is read of it: ``nearest_source(~mask, of=np.flatnonzero(mask))``, the
        nearest non-mask pixel of each mask pixel in raster order.

    Returns
    -------
    (H, W) ndarray of bool
    """
    if not mask.any():
        return np.zeros_like(mask)
    thin = zhang_suen_thinning(mask)
    if mask.all():
        return thin
    h, w = mask.shape
    # Only pairs of outline pixels can straddle the axis: work on those, not the image.
    flat = mask.ravel()
    pixels = np.flatnonzero(flat)
    if outside_of_pixels is None:
        outside_of_pixels = (nearest_source(~mask, of=pixels) if nearest_outside is None
                             else nearest_outside.ravel()[pixels])
    py, px = np.divmod(pixels, w)
    fy, fx = np.divmod(outside_of_pixels, w)  # nearest non-outline pixel
    vy, vx = fy - py, fx - px  # integers: the dot products below are exact
    position = np.empty(h * w, np.int64)
    position[pixels] = np.arange(len(pixels))
    medial = np.zeros(h * w, bool)
    for step, has_neighbour in ((1, px < w - 1), (w, py < h - 1)):  # right and lower neighbours
        a = np.flatnonzero(has_neighbour)
        a = a[flat[pixels[a] + step]]
        b = position[pixels[a] + step]
        # Neighbours whose nearest edge points lie in opposite directions straddle the axis.
        far = vy[a] * vy[b] + vx[a] * vx[b] < 0
        medial[pixels[a[far]]] = True
        medial[pixels[b[far]]] = True
    medial = medial.reshape(h, w)
    # Only where thinning left no skeleton nearby: elsewhere its one-pixel line is kept as is.
    missing = medial & ~cv2.dilate(thin.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
    return thin | missing


# Zhang-Suen neighbours p2..p9 (clockwise from north) as (dy, dx); bit k of a pixel's
# neighbourhood code is p(k + 2).
_ZS_NEIGHBOURS = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))


def _zhang_suen_tables() -> tuple[np.ndarray, np.ndarray]:
    """Per 8-neighbourhood code, whether the first and the second sub-iteration delete the pixel."""
    p = (np.arange(256)[:, None] >> np.arange(8)) & 1
    count = p.sum(axis=1)  # B(p1): foreground neighbours
    transitions = ((p == 0) & (np.roll(p, -1, axis=1) == 1)).sum(axis=1)  # A(p1): 0-1 patterns p2..p9, p2
    p2, _, p4, _, p6, _, p8, _ = p.T
    base = (transitions == 1) & (count >= 2) & (count <= 6)
    first = base & (p2 * p4 * p6 == 0) & (p4 * p6 * p8 == 0)
    second = base & (p2 * p4 * p8 == 0) & (p2 * p6 * p8 == 0)
    return first.astype(np.uint8), second.astype(np.uint8)


_ZS_TABLES = _zhang_suen_tables()
_ZS_KERNEL = np.zeros((3, 3), np.float32)
for _k, (_dy, _dx) in enumerate(_ZS_NEIGHBOURS):
    _ZS_KERNEL[_dy + 1, _dx + 1] = 1 << _k


def zhang_suen_thinning(mask: np.ndarray) -> np.ndarray:
    """Zhang-Suen thinning, the same pixels as OpenCV's ``cv2.ximgproc.thinning`` (THINNING_ZHANGSUEN).

    Each sub-iteration deletes, all at once, the pixels its table says are deletable
    (Zhang and Suen 1984); pixels on the image border are never deleted, and thinning
    stops when two sub-iterations in a row delete nothing, as OpenCV's does. Why not
    OpenCV's: it tests every pixel of the image in every sub-iteration, a per-pixel loop
    taking up to ten exact EDTs of time on a 512x512 outline. Here a sub-iteration is
    three whole-array operations (a 3x3 filter that packs the 8 neighbours into a code,
    a table lookup, a mask), run only on the bounding box of the pixels deleted in the
    last two sub-iterations: a pixel whose neighbourhood did not change since the last
    sub-iteration of the same kind gets the same answer, so the long tails of thinning
    (a few pixels left to peel off a thick blob) cost almost nothing.

    Parameters
    ----------
    mask : (H, W) ndarray of bool

    Returns
    -------
    (H, W) ndarray of bool

    Examples
    --------
    A bar three pixels thick thins to a line along its middle row:

    >>> m = np.zeros((7, 9), bool); m[2:5, 1:8] = True
    >>> zhang_suen_thinning(m).astype(int)[2:5].tolist()
    [[0, 0, 0, 0, 0, 0, 0, 0, 0], [0, 0, 1, 1, 1, 1, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0, 0, 0]]
    """
    h, w = mask.shape
    out = mask.copy()
    if h < 3 or w < 3 or not mask.any():
        return out
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    # Work on the mask's bounding box plus one background pixel (or the image border) around it.
    y0, y1 = max(rows[0] - 1, 0), min(rows[-1] + 2, h)
    x0, x1 = max(cols[0] - 1, 0), min(cols[-1] + 2, w)
    img = mask[y0:y1, x0:x1].astype(np.uint8)
    hc, wc = img.shape
    deletable = np.zeros_like(img)  # 0 on the image border
    deletable[int(y0 == 0) : hc - int(y1 == h), int(x0 == 0) : wc - int(x1 == w)] = 1
    everywhere = (0, hc, 0, wc)
    boxes = [everywhere, everywhere]  # bounding boxes (y0, y1, x0, x1) of the last two sub-iterations' deletions
    step = 0
    while True:
        by0, by1 = min(boxes[0][0], boxes[1][0]), max(boxes[0][1], boxes[1][1])
        bx0, bx1 = min(boxes[0][2], boxes[1][2]), max(boxes[0][3], boxes[1][3])
        if by0 >= by1:
            break  # nothing deleted in two sub-iterations: done
        # Candidates lie within one pixel of a recent deletion, and their codes read one more ring.
        a0, a1, b0, b1 = max(by0 - 2, 0), min(by1 + 2, hc), max(bx0 - 2, 0), min(bx1 + 2, wc)
        window = img[a0:a1, b0:b1]
        code = cv2.filter2D(window, cv2.CV_8U, _ZS_KERNEL, borderType=cv2.BORDER_CONSTANT)
        delete = cv2.LUT(code, _ZS_TABLES[step % 2])
        delete &= window
        delete &= deletable[a0:a1, b0:b1]
        delete[0] = delete[-1] = 0  # the outer ring's codes saw the window's border, not the image
        delete[:, 0] = delete[:, -1] = 0
        x, y, bw, bh = cv2.boundingRect(delete)  # of the nonzero pixels; bw = 0 when there are none
        if bw:
            window ^= delete
            boxes = [boxes[1], (a0 + y, a0 + y + bh, b0 + x, b0 + x + bw)]
        else:
            boxes = [boxes[1], (hc, 0, wc, 0)]
        step += 1
    out[y0:y1, x0:x1] = img.view(bool)
    return out


#: What ``extract_outline(line_colours=...)`` takes as outline strokes.
LINE_COLOURS = ("dark", "thin")


def check_params(*, max_luminance: float = 0.02, line_colours: str = "dark", max_line_half_width: float | None = None,
                 min_line_elongation: float = 4.0, max_line_contact: float = 0.25) -> None:
    """Refuse bad :func:`extract_outline` parameters (ValueError), before any work."""
    if line_colours not in LINE_COLOURS:
        raise ValueError(f"line_colours must be one of {', '.join(LINE_COLOURS)}, got {line_colours!r}")
    if not 0.0 <= max_luminance <= 1.0:
        raise ValueError(f"max_luminance must lie in [0, 1], got {max_luminance}")
    if max_line_half_width is not None and not max_line_half_width > 0:
        raise ValueError(f"max_line_half_width must be > 0, got {max_line_half_width}")
    if not min_line_elongation >= 0:
        raise ValueError(f"min_line_elongation must be >= 0, got {min_line_elongation}")
    if not 0.0 <= max_line_contact <= 1.0:
        raise ValueError(f"max_line_contact must lie in [0, 1], got {max_line_contact}")


def default_max_line_half_width(shape: tuple[int, int]) -> float:
    """The default ``max_line_half_width``: 1/48 of the image's longest side (10.7 px at 512).

    Icon strokes are drawn at a fixed fraction of the artwork (OpenMoji: width 2 in a
    72-unit view box, a half width of 1/72 of the side); where strokes cross or branch the
    largest inscribed disc is up to sqrt(2) times wider (a cross; 1.25 times for a T), and
    1/48 leaves room for that.
    """
    return max(shape) / 48.0


def thick_colours(flat: FlatImage, colours: np.ndarray) -> np.ndarray:
    """Which of the dark palette colours ``colours`` are areas, not lines (a bool per palette entry).

    A colour is thick when the median distance from its pixels to the nearest pixel of another
    colour exceeds :func:`default_max_line_half_width`: a line's is a quarter of its width, a dark
    background's or a large dark fill's tens of pixels. Two outline colours meet along a boundary
    no field stores (the outline's colour is a nearest-texel index), so such an area is better a
    region beside the dark lines. The thinnest colour always stays.
    """
    thick = np.zeros(len(flat.palette), bool)
    depths = []
    for c in colours:
        mask = (flat.labels == c).view(np.uint8)
        depth = cv2.distanceTransform(mask, cv2.DIST_L2, 3)  # (approximate: it tells a line from an area)
        depths.append(float(np.median(depth[mask.view(bool)])) if mask.any() else 0.0)
    depths = np.asarray(depths)
    thick[colours] = depths > default_max_line_half_width(flat.labels.shape)
    thick[colours[np.argmin(depths)]] = False
    return thick


def thin_strokes(flat: FlatImage, colours: np.ndarray, *, max_half_width: float, min_elongation: float = 4.0,
                 outline: np.ndarray | None = None, max_contact: float = 0.25) -> np.ndarray:
    """Pixels of the thin, elongated, free-standing connected components of the palette colours ``colours``.

    A component (8-connected pixels of one palette colour) is a stroke when

    - its largest inscribed half width, the maximum of ``flat.signed_distance`` over the
      component, is at most ``max_half_width`` pixels: all of it is thin, so a fill with a
      thin tail is no stroke (the whole component would move to the outline);
    - it is elongated: its area is at least ``min_elongation`` times the square of its
      width (twice that half width, at least 2 px). A stroke of length L and width W has
      area about L * W, so this asks for L >= ``min_elongation`` * W; a disc scores
      pi / 4, a square 1, so dots and small fills are not taken, while a ring or a long
      line scores far above any threshold. Crossings only widen the inscribed disc, so the
      test errs towards keeping a component a region;
    - it runs free of outline of other colours: at most ``max_contact`` of its edge
      pixels lie within 2 px of ``outline`` pixels (or of strokes already taken) of
      another colour. The outline is one distance field, so where two outline colours
      meet their boundary is where ``outline_indices`` (sampled at the nearest texel)
      switches colour: a staircase of texels, where a region boundary would have been a
      smooth distance-field edge. A band of colour along a black outline (a stop sign's
      red rim, shading inside an outline) therefore stays a region; a stroke that only
      ends on or crosses another line is taken.

    Colours are taken in the order given, components in raster order, each checked for
    contact against the dark outline and the strokes taken before it. Each colour's
    components are measured on one signed distance of all its pixels: the distance from
    inside a component to its edge never reaches past the component.

    Returns
    -------
    (H, W) ndarray of bool
    """
    from mcdf.distance import signed_distance

    taken = np.zeros(flat.labels.shape, bool) if outline is None else outline.copy()
    strokes = np.zeros(flat.labels.shape, bool)
    near_kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))  # within 2 px
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    for label in colours:
        mask = flat.labels == label
        if not mask.any():
            continue
        count, comp = cv2.connectedComponents(mask.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
        inside = comp[mask]
        area = np.bincount(inside, minlength=count)

        def widths(sd):
            top = np.full(count, -np.inf)
            np.maximum.at(top, inside, sd[mask])
            return top

        def strokes_of(half):
            width = 2.0 * np.maximum(half, 1.0)
            ok = (half <= max_half_width) & (area >= min_elongation * width * width)
            ok[0] = False  # not this colour
            return ok

        # The pixel-exact distance is cheap and within a pixel of the sub-pixel one: only
        # colours with a component near the limits need the sub-pixel measurement.
        rough = widths(signed_distance(mask))
        if not strokes_of(rough - 1.0)[1:].any():
            continue
        ok = strokes_of(widths(flat.signed_distance(mask)))
        if not ok.any():
            continue
        others = taken & ~mask
        if others.any():
            near = cv2.dilate(others.view(np.uint8), near_kernel).view(bool)
            edge = mask & ~cv2.erode(mask.view(np.uint8), cross, borderValue=1).view(bool)
            edges = np.bincount(comp[edge], minlength=count)
            touching = np.bincount(comp[edge & near], minlength=count)
            ok &= touching <= max_contact * np.maximum(edges, 1)
        found = ok[comp]
        strokes |= found
        taken |= found
    return strokes


#: Smoothing of half widths along the skeleton: a Gaussian of this many times the median half
#: width (at least ``MIN_WIDTH_SMOOTHING`` pixels), see :func:`line_half_widths`.
WIDTH_SMOOTHING = 0.55
MIN_WIDTH_SMOOTHING = 1.5
#: A skeleton pixel whose disc reaches at most this many pixels past the disc of a line at
#: least twice as wide is a bump on that line's edge (:func:`line_half_widths`).
BUMP_REACH = 3.0

_NEIGHBOURS_8 = tuple((dy, dx, float(np.hypot(dy, dx))) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx)


def relaxed_distance(sd: np.ndarray, *, passes: int = 2) -> np.ndarray:
    """``sd`` with each magnitude lowered to a neighbour's on the same side plus the step to it.

    :func:`mcdf.distance.subpixel_signed_distance` measures each pixel's distance to the edge
    point of its *nearest edge pixel*, which near the middle of a thin line can be the edge
    pixel on the far side (a 4.1 px line: 2.5 px where the near edge is 1.6 px away). A
    neighbour's distance plus the step to it is the length of a path to a true edge point,
    so the smaller of the two is still a distance to the edge, only closer to the least
    one (a chamfer pass of the edge points already found).
    """
    inside = sd > 0
    mag = np.abs(sd).astype(np.float32)
    far = float(np.inf)
    # The least of (neighbour + step) over the 4-neighbours is (their least) + 1, and over the
    # diagonals (their least) + sqrt 2 (a float32 sum rounds monotonically): two 3x3 erosions
    # per side, of the magnitudes plus a penalty that is 0 on that side and infinite on the
    # other (the image's outside is infinite too: OpenCV's erosion border). The centre in each
    # kernel is harmless: a pixel's own value plus a step never beats its own value.
    # (OpenCV's whole-array steps: np.where with a mask takes 5x as long as all of them.)
    side = inside.view(np.uint8)
    penalty_in = cv2.LUT(side, _PENALTY[0])  # 0 inside, inf outside
    penalty_out = cv2.LUT(side, _PENALTY[1])  # inf inside, 0 outside
    (cross, one), (diagonal, root2) = _RELAX_STEPS
    for _ in range(passes):
        reach = None
        for penalty in (penalty_in, penalty_out):
            own = cv2.add(mag, penalty)
            near = cv2.erode(own, cross, borderType=cv2.BORDER_CONSTANT, borderValue=far)
            near += one
            near_diagonal = cv2.erode(own, diagonal, borderType=cv2.BORDER_CONSTANT, borderValue=far)
            near_diagonal += root2
            cv2.min(near, near_diagonal, dst=near)
            near += penalty  # only this side's pixels take it
            reach = near if reach is None else cv2.min(reach, near, dst=reach)
        mag = cv2.min(mag, reach, dst=reach)
    sign = inside.astype(np.float32)
    sign *= np.float32(2.0)
    sign -= np.float32(1.0)
    return cv2.multiply(mag, sign)  # -mag outside (-0.0 at 0, as np.where(inside, mag, -mag))


#: Per side (inside, outside), by whether a pixel is inside (0, 1): 0 on that side, infinity on the other.
_PENALTY = np.full((2, 256), np.inf, np.float32)
_PENALTY[0, 1] = _PENALTY[1, 0] = 0.0
#: The 4-neighbours (with the centre) and the diagonals (with the centre), each with its step.
_RELAX_STEPS = ((cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)), np.float32(1.0)),
                (np.eye(3, dtype=np.uint8) | np.eye(3, dtype=np.uint8)[::-1], np.float32(np.hypot(1, 1))))


def line_half_widths(sd: np.ndarray, skeleton: np.ndarray, *, smoothing: float = WIDTH_SMOOTHING,
                     bump_reach: float = BUMP_REACH) -> np.ndarray:
    """Half thickness *w* of the line at the skeleton pixel nearest to each pixel, sub-pixel and smoothed.

    - **Sub-pixel.** Across a straight line the distance to the edge is a tent
      ``w - |u|`` of the offset ``u`` from the centre line; at the skeleton pixel nearest the
      ridge, half the difference of the two neighbours along either axis is ``u`` exactly
      (along the axis that crosses the line more steeply), so ``w = sd + max(|sd(x+1) -
      sd(x-1)|, |sd(y+1) - sd(y-1)|) / 2`` (on :func:`relaxed_distance`). The 3x3 maximum
      that RelSDF used is up to half a pixel short, 25 % of a one-texel line at 128 fields.
    - **Bumps.** An antialiasing pixel taken as outline on a thick stroke's edge gets a
      skeleton pixel of its own with ``w`` near 1, whose nearest-pixel cell reaches far out
      of the stroke. A skeleton pixel whose disc reaches at most ``bump_reach`` pixels past
      the disc of the nearest skeleton pixel of a line at least twice as wide hands out that
      line's width instead.
    - **Smooth along the lines.** Widths jitter from pixel to pixel along a line, and every
      pixel takes its *w* from one skeleton pixel, so jumps of *w* are jumps of ``f / w``
      that bicubic sampling (RelSDF 2) sees two texels away as waves on the edge. The widths
      are averaged over the skeleton pixels around each one: a Gaussian of ``smoothing``
      times the median half width, normalised over skeleton pixels only.

    Parameters
    ----------
    sd : (H, W) ndarray of float32
        Signed distance to the outline's edge, positive inside.
    skeleton : (H, W) ndarray of bool
        Line centres; at least one pixel.
    smoothing : float
        Gaussian sigma in median half widths; 0 keeps each pixel's own width.
    bump_reach : float
        Pixels; 0 keeps bumps' own widths.

    Returns
    -------
    (H, W) ndarray of float32, at least 0.5.

    Examples
    --------
    A bar 4 pixels wide whose skeleton lies on the left one of its two middle columns:

    >>> m = np.zeros((9, 15), bool); m[:, 5:9] = True
    >>> x = np.arange(15)
    >>> sd = np.where(m, np.minimum(x - 4.5, 8.5 - x), np.maximum(x - 8.5, 4.5 - x) * -1).astype(np.float32)
    >>> sk = np.zeros_like(m); sk[:, 6] = True
    >>> float(line_half_widths(sd, sk)[4, 6])
    2.0
    """
    h, w = skeleton.shape
    ys, xs = np.divmod(np.flatnonzero(skeleton), w)  # (np.nonzero's order, a fraction of its time)
    # Only the skeleton pixels and their 4-neighbours are read, and each of relaxed_distance's
    # two passes looks one pixel further: on the skeleton's box grown by 3 (or the image
    # border, where both see the same border) it gives the same bits there as on the image.
    by0, by1 = max(int(ys[0]) - 3, 0), min(int(ys[-1]) + 4, h)
    bx0, bx1 = max(int(xs.min()) - 3, 0), min(int(xs.max()) + 4, w)
    framed = np.pad(relaxed_distance(sd[by0:by1, bx0:bx1]), 1, mode="edge")
    ys, xs = ys - by0, xs - bx0  # box coordinates for the reads below
    across = np.maximum(np.abs(framed[ys + 1, xs + 2] - framed[ys + 1, xs]),
                        np.abs(framed[ys + 2, xs + 1] - framed[ys, xs + 1]))
    widths = np.maximum(framed[ys + 1, xs + 1] + np.minimum(0.5 * across, 0.75), 0.5).astype(np.float32)
    ys, xs = ys + by0, xs + bx0
    owner = np.arange(len(ys))  # whose width each skeleton pixel hands out
    if bump_reach > 0 and len(widths) > 1:
        level = 0.5  # the least width
        while level * 2 <= widths.max():
            wide = widths >= 2 * level  # lines at least twice as wide as the narrow ones below
            narrow = np.flatnonzero((widths >= level) & (widths < 2 * level))
            level *= 2
            if not wide.any() or not len(narrow):
                continue
            # Only a wide pixel nearer than `reach` can make a bump of a narrow one (width + gap
            # within bump_reach of the wide one's width); the slack covers float rounding.
            reach = float(widths[wide].max()) + bump_reach + 1e-3
            wide_at = np.flatnonzero(wide)
            near = nearest_within(ys[narrow], xs[narrow], ys[wide_at], xs[wide_at], reach)
            narrow, near = narrow[near >= 0], wide_at[near[near >= 0]]
            gap = np.hypot(ys[narrow] - ys[near], xs[narrow] - xs[near])
            bump = widths[narrow] + gap <= widths[near] + bump_reach
            owner[narrow[bump]] = near[bump]
    sigma = max(smoothing * float(np.median(widths)), MIN_WIDTH_SMOOTHING) if smoothing > 0 else 0.0
    if sigma > 0 and len(widths) > 1:
        y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
        weight = np.zeros((y1 - y0, x1 - x0), np.float32)
        value = np.zeros_like(weight)
        keep = owner == np.arange(len(ys))  # bumps take part in no average
        weight[ys[keep] - y0, xs[keep] - x0] = 1.0
        value[ys[keep] - y0, xs[keep] - x0] = widths[keep]
        # A kernel wider than the line's box adds nothing but work (and on a 1-px strip the
        # half widths, and sigma, can be huge: a 3.3M-tap kernel ran out of memory).
        size = 2 * int(np.ceil(min(3 * sigma, max(y1 - y0, x1 - x0)))) + 1
        total = cv2.GaussianBlur(weight, (size, size), sigma, borderType=cv2.BORDER_CONSTANT)
        summed = cv2.GaussianBlur(value, (size, size), sigma, borderType=cv2.BORDER_CONSTANT)
        at = (ys[owner] - y0, xs[owner] - x0)
        widths = np.maximum(summed[at] / np.maximum(total[at], 1e-12), 0.5).astype(np.float32)
    else:
        widths = widths[owner]
    return nearest_value(skeleton, widths)  # (ys, xs in raster order, as nearest_value's values)


def nearest_within(qy: np.ndarray, qx: np.ndarray, py: np.ndarray, px: np.ndarray, reach: float,
                   *, max_pairs: int = 1 << 21) -> np.ndarray:
    """For each query pixel ``(qy, qx)``, the index of the nearest pixel ``(py, px)`` at most ``reach`` away, else -1.

    Exact Euclidean distances between pixel centres; ties go to the lower index. The pixels
    are sorted into square cells ``ceil(reach)`` wide, so each query measures the pixels of
    the 3 x 3 cells around its own only (anything nearer than ``reach`` lies there), in
    whole-array steps over (query, pixel) pairs, at most ``max_pairs`` at a time.

    Examples
    --------
    >>> nearest_within(np.array([0, 5]), np.array([0, 5]), np.array([0, 9, 6]), np.array([2, 9, 5]), 3.0).tolist()
    [0, 2]
    """
    qy, qx, py, px = (np.asarray(v, np.int64) for v in (qy, qx, py, px))
    found = np.full(len(qy), -1, np.int64)
    if not len(qy) or not len(py) or reach < 0:
        return found
    c = max(int(np.ceil(reach)), 1)
    y0, x0 = min(int(qy.min()), int(py.min())), min(int(qx.min()), int(px.min()))
    cols = (max(int(qx.max()), int(px.max())) - x0) // c + 3  # a frame of empty cells around them all
    rows = (max(int(qy.max()), int(py.max())) - y0) // c + 3
    cell = ((py - y0) // c + 1) * cols + (px - x0) // c + 1
    order = np.argsort(cell, kind="stable")  # by cell, each cell's pixels by index
    starts = np.searchsorted(cell[order], np.arange(rows * cols + 1))
    around = np.array([dy * cols + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1)], np.int64)
    qcell = ((qy - y0) // c + 1) * cols + (qx - x0) // c + 1
    first = starts[qcell[:, None] + around]  # (Q, 9) ranges into order
    count = starts[qcell[:, None] + around + 1] - first
    pairs = count.sum(axis=1)
    n = len(py)
    done = 0
    while done < len(qy):  # queries in chunks of at most max_pairs pairs (at least one query)
        end = int(np.searchsorted(np.cumsum(pairs[done:]), max_pairs, side="right")) + done
        end = max(end, done + 1)
        cnt = count[done:end].ravel()
        total = int(cnt.sum())
        if total:
            query = np.repeat(np.arange(done, end), pairs[done:end])
            offset = np.cumsum(cnt) - cnt
            point = order[np.repeat(first[done:end].ravel() - offset, cnt) + np.arange(total)]
            d2 = (qy[query] - py[point]) ** 2 + (qx[query] - px[point]) ** 2
            key = d2 * n + point  # the least distance, then the lowest index
            has = pairs[done:end] > 0
            at = np.cumsum(pairs[done:end]) - pairs[done:end]
            best = np.minimum.reduceat(key, at[has])
            near = np.full(end - done, -1, np.int64)
            near[has] = np.where(best // n <= reach * reach, best % n, -1)
            found[done:end] = near
        done = end
    return found


#: Half length (pixels) of the tangent segments the outline's sub-pixel distance measures to
#: (``mcdf.distance.subpixel_signed_distance(tangent=...)``).
EDGE_TANGENT = 0.7


#: A junction pixel's colour is read as a mix of three (:func:`junction_mixes`) only where the
#: outline's colour lies at least this far (premultiplied RGBA, 0-1 units) from the line through the
#: two fills: nearer, the ink's share is ill-determined by colour (black, a light and a mid grey all
#: lie on the grey axis) and the colour of the pixel beyond stands for the fills' mix instead.
JUNCTION_CONDITION = 0.25
#: ... and where the mix explains the pixel within this (as the two-colour one must within
#: ``subpixel_signed_distance``'s tolerance).
JUNCTION_TOLERANCE = 0.06
#: ... and, for the mix of three, gives the second fill at least this share (less: the two-colour
#: reading stands).
JUNCTION_MIN_SHARE = 0.02


def junction_mixes(flat: FlatImage, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What the outline's distance and colour layer should read where fills meet at the outline's edge.

    ``subpixel_signed_distance`` reads a boundary pixel's ink coverage as a mix of two colours,
    its own and its partner's across the edge. Where a fill boundary ends at the outline (a
    green fill beside transparent background, both against a black line) the pixels at the
    junction hold three: ink, fill and background. Half fill and half background reads as a
    conflation seam, or by its alpha against the background, either way as half ink: the ink's
    edge came out half a pixel out on that row (OpenMoji 1F335 at the trunk: a notch at 8x, 16 %
    of its corner-disc error); a green and a white band meeting the line read as binary; and
    where the three lie on one line in colour space (black, a light and a mid grey: 1F6F8) the
    flatten's label says which two were meant, often the wrong ones.

    Each boundary pixel (either side of the outline's edge) whose non-outline 8-neighbours
    (itself included) hold two labels is read here, against ``O``, the outline colour of the
    pair ``subpixel_signed_distance`` will read (the pixel's or its partner's), and ``F``, the
    fill of that pair:

    - as ``a O + b F + c G`` (``a + b + c = 1``, least squares), ``G`` the other neighbour
      label, where that is well conditioned (:data:`JUNCTION_CONDITION`), fits
      (:data:`JUNCTION_TOLERANCE`) and gives ``G`` a share (:data:`JUNCTION_MIN_SHARE`);
    - else, where the pixel faces the ink across a row or a column, as ``a O + (1 - a) X``, ``X``
      the colour of the first pixel beyond it (straight away from the ink, up to three steps)
      that touches no outline pixel, where that pixel is of one fill (its label's colour, in
      straight RGB), not ``F``, and the mix fits, ``X`` that fill's colour (the fill beyond the
      edge pixel stands for the one in it).

    Returns the pixels whose colour the distance should read otherwise (flat indices) and those
    colours (premultiplied, ``a O + (1 - a) F``, which it reads as ink coverage ``a``), then the
    non-outline pixels among them with the label the colour layer should give them: the fill with
    the larger share, or ``X``'s label.
    """
    h, w = mask.shape
    none = (np.zeros(0, np.int64), np.zeros((0, 4), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64))
    if flat.source is None or not mask.any() or mask.all() or flat.labels.max() >= 65535 or flat.labels.min() < 0:
        return none
    m8 = mask.view(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    touching = cv2.dilate(m8, kernel)
    band = cv2.compare(touching, cv2.erode(m8, kernel), cv2.CMP_NE)
    # The largest and least label among the non-outline pixels of each 3x3 neighbourhood (the
    # outline's pixels as 0 and as 65535), on 16-bit labels.
    lab = flat.labels.astype(np.uint16)
    line16 = m8.astype(np.uint16)
    line16 *= 65535
    largest = cv2.dilate(cv2.subtract(lab, line16), kernel)
    least = cv2.erode(cv2.bitwise_or(lab, line16), kernel)
    open_ = cv2.bitwise_and(band, cv2.compare(largest, least, cv2.CMP_NE))  # (least 65535: no fill around)
    p = np.flatnonzero(open_.ravel() != 0)  # on bool: much faster than on bytes
    p = p[least.ravel()[p] != 65535]
    if p.size == 0:
        return none
    palette = premultiplied(flat.palette)
    observed = flat.observed if flat.observed is not None else premultiplied(flat.source).reshape(-1, 4)
    labels = flat.labels.ravel()
    # A pixel of its own label's colour is no mix: it is read as it is.
    pure = np.abs(observed[p] - palette[labels[p]]).max(axis=1) <= 2.5 / 255
    p = p[~pure]
    if p.size == 0:
        return none
    flat_mask = mask.ravel()
    partner = neighbour_across(flat_mask, p, h, w)
    inside = flat_mask[p]
    in_label = np.where(inside, labels[p], labels[partner])
    out_label = np.where(inside, labels[partner], labels[p])
    lo, hi = least.ravel()[p].astype(np.int64), largest.ravel()[p].astype(np.int64)
    obs = observed[p]
    c_o, c_f = palette[in_label], palette[out_label]
    best = np.full(p.size, np.inf, np.float32)
    share = np.zeros(p.size, np.float32)
    layer = np.where(inside, -1, labels[p])  # the colour layer's label of each (outline pixels: -1)
    conditioned_any = np.zeros(p.size, bool)
    slack = 0.05  # shares a little outside [0, 1] are noise; clipped
    for g_label in (lo, hi):  # the second fill: whichever of the two is not F (both, with three labels)
        ok = g_label != out_label
        if not ok.any():
            continue
        c_g = palette[g_label]
        u, v, r = c_f - c_o, c_g - c_o, obs - c_o
        uu, uv, vv = (np.einsum("ij,ij->i", x, y) for x, y in ((u, u), (u, v), (v, v)))
        ur, vr = np.einsum("ij,ij->i", u, r), np.einsum("ij,ij->i", v, r)
        det = uu * vv - uv * uv
        # O's distance from the line through F and G: det / |F - G|^2 is its square.
        fg2 = uu + vv - 2 * uv
        conditioned = ok & (fg2 > 0.01) & (det >= JUNCTION_CONDITION ** 2 * np.maximum(fg2, 1e-12))
        conditioned_any |= conditioned
        safe = np.where(conditioned, det, 1.0)
        b = (vv * ur - uv * vr) / safe
        c = (uu * vr - uv * ur) / safe
        a = 1.0 - b - c
        rest = r - b[:, None] * u - c[:, None] * v
        residual = np.sqrt(np.einsum("ij,ij->i", rest, rest))
        fits = (conditioned & (residual <= JUNCTION_TOLERANCE) & (c >= JUNCTION_MIN_SHARE) & (b >= -slack)
                & (a >= -slack) & (c <= 1 + slack))
        better = fits & (residual < best)
        best[better] = residual[better]
        share[better] = np.clip(a[better], 0.0, 1.0)
        layer[better & ~inside] = np.where(c > b, g_label, out_label)[better & ~inside]
    # Ill-conditioned: the colour beyond, away from the ink along the pair's direction, for the fills'.
    rest = np.flatnonzero(~conditioned_any)
    if rest.size:
        q = p[rest]
        py, px = np.divmod(q, w)
        # Away from the ink: against the sum of the offsets to the outline pixels among the 8 neighbours.
        ny = np.zeros(rest.size, np.int64)
        nx = np.zeros(rest.size, np.int64)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                y, x = py + dy, px + dx
                on = (y >= 0) & (y < h) & (x >= 0) & (x < w)
                on[on] = flat_mask[y[on] * w + x[on]]
                ny -= dy * on
                nx -= dx * on
        big = np.maximum(np.abs(ny), np.abs(nx))
        sy = np.where(2 * np.abs(ny) >= big, np.sign(ny), 0)
        sx = np.where(2 * np.abs(nx) >= big, np.sign(nx), 0)
        # Only straight across an edge that runs along a row or a column, and only from an edge
        # pixel face to face with the ink (the ink's 4-neighbour behind an outside pixel, a
        # 4-neighbour off the ink ahead of an inside one): a pixel that touches the ink by a corner
        # alone, beside a slanted fill boundary, is as likely a mix of the two fills with no ink.
        axial = (big > 0) & ((sy == 0) != (sx == 0))
        by, bx = np.where(inside[rest], py + sy, py - sy), np.where(inside[rest], px + sx, px - sx)
        face = axial & (by >= 0) & (by < h) & (bx >= 0) & (bx < w)
        face[face] = flat_mask[by[face] * w + bx[face]] != inside[rest][face]
        big = np.where(face, big, 0)
        fy, fx = py + sy, px + sx
        far = np.full(rest.size, -1, np.int64)
        for _ in range(3):  # the first pixel touching no outline pixel, within three steps
            open_ = (far < 0) & (big > 0) & (fy >= 0) & (fy < h) & (fx >= 0) & (fx < w)
            at = np.where(open_, fy * w + fx, 0)
            clear = open_ & (touching.ravel()[at] == 0)
            far[clear] = at[clear]
            fy, fx = fy + sy, fx + sx
        ok = far >= 0
        # ... a pixel of one fill, another than F (a mix beyond is no guide: the fill boundary may
        # run slanted from it to the edge pixel)
        # (its straight colour: a conflation seam along the fill boundary lets a little background
        # through)
        straight = flat.source.reshape(-1, 4)
        ok[ok] = ((labels[far[ok]] != out_label[rest[ok]]) & (straight[far[ok], 3] >= 128)
                  & (np.abs(straight[far[ok], :3].astype(np.int16)
                            - flat.palette[labels[far[ok]], :3].astype(np.int16)).max(axis=1) <= 2))
        if ok.any():
            k, f = rest[ok], far[ok]
            x_col = palette[labels[f]]
            axis = c_o[k] - x_col
            norm2 = np.einsum("ij,ij->i", axis, axis)
            seen = obs[k] - x_col
            a = np.einsum("ij,ij->i", seen, axis) / np.maximum(norm2, 1e-12)
            seen -= a[:, None] * axis
            residual = np.sqrt(np.einsum("ij,ij->i", seen, seen))
            fits = (norm2 > 0.01) & (residual <= JUNCTION_TOLERANCE) & (a >= -slack) & (a <= 1 + slack)
            k, f = k[fits], f[fits]
            best[k] = residual[fits]
            share[k] = np.clip(a[fits], 0.0, 1.0)
            layer[k[~inside[k]]] = labels[f[~inside[k]]]
    changed = np.flatnonzero(np.isfinite(best))
    if changed.size == 0:
        return none
    a = share[changed, None]
    colours = (a * c_o[changed] + (1.0 - a) * c_f[changed]).astype(np.float32)
    relabel = changed[(~inside[changed]) & (layer[changed] != labels[p[changed]])]
    return p[changed], colours, p[relabel], layer[relabel]


def outline_distance(flat: FlatImage, mask: np.ndarray) -> np.ndarray:
    """Signed distance to the outline's edge (positive inside), sub-pixel from the source's antialiasing.

    As ``flat.signed_distance`` (the regions' distance), but every pixel near the edge measures
    its distance to the edge's tangent segments rather than to the nearest edge pixel's point
    (:data:`EDGE_TANGENT`, ``subpixel_signed_distance(tangent=...)``). The points lie about a
    pixel apart along the edge, so the nearest one is off to the side and its distance too long,
    0.1-0.3 px next to the edge pixels: inside a line 3.5 px wide its half width came out
    0.1-0.3 px too wide and ``f / w`` too low, which a cutoff of 0.65 (eq. 2's ``f / w = 0.35``)
    drew a quarter too thin; on thick lines the too-long distances steepen the field.

    Until format 1.8 only thin lines took them: the renderers' linear ramp, softer than a box
    filter across diagonal edges, was made up for by the nearest points' steeper fields. With
    the box-filter ramp, and conflation seams read as such (``subpixel_signed_distance``), the
    tangents on every line measured better than on thin lines only (``benchmarks/artefacts.py
    --zooms 2,8``, 19 OpenMoji, means): 2x PSNR 43.19 -> 44.83 dB over white, 45.58 -> 46.88
    over black; 8x edge band median 7.18 -> 6.60 / 3.76 -> 3.47 levels. They lose where the
    nearest points' bias hid the input's own: 1F966 and 1F409, whose 512 rasters hold 0.4-0.5 %
    more ink than the SVG at 2048 (1.4 / 1.0 dB at 8x over white), and 1F3F7 at 8x over black
    (1.7 dB, in windows at 44-50 dB).
    """
    if flat.source is None or EDGE_TANGENT <= 0 or not mask.any() or mask.all():
        return flat.signed_distance(mask)
    return flat.signed_distance(mask, tangent=EDGE_TANGENT)


def extract_outline(flat: FlatImage, *, max_luminance: float = 0.02, line_colours: str = "dark",
                    max_line_half_width: float | None = None, min_line_elongation: float = 4.0,
                    max_line_contact: float = 0.25) -> Outline:
    """Find the outline of a flattened image.

    Parameters
    ----------
    flat : FlatImage
    max_luminance : float, optional
        Opaque palette colours at most this bright (relative luminance) are outline
        colours. The default takes black and near-black strokes. Of two or more such
        colours, those that are areas, not lines (a dark sky behind black strokes:
        :func:`thick_colours`), are left to the regions.
    line_colours : {'dark', 'thin'}, optional
        'dark' (the default): the outline is every pixel of a dark colour, as above.
        'thin': also every thin, elongated stroke of any other opaque colour (a red line
        around an orange region, a brown line; paper section 5), see :func:`thin_strokes`.
        'dark' stays the default because 'thin' measured no better: on the 48 OpenMoji
        images of ``benchmarks/quality.py`` it takes strokes in 3 (a red spiral, white
        letters, a green sign) for 35.90 dB PSNR, SSIM 0.9953, FLIP 0.0077 against 35.92,
        0.9952, 0.0077 (better on one image, worse on two: RegSDF draws those strokes'
        corners and junctions as well as RelSDF does); without the contact test
        (``max_line_contact=1``) it takes bands in 21 images and loses 1.5 dB.
    max_line_half_width : float, optional
        'thin': the largest inscribed half width, in pixels, of a stroke; None scales it
        to the image (:func:`default_max_line_half_width`, 1/48 of the longest side).
    min_line_elongation : float, optional
        'thin': how many times its width a stroke must be long (area over width squared).
    max_line_contact : float, optional
        'thin': the largest fraction of a stroke's edge that may run along outline of
        another colour (1 takes strokes wherever they lie).

    Returns
    -------
    Outline
        With ``colour_labels``: each outline pixel keeps its own palette colour, so an
        image with black and dark-brown strokes has two outline colours.

    Notes
    -----
    The half thickness *w* at a skeleton pixel is the largest signed distance to the
    edge in its 3x3 neighbourhood: the skeleton of a line of even width lies half a
    pixel off its true centre, where the distance to the edge peaks. The outline colour
    is the palette colour covering most outline pixels.

    The distance and the colour layer are taken from ``mcdf.fills.with_edge_fills``: a fill's
    antialiased edge row that the flatten read as a third palette colour counts as the fill.
    On 12 OpenMoji (session 8, SVGs drawn once; ``benchmarks/artefacts.py --zooms 2,8``; 5 of
    them have such rows) 2x PSNR over black went 45.10 -> 45.93 dB mean, 8x 33.86 -> 34.62,
    none lower by more than 0.01 dB; at 16x over black the specks per megapixel of 1F39A went
    511 -> 0, of 1F3AC 114 -> 37 and of 1F6F8 5 -> 15.

    Where fills meet at the line's edge (a fill beside transparency, two bands, two greys) the
    pixels there are read as mixes of three colours (:func:`junction_mixes`) by the distance, and
    the colour layer gives them the fill they hold most of. On 16 OpenMoji (session 9, SVGs drawn
    at 2x; ``benchmarks/artefacts.py --zooms 2,8``) 2x PSNR went 46.57 -> 46.75 dB over black and
    43.84 -> 44.43 over white, 8x 37.03 -> 37.09 and 33.37 -> 33.54 (over white none lower by
    0.05 dB; over black 3 images, at most 0.25 dB, where the colour layer's edge against
    transparency at the junction shows); 1F6F8's 16x specks 47 -> 1 per megapixel.
    """
    check_params(max_luminance=max_luminance, line_colours=line_colours, max_line_half_width=max_line_half_width,
                 min_line_elongation=min_line_elongation, max_line_contact=max_line_contact)
    palette = flat.palette
    opaque = palette[:, 3] > 0
    is_outline_colour = opaque & (luminance(palette[:, :3]) <= max_luminance)
    if np.count_nonzero(is_outline_colour) > 1:
        is_outline_colour &= ~thick_colours(flat, np.flatnonzero(is_outline_colour))
    mask = is_outline_colour[flat.labels]
    if line_colours == "thin":
        limit = default_max_line_half_width(mask.shape) if max_line_half_width is None else max_line_half_width
        others = np.flatnonzero(opaque & ~is_outline_colour)
        mask |= thin_strokes(flat, others, max_half_width=limit, min_elongation=min_line_elongation, outline=mask,
                             max_contact=max_line_contact)
    # The nearest non-outline pixel serves the skeleton's medial-axis test and the colour layer.
    # (at the outline's pixels only: everywhere else it is the pixel itself)
    pixels = np.flatnonzero(mask)
    nearest_outside = nearest_source(~mask, of=pixels) if mask.any() and not mask.all() else None
    skeleton = zhang_suen_skeleton(mask, outside_of_pixels=nearest_outside)
    # A fill's antialiased edge against the line that reads as a third palette colour is relabelled
    # as the fill (mcdf.fills): the line's edge then lies inside that pixel, where its mix says, and
    # the fill runs up to the edge and on beneath the line. The outline's pixels are unchanged.
    filled = with_edge_fills(flat, mask)
    # Where fills meet at the line's edge the pixels there are read as mixes of three colours: the
    # distance reads the colours junction_mixes gives them (written into the source's premultiplied
    # copy for the call, then put back: a copy of it all costs more than the rest).
    # A FlatImage of its own for that, so the caller's flat is left as it came.
    reading = filled
    if filled.source is not None and filled.observed is None:  # (which the distance computes otherwise)
        reading = dataclasses.replace(filled, observed=premultiplied(filled.source).reshape(-1, 4))
    mixed, mixes, junction_pixels, junction_labels = junction_mixes(reading, mask)
    if mixed.size:
        kept = reading.observed[mixed]
        reading.observed[mixed] = mixes
        try:
            sd = outline_distance(reading, mask)
        finally:
            reading.observed[mixed] = kept
    else:
        sd = outline_distance(reading, mask)
    def half_width():  # only RelSDF 2 reads the smoothed sub-pixel widths: computed when it does
        return line_half_widths(sd, skeleton) if skeleton.any() else np.full(mask.shape, 0.5, np.float32)

    colour = (0, 0, 0, 255)
    regions = flat
    colour_labels = np.where(mask, flat.labels, -1).astype(np.int32)
    if mask.any():
        counts = np.bincount(flat.labels[mask], minlength=len(palette))
        colour = tuple(int(c) for c in palette[int(np.argmax(counts))])
        rest = ~mask
        if rest.any():
            labels = filled.labels.copy() if filled is flat else filled.labels  # with_edge_fills' own copy
            labels.ravel()[junction_pixels] = junction_labels
            labels.ravel()[pixels] = labels.ravel()[nearest_outside]
            regions = FlatImage(labels=labels, palette=palette, source=flat.source, observed=flat.observed)
        else:  # outline only: the colour layer is transparent background (entry 0), then the outline colours
            regions = FlatImage(labels=np.zeros_like(flat.labels),
                                palette=np.concatenate([np.zeros((1, 4), np.uint8), palette]))
            colour_labels = colour_labels + 1
    return Outline(mask=mask, skeleton=skeleton, signed_distance=sd, half_width=half_width, colour=colour,
                   regions=regions, colour_labels=colour_labels)


@hookimpl
def mcdf_register_stages(register):
    register("outline", "dark", extract_outline, description="Dark strokes, Zhang-Suen skeleton, half-widths",
             check_params=check_params)
