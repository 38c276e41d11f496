"""CPU renderer (numpy + OpenCV): the reference implementation of the spec's shading.

It samples as a GPU does with clamp-to-edge textures and no mipmaps: fields bilinearly
at texel centres, index channels by nearest texel, then shades per pixel exactly as
``spec/mcdf-v1.md#rendering`` says:

1. the two largest region fields f1 >= f2 (IDs a, b) pick two LUT colours;
2. they blend by ``t = box(f1 - f2, dFdx(F_a) + dFdx(F_b), dFdy(F_a) + dFdy(F_b))``, the box
   filter's coverage of the pixel by the region boundary taken as straight
   (:func:`box_coverage_offset`), with the screen-space derivatives of the two fields
   themselves (each of the four taken over the whole output, then two picked per pixel:
   nothing jumps where the runner-up b changes);
3. the outline covers them by ``clamp(0.5 + (o - cutoff) / fwidth(o))``, where fwidth is
   the screen-space change of the outline field over one pixel (RelSDF 3: the box coverage of
   the distance from the drawn edge, from the field's gradient), in the CLUT colour its
   outline colour index names (nearest texel), or ``PARM.outline_colour`` without one;
4. blending happens on premultiplied colours, so transparency stays transparent.

It also draws the effects of ``spec/mcdf-v1.md#effects`` (outline colour, palette swaps
through the LUT, a drop shadow or glow from the fields), exactly as the GL renderer's shader
(``plugins/mcdf.frag.glsl``) does; :func:`resolve_effects` checks and normalises them for
both renderers.
"""

from __future__ import annotations


import math

import cv2
import numpy as np

from mcdf import hookimpl, layouts
from mcdf.model import RELSDF2_RANGE, RELSDF3_RANGE, McdfImage

#: RelSDF 2 draws at most f / w = 0.96875 R (cutoffs below 0.5 - log_b(2.9) / r draw that):
#: the saturated far field (f / w = R) must stay outside the line.
RELSDF2_K_MAX = 0.96875 * RELSDF2_RANGE
#: RelSDF 3's largest drawn f / w (R = 5: 4.84, every cutoff from 0.27 up draws its own k).
RELSDF3_K_MAX = 0.96875 * RELSDF3_RANGE
#: RelSDF 3's stand-in for f / w near a centre line, as a share of k (spec #field-values, metric 5).
_RELSDF3_INSIDE = 0.25
#: Metrics whose outline is sampled bicubically with eq. 2 after sampling (spec #field-values).
_BICUBIC_METRICS = ("relsdf2", "relsdf3")


def _sample_linear(channel: np.ndarray, width: int, height: int, scale: float, out: np.ndarray | None = None) -> np.ndarray:
    """Bilinear samples at output pixel centres, clamp-to-edge, as float32 in [0, 1] (into ``out``, if given)."""
    data = channel if scale == 1.0 and channel.dtype == np.float32 else channel.astype(np.float32) * np.float32(1.0 / scale)
    # cv2.resize maps pixel centres ((x + 0.5) * src / dst - 0.5) and replicates borders,
    # which is GPU bilinear filtering with clamp-to-edge; float input keeps weights exact.
    if out is None:
        return cv2.resize(data, (width, height), interpolation=cv2.INTER_LINEAR)
    result = cv2.resize(data, (width, height), dst=out, interpolation=cv2.INTER_LINEAR)
    if result is not out:  # OpenCV made its own array (it cannot write into this one)
        out[...] = result
    return out


def _sample_nearest(channels: np.ndarray, width: int, height: int) -> np.ndarray:
    """Nearest-texel samples: the texel under the pixel centre rounded to 1/256 texel (spec #render-sampling).

    Texel ``min(P div 256, n - 1)`` with ``P = floor((256 (2x + 1) n + N) / (2N))``, the centre
    ``(x + 0.5) n / N`` in 1/256ths rounded half up: the grid the bilinear taps use, so that a
    shader's floating-point position finds the same texel.
    """
    h, w = channels.shape[-2:]
    rows = np.minimum(_grid_position(height, h) // WEIGHT_ONE, h - 1)
    cols = np.minimum(_grid_position(width, w) // WEIGHT_ONE, w - 1)
    return channels.take(rows, axis=-2).take(cols, axis=-1)


def _nearest_strips(channel: np.ndarray, width: int, height: int):
    """A function of a strip's row slice (and a column slice) giving
    ``_sample_nearest(channel, width, height)[rows, cols]`` of an (h, w) channel, C-contiguous:
    only those pixels are gathered."""
    h, w = channel.shape
    rows = np.minimum(_grid_position(height, h) // WEIGHT_ONE, h - 1)
    cols = np.minimum(_grid_position(width, w) // WEIGHT_ONE, w - 1)
    return lambda strip, part=slice(None): channel.take(rows[strip], axis=0).take(cols[part], axis=1)


def _grid_position(n_out: int, n_in: int) -> np.ndarray:
    """Each output pixel centre's texel-space position in whole 1/256ths, rounded half up, exactly."""
    x = np.arange(n_out, dtype=np.int64)
    return (WEIGHT_ONE * (2 * x + 1) * n_in + n_out) // (2 * n_out)


def fwidth(v: np.ndarray) -> np.ndarray:
    """``abs(dFdx(v)) + abs(dFdy(v))`` with fine derivatives over 2x2 pixel quads, as a GPU.

    Works on the last two axes of ``v``: the sum of :func:`_quad_differences`.
    """
    across, down = _quad_differences(v)
    across += down
    return across


#: Each column pair (a, b) of a 2-channel view to (a - b, a - b): the horizontal quad difference in one pass.
_PAIR_DIFFERENCE = np.float32([[1, -1], [1, -1]])


def _quad_differences(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(abs(dFdx(v)), abs(dFdy(v)))`` over the last two axes of ``v``, differences within 2x2
    pixel quads (a lone last row or column pairs with its neighbour)."""
    if v.dtype == np.float32 and v.ndim == 2 and v.shape[0] % 2 == 0 and v.shape[1] % 2 == 0 and v.flags.c_contiguous:
        return _quad_differences_even(v)
    return _quad_difference(v, axis=-1), _quad_difference(v, axis=-2)


def _quad_differences_even(v: np.ndarray, scratch: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_quad_differences` of a float32 (H, W) array with H and W even, with OpenCV (the
    same values, exact): column pairs are the two channels of a 2-channel view, so one
    ``cv2.transform`` writes each pair's difference to both of its pixels; row pairs are the two
    halves of a (H / 2, 2 W) view. ``scratch`` keeps the two arrays from call to call."""
    h, w = v.shape
    buffers = {} if scratch is None else scratch
    across = _reused(buffers, "across", (h, w))
    down = _reused(buffers, "down", (h, w))
    cv2.transform(v.reshape(h, w // 2, 2), _PAIR_DIFFERENCE, dst=across.reshape(h, w // 2, 2))
    np.abs(across, out=across)
    pairs = v.reshape(h // 2, 2 * w)
    both = down.reshape(h // 2, 2 * w)
    cv2.absdiff(pairs[:, w:], pairs[:, :w], dst=both[:, :w])
    both[:, w:] = both[:, :w]
    return across, down


def _quad_difference(v: np.ndarray, axis: int) -> np.ndarray:
    n = v.shape[axis]
    if n < 2:
        return np.zeros_like(v)
    a = np.moveaxis(v, axis, 0)
    out = np.empty_like(a)
    even = n - n % 2
    d = np.abs(a[1:even:2] - a[0:even:2])
    out[0:even:2] = d
    out[1:even:2] = d
    if n % 2:  # a lone last row/column pairs with its neighbour
        out[-1] = np.abs(a[-1] - a[-2])
    return np.moveaxis(out, 0, axis)


def render_cpu(
    image: McdfImage,
    *,
    width: int,
    height: int,
    cutoff: float | None = None,
    background: tuple[int, int, int, int] | None = None,
    outline_colour=None,
    shadow=None,
    palette=None,
    layout: str | None = None,
) -> np.ndarray:
    """Render ``image`` at ``width`` x ``height``.

    Parameters
    ----------
    image : McdfImage
    width, height : int
        Output size in pixels.
    cutoff : float, optional
        Outline cutoff; higher draws thinner lines. Defaults to the file's.
    background : (r, g, b, a) of int, optional
        Composite over this colour; None keeps transparency.
    outline_colour : (r, g, b[, a]) of int or '#rrggbb[aa]', optional
        Draw the outline in this colour instead of the file's (its outline colour indices
        or ``PARM.outline_colour``).
    shadow : (dx, dy, softness, colour), optional
        A drop shadow (or, at offset 0, a glow) under the sprite: offset and softness in
        texels of the fields, ``colour`` as ``outline_colour``. See :func:`resolve_effects`.
    palette : dict, optional
        Palette swaps through the LUT: ``{index or '#rrggbb[aa]': colour}``.
    layout : {'separate', 'paper', 'packed'}, optional
        Draw from the textures of this layout (spec ``#layouts``), decoded as a shader
        reads them; ValueError when the image does not fit it.

    Returns
    -------
    (height, width, 4) ndarray of uint8
        sRGB with straight alpha.
    """
    if layout is not None:
        image = layouts.unpack(layouts.pack(image, layout), source_size=image.source_size)
    p = image.params
    cutoff = p.cutoff if cutoff is None else float(cutoff)
    effects = None
    if outline_colour is not None or shadow is not None or palette is not None:
        effects = resolve_effects(image, outline_colour=outline_colour, shadow=shadow, palette=palette)
    rows_per_strip = strip_rows(width)
    fields = field_numerator_rows(image.region_fields, width, height)  # rows, columns -> their numerators
    # a numerator's value as a field sample in [0, 1] (spec #render-sampling)
    field_unit = np.float32((2.0**24 if fields.dtype == np.float32 else 1.0)
                            / (WEIGHT_ONE * WEIGHT_ONE * np.iinfo(image.region_fields.dtype).max))
    packed = _nearest_strips(_packed(image.region_indices), width, height)  # rows -> their samples
    lut = (image.lut if effects is None else effects.lut).astype(np.float32) / 255.0
    lut[:, :3] *= lut[:, 3:4]  # premultiplied
    tables = _channel_tables(lut)
    from_lut = image.outline_indices is not None and (effects is None or effects.outline_from_lut)
    ink_index = None
    if from_lut:  # each texel's outline colour from the CLUT (spec #chunk-oidx), nearest texel
        ink_index = _nearest_strips(image.outline_indices, width, height)
        ink = None
    else:
        ink = np.array(p.outline_colour if effects is None else effects.outline_colour, np.float32) / 255.0
        ink[:3] *= ink[3]
    corners = stroke_corners = None
    if image.corners is not None:  # spec #chunk-crnr: region corners, and outline corners (1.7)
        corners, stroke_corners = _corner_strips(image, width, height, field_unit)
    o = o_rows = squares = gradient = None
    level = outline_level(p, cutoff)  # where o is drawn: the cutoff, or -k for RelSDF 2
    if image.outline is not None and p.outline_metric == "relsdf3":
        # RelSDF 3: o is already the coverage less 0.5 (the box coverage of the distance from
        # the drawn edge, from the gradient), computed strip by strip in the loop below
        squares = _relsdf3_squares(image.outline)
        gradient = _relsdf3_gradient_taps(squares, width, height)
        o_rows = relsdf3_offset_rows(image.outline, width, height, -level, corners=stroke_corners,
                                     taps=(squares, gradient))
        level = None
    elif image.outline is not None:
        o = outline_samples(image.outline, p, width, height)
        o_rows = _rows_of(o)

    shadow = None if effects is None else effects.shadow
    glow = shadow is not None and shadow[0] == 0 and shadow[1] == 0
    # The glow reuses the sprite's own samples: keep them whole.
    kept = (np.empty((height, width), np.float32), np.empty((height, width), np.uint8),
            np.empty((height, width), np.uint8)) if glow else None
    bg = None
    if background is not None:
        bg = np.array(background, np.float32) / 255.0
        bg[:3] *= bg[3]
    # Without a shadow each strip is finished where it is shaded (over the background, to
    # 8 bits) in one reused buffer: no (4, H, W) float image. A shadow needs the whole image.
    whole = shadow is not None
    colour = np.empty((4, height if whole else min(height, rows_per_strip + 1), width), np.float32)
    result = None if whole else np.empty((height, width, 4), np.uint8)
    # Shading is planar (one (H, W) array per channel, each step the float32 operation the
    # spec writes, so the same pixels as on (H, W, 4) arrays, where numpy runs a slow
    # 4-wide broadcast per pixel) and goes by strips of rows whose temporaries stay in cache.
    # A strip's columns where every pixel is clear (deep in a transparent region, no outline
    # over it) come out as one constant pixel: only the columns between are shaded (_Margins).
    scratch = {}  # the strips' temporaries, reused from strip to strip
    margins = None
    linear = image.outline is not None and p.outline_metric in _LINEAR_METRICS
    if (not whole and kept is None and corners is None and width % 2 == 0 and (o_rows is None or level is None or linear)
            and width >= image.width and height >= image.height and min(image.width, image.height) >= 5):
        margins = _Margins(image.region_fields, image.region_indices, tables[3], width, height, bg,
                           None if o_rows is None else image.outline, level if linear else -outline_level(p, cutoff),
                           (squares, gradient), linear)
    for rows in _strips(height, rows_per_strip):
        if margins is not None:
            span = margins.span(rows)
            if span != (rows, 0, width):  # clear pixels around the strip's others: fill them, shade the rest
                margins.shade(result, rows, span, fields, packed, tables, ink, ink_index, o_rows, level,
                              field_unit, bg)
                continue
        ink_rows = ink
        if ink_index is not None:
            ink_texels = ink_index(rows)
            ink_rows = [cv2.LUT(ink_texels, tables[c]) for c in range(4)]
        o_strip = None if o_rows is None else o_rows(rows)
        strip = colour[:, rows] if whole else colour[:, : rows.stop - rows.start]
        _shade(strip, fields(rows), packed(rows), tables, ink_rows, o_strip,
               level, None if kept is None else tuple(a[rows] for a in kept), field_unit,
               None if corners is None else corners(rows), scratch)
        if not whole:
            if bg is not None:
                _over(strip, bg)
            _straight_rgba8_strip(strip, result[rows], scratch=scratch)
    del fields, packed, corners
    if not whole:
        return result

    if shadow is not None:
        dx, dy, softness, shadow_rgba = shadow
        ink_alpha = None if from_lut else ink[3]  # None: the CLUT alpha of each texel's outline colour
        if glow:  # a glow: the sprite's own samples (RelSDF 3's o is a coverage: sampled again)
            alpha = _sprite_alpha(image, lut[:, 3], ink_alpha, cutoff, width, height, 0.0, 0.0, softness, kept,
                                  None if level is None else o)
        else:
            alpha = _sprite_alpha(image, lut[:, 3], ink_alpha, cutoff, width, height, dx, dy, softness)
        sc = np.array(shadow_rgba, np.float32) / 255.0
        sc[:3] *= sc[3]
        under = 1.0 - colour[3]
        for c in range(4):
            colour[c] += (sc[c] * alpha) * under

    if bg is not None:
        _over(colour, bg)
    return _straight_rgba8_planar(colour)


class _Margins:
    """The clear margins of a render's strips (no shadow, glow or corners; even widths).

    A pixel is clear when, over the 5 x 5 texels around its own (every tap of it and of its
    fwidth neighbours, at magnifications of 1 or more), one field ``k`` is at its maximum and
    the other three at most half of it, and field ``k``'s index is a colour of alpha 0; and,
    for RelSDF 3 outlines, every outline tap is at its maximum (:func:`relsdf3_far_texels`: ``o``
    is exactly -0.5), or, without a background, the outline's coverage is below 1e-6 at every
    pixel of the texel (:func:`_faint_relsdf3`: beyond about a pixel outside the drawn edge, not
    only five half widths out), so that the pixel's alpha, below 2e-6, rounds to 0 and it is
    (0, 0, 0, 0) however its colour is rounded. Field ``k`` then wins (strictly), its numerator is
    flat (fwidth 0) and the gap to the runner-up is at least half a maximum, while the
    runner-up's fwidth is at most a maximum: ``t = box(gap, dx, dy)`` is in ``box``'s flat
    part (the gap is at least ``(dx + dy) / 2``; 1 exactly where ``n`` = 0, else a few float32
    steps below it, see :func:`box_coverage_offset`), the colour ``c2 + (0 - c2) t`` is 0 or
    below 1e-6, the outline's coverage ``clamp(0.5 + o)`` is 0 (or below 1e-6, as above), and
    the pixel's bytes are those of 0, or of the background over 0 (whose straight colour is
    that of an 8-bit one, half a level from any rounding), whatever else its samples say. The columns of a strip left and right
    of its other pixels (from even columns, as fwidth pairs them) are filled with that pixel's
    bytes, and the columns between shaded as a strip of their own, the outline computed for
    those columns alone: every pixel the same bytes as the whole strip's (each step is per
    pixel, fwidth's quads are the same, and the 8-bit conversion divides by alpha = 1 or not
    at all, which is the same). The test is made on texels (each output pixel reads its
    nearest one), so a strip's span comes from its few texel rows, not from its pixels.
    """

    def __init__(self, fields: np.ndarray, indices: np.ndarray, alpha_table: np.ndarray, width: int, height: int,
                 bg, outline: np.ndarray | None = None, level: float | None = None, taps=None,
                 linear: bool = False) -> None:
        # per LUT index, 1 where its colour is transparent (indices past the LUT read 0 too)
        transparent = (alpha_table == 0).view(np.uint8)
        top = int(np.iinfo(fields.dtype).max)
        # OpenCV's compares (0 or 255) and table lookups on the planes (numpy's fancy indexing of
        # the table by a plane of indices took 1.2 of this method's 5 ms at 256 x 256)
        low = [cv2.compare(f, top // 2, cv2.CMP_LE) for f in fields]
        clear = np.zeros(fields.shape[1:], np.uint8)
        for k, (f, i) in enumerate(zip(fields, indices)):
            wins = cv2.bitwise_and(cv2.compare(f, top, cv2.CMP_EQ), cv2.LUT(i, transparent))  # 0 or 1
            for j in range(len(fields)):
                if j != k:
                    cv2.bitwise_and(wins, low[j], dst=wins)
            clear |= cv2.erode(wins, np.ones((5, 5), np.uint8), borderType=cv2.BORDER_REPLICATE)
        if outline is not None and linear:  # DF, SDF, RelSDF: no outline coverage at all (_faint_linear)
            clear &= _faint_linear(outline, width, height, level).view(np.uint8)
        elif outline is not None and bg is None:  # an outline too faint for 8 bits (_faint_relsdf3)
            clear &= _faint_relsdf3(outline, width, height, level, taps).view(np.uint8)
        elif outline is not None:
            clear &= relsdf3_far_texels(outline).view(np.uint8)
        self.occupied = clear ^ np.uint8(1)  # per texel
        h, w = clear.shape
        # each output row's and column's nearest texel (as _sample_nearest), nondecreasing
        self.texel_rows = np.minimum(_grid_position(height, h) // WEIGHT_ONE, h - 1)
        self.texel_cols = np.minimum(_grid_position(width, w) // WEIGHT_ONE, w - 1)
        self.width = width
        blank = np.zeros((4, 2, 2), np.float32)
        if bg is not None:
            _over(blank, bg)
        pixel = np.empty((2, 2, 4), np.uint8)
        _straight_rgba8_strip(blank, pixel)
        self.pixel = pixel[0, 0].view(np.uint32)[0]  # its 4 bytes as one word: fills write words
        self.scratch = {}

    def span(self, rows: slice) -> tuple[slice, int, int] | None:
        """The strip's pixels that are not clear: the even-aligned rows (a slice of ``rows``) and
        columns ``x0, x1`` that hold them, None if none are.

        The rows start on an even row and hold at least 2 (or all of ``rows``), so that fwidth's
        row pairs (and a lone last row's pairing with the one above) are those of the whole strip.
        """
        first, last = self.texel_rows[rows.start], self.texel_rows[rows.stop - 1]
        block = self.occupied[first : last + 1]
        texels = np.flatnonzero(block.any(axis=0))
        if texels.size == 0:
            return None
        x0 = int(np.searchsorted(self.texel_cols, texels[0], "left"))  # the first pixel reading that texel
        x1 = int(np.searchsorted(self.texel_cols, texels[-1], "right"))  # one past the last
        lines = np.flatnonzero(block.any(axis=1))  # the texel rows, likewise
        y0 = max(rows.start, int(np.searchsorted(self.texel_rows, first + lines[0], "left"))) & ~1
        y1 = min((int(np.searchsorted(self.texel_rows, first + lines[-1], "right")) + 1) & ~1, rows.stop)
        if y1 - y0 < 2:  # only where rows end on a lone last row: take its pair too
            y0 = max(rows.start, y1 - 3) & ~1
        return slice(y0, y1), x0 & ~1, min((x1 + 1) & ~1, self.width)

    def shade(self, result, rows, span, fields, packed, tables, ink, ink_index, o_rows, level, field_unit,
              bg) -> None:
        """Strip ``rows`` of ``result``: the clear pixel outside ``span`` (:meth:`span`), the pixels
        inside shaded (``packed``, ``ink_index``, ``o_rows``: the functions of rows (and columns) of the
        render's loop; ``ink`` the outline colour when ``ink_index`` is None)."""
        out = result[rows]
        words = out.view(np.uint32)[..., 0]  # (rows, W): one word a pixel
        if span is None:
            words[...] = self.pixel
            return
        inner, x0, x1 = span
        top, bottom = inner.start - rows.start, inner.stop - rows.start
        words[:top] = self.pixel
        words[bottom:] = self.pixel
        words = words[top:bottom]
        words[:, :x0] = self.pixel
        words[:, x1:] = self.pixel
        n, cols = inner.stop - inner.start, slice(x0, x1)
        strip = _reused(self.scratch, "colour", (4, n, x1 - x0))

        if ink_index is not None:  # the CLUT colours of the pixels' outline colour indices
            texels = ink_index(inner, cols)
            ink = [cv2.LUT(texels, tables[c]) for c in range(4)]
        _shade(strip, fields(inner, cols), packed(inner, cols), tables, ink,
               None if o_rows is None else o_rows(inner, cols), level, None, field_unit, None, self.scratch)
        if bg is not None:
            _over(strip, bg)
        _straight_rgba8_strip(strip, out[top:bottom, cols], scratch=self.scratch)


#: The texels around a pixel's nearest one that hold its bicubic taps and its bilinear ones (5 x 5,
#: at magnifications of 1 or more).
_TAPS5 = np.ones((5, 5), np.uint8)
#: Catmull-Rom's negative weights sum to at most (a - a^2) / 2 <= 1/8 along an axis, so over the
#: 4 x 4 taps to at most 2 (1/8) (9/8): a bicubic sample is at least min - this (max - min).
_CUBIC_UNDERSHOOT = 0.28125


#: Outline metrics sampled bilinearly, whose coverage is ``clamp(0.5 + (o - c) / fwidth(o))``.
_LINEAR_METRICS = ("df", "sdf", "relsdf")


def _rows_of(samples: np.ndarray):
    """The function of a row slice and a column slice that :class:`_Margins` and the strips take."""
    return lambda rows, cols=slice(None): samples[rows, cols]


def _faint_linear(channel: np.ndarray, width: int, height: int, cutoff: float) -> np.ndarray:
    """The texels of a DF, SDF or RelSDF outline whose every output pixel (reading it as its nearest
    texel, magnification >= 1) has an outline coverage of exactly 0 at cutoff ``c``: (h, w) bool.

    A pixel's bilinear sample ``o`` is a convex combination of its 3 x 3 texels, and each of its
    quad differences spans at most ``z = w / W + 1/256`` texels of a piecewise linear sample whose
    slopes are at most the largest texel step ``S`` of the 5 x 5 texels, so ``fwidth(o) <= z_x
    S_x + z_y S_y``. Where ``c - max(o)`` is at least half that (1 % and 1e-5 more for rounding),
    ``0.5 + (o - c) / max(fwidth, 1e-6)`` is below 0 and the clamp makes the coverage 0: the
    outline's blend leaves the colour as it is, with or without a background.
    """
    h, w = channel.shape
    scale = np.float32(1.0 / np.iinfo(channel.dtype).max)
    zx, zy = np.float32(w / width + 1 / 256), np.float32(h / height + 1 / 256)
    reach = np.zeros((h, w), np.float32)
    for z, axis in ((zx, 1), (zy, 0)):  # |t[i + 1] - t[i]| (0 past the last), the largest over 5 x 5
        step = np.zeros((h, w), channel.dtype)
        if axis == 1:
            cv2.absdiff(channel[:, 1:], channel[:, :-1], dst=step[:, :-1])
        else:
            cv2.absdiff(channel[1:], channel[:-1], dst=step[:-1])
        reach += z * cv2.dilate(step, _TAPS5, borderType=cv2.BORDER_REPLICATE).astype(np.float32)
    top = cv2.dilate(channel, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE).astype(np.float32)
    return np.float32(cutoff) - top * scale >= np.float32(0.505) * reach * scale + np.float32(1e-5)


def _faint_relsdf3(channel: np.ndarray, width: int, height: int, k: float, taps=None) -> np.ndarray:
    """The RelSDF 3 texels whose every output pixel (reading it as its nearest texel,
    magnification >= 1, no outline corners) has an outline coverage below 1e-6: (h, w) bool.

    A pixel's bicubic taps lie in the 5 x 5 texels around its nearest one, so ``N >= min -
    0.28125 (max - min)`` of their squared taps (:data:`_CUBIC_UNDERSHOOT`; 1e-3 less for
    float32's rounding) and ``x = sqrt(N)`` is at least the root of that; its gradient samples
    are convex combinations of the 3 x 3 gradient taps, so ``(|gx| + |gy|) / 2`` is at most the
    half sum of their largest magnitudes. Where ``x > k`` and ``-d = 2 (x - k) x`` exceeds that
    (1 % and 1e-3 more for rounding), ``box`` is in its flat part: the offset is -0.5 plus a few
    float32 steps, the coverage ``0.5 + offset`` below 1e-6. Includes :func:`relsdf3_far_texels`.
    ``taps``: ``(q, (du, dv))`` of :func:`_relsdf3_squares` and :func:`_relsdf3_gradient_taps`,
    if the caller has them.
    """
    if taps is None or taps[0] is None:
        q = _relsdf3_squares(channel)
        taps = q, _relsdf3_gradient_taps(q, width, height)
    q, (du, dv) = taps
    low = cv2.erode(q, _TAPS5, borderType=cv2.BORDER_REPLICATE)
    high = cv2.dilate(q, _TAPS5, borderType=cv2.BORDER_REPLICATE)
    x = np.sqrt(np.maximum(low - np.float32(_CUBIC_UNDERSHOOT) * (high - low) - np.float32(1e-3), 0))
    slope = (cv2.dilate(np.abs(du), _TAPS5, borderType=cv2.BORDER_REPLICATE)
             + cv2.dilate(np.abs(dv), _TAPS5, borderType=cv2.BORDER_REPLICATE)) * np.float32(0.5)
    k = np.float32(k)
    return (x > k) & (2 * (x - k) * x >= np.float32(1.01) * slope + np.float32(1e-3))


def _over(colour: np.ndarray, bg: np.ndarray) -> None:
    """Premultiplied (4, rows, W) ``colour`` over the premultiplied colour ``bg``, in place."""
    under = 1.0 - colour[3]
    for c in range(4):
        colour[c] += bg[c] * under


#: Output rows shaded at a time at 1024 px wide. A strip's temporaries (some 40 planes) outgrow
#: a core's 1 MiB L2 at any height that keeps Python's per-strip overhead small, and since the
#: clear margins shade strips about half as wide, 64 rows ran 10-15 % faster than 32 (and as
#: fast as 48 or 80) on the OpenMoji at 1024.
STRIP_ROWS = 64
#: Pixels a strip holds at any width (:func:`strip_rows`): narrower images take more rows, so
#: that a 256-pixel-wide render (the encoder's fit) does not pay Python's overhead 4 times over.
STRIP_PIXELS = STRIP_ROWS * 1024
#: ... but at most this many rows: the clear margins skip a strip's clear rows and columns, and
#: shorter strips have more of them (the OpenMoji's fit at 256: 2 strips of 128 rows ran 0.87x
#: the time of one of 256, and as fast as 4 of 64).
STRIP_ROWS_MAX = 128


def strip_rows(width: int) -> int:
    """Rows of a strip for images ``width`` pixels wide: :data:`STRIP_PIXELS` pixels (at most
    :data:`STRIP_ROWS_MAX` rows), an even number, at least 2."""
    return max(2, min(STRIP_PIXELS // max(width, 1), STRIP_ROWS_MAX) // 2 * 2)


def _strips(height: int, rows: int = STRIP_ROWS):
    """Row slices of at most ``rows`` rows (even), starting on even rows (fwidth pairs rows 2k, 2k + 1).

    A lone last row pairs with the one above it, so it joins the strip before.
    """
    starts = list(range(0, height, rows))
    if len(starts) > 1 and height - starts[-1] == 1:
        starts.pop()
    for i, start in enumerate(starts):
        yield slice(start, starts[i + 1] if i + 1 < len(starts) else height)


def _reused(scratch: dict, key: str, shape: tuple[int, ...], dtype=np.float32) -> np.ndarray:
    """An array of ``shape`` (float32 unless ``dtype``) kept in ``scratch[key]`` from call to call,
    grown when too small: strips of changing sizes (the last one, clear margins) reuse one block
    of memory, which stays in cache. The views of each shape are kept too (a strip asks for
    dozens of arrays, mostly of the shapes it asked for before)."""
    entry = scratch.get(key)
    if entry is not None:
        view = entry[1].get(shape)
        if view is not None:
            return view
    size = math.prod(shape)
    if entry is None or entry[0].size < size or entry[0].dtype != dtype:
        entry = scratch[key] = (np.empty(size, dtype), {})
    view = entry[1][shape] = entry[0][:size].reshape(shape)
    return view


def _shade(out, fields, packed, tables, ink, o, cutoff, kept=None, field_unit=None, corners=None,
           scratch: dict | None = None) -> None:
    """Premultiplied colour of a strip of pixels into ``out`` (4, rows, W): regions, then outline.

    ``fields`` are the strip's bilinear numerators (:func:`field_numerators`); ``ink`` is the
    outline colour, per channel a scalar or a (rows, W) array; ``kept``, when given, receives
    the strip's (gap, i1, i2) for the glow, the gap in field units (``field_unit`` each);
    ``corners``, the strip's two corner samples ``P`` in numerator units (spec #chunk-crnr);
    ``scratch``, a dict that keeps the temporaries from strip to strip.
    """
    if out.shape[1:] == (1, 1):  # OpenCV takes a (1, 1) array for a scalar
        _shade_lone_pixel(out, fields, packed, tables, ink, o, cutoff, kept, field_unit, corners)
        return
    buffers = {} if scratch is None else scratch
    gap, i1, i2, first_lower, unit, code1, code2 = _first_two(fields, packed, slots=True, scratch=buffers)
    if corners is not None:
        _shade_corners(out, gap, i1, i2, first_lower, unit, _ramp_axes(fields, code1, code2, buffers), tables,
                       corners)
        _shade_outline(out, o, cutoff, ink)
        if kept is not None:
            kept[0][...], kept[1][...], kept[2][...] = gap * field_unit, i1, i2
        return
    # The ramp is the box coverage of the pixel by the boundary (gap = 0), whose change over a
    # pixel along x and y is that of the two chosen fields: the quad differences of each field's
    # own numerators (continuous everywhere, unlike f1 - f2, whose slots change from pixel to
    # pixel), summed for the two slots this pixel chose. Numerators are whole numbers of units,
    # so the sums are 0 or at least 1 unit (spec #render-shading). The float32 steps are the
    # spec's, one IEEE operation each; OpenCV's run them in place, about twice as fast as
    # numpy's on these strips. gap >= 0: box_coverage_offset's sign steps are skipped.
    dx, dy = _ramp_axes(fields, code1, code2, buffers)
    t = box_coverage_offset(gap, dx, dy, out=dx, least=float(unit), scratch=buffers.setdefault("box", {}),
                            signed=False, nonnegative=True)
    np.add(t, _HALF, out=t)  # in [0, 1]: box_coverage_offset is within +-0.5
    c1, c2 = _reused(buffers, "c1", t.shape), _reused(buffers, "c2", t.shape)
    for c in range(4):  # c2 + (c1 - c2) t
        cv2.LUT(i1, tables[c], dst=c1)
        cv2.LUT(i2, tables[c], dst=c2)
        cv2.add(c2, cv2.multiply(cv2.subtract(c1, c2, dst=c1), t, dst=c1), dst=out[c])
    if kept is not None:
        kept[0][...], kept[1][...], kept[2][...] = gap * field_unit, i1, i2
    _shade_outline(out, o, cutoff, ink, c1)


def _shade_outline(out, o, cutoff, ink, scratch=None) -> None:
    """The outline over a strip's colours ``out`` (4, rows, W), in place (spec #render-shading).

    ``cutoff`` None: ``o`` is the coverage less 0.5 (RelSDF 3: :func:`relsdf3_offset_rows`), and
    the coverage is ``clamp(0.5 + o)``; else ``clamp(0.5 + (o - cutoff) / fwidth(o))``.
    """
    if o is None:
        return
    c1 = np.empty_like(o) if scratch is None else scratch
    if cutoff is None:
        # o is a box coverage less 0.5 (box_coverage_offset), within +-0.5: no clamp needed
        coverage = np.add(o, _HALF)
    else:
        coverage = fwidth(o)
        cv2.max(coverage, 1e-6, dst=coverage)
        cv2.divide(cv2.subtract(o, float(cutoff), dst=c1), coverage, dst=coverage)
        _clamp_unit(cv2.add(coverage, 0.5, dst=coverage))
    for c in range(4):  # out + (ink - out) coverage
        cv2.subtract(ink[c] if np.ndim(ink[c]) else float(ink[c]), out[c], dst=c1)
        cv2.add(out[c], cv2.multiply(c1, coverage, dst=c1), dst=out[c])


def _corner_strips(image: McdfImage, width: int, height: int, field_unit):
    """The corner channels' samples by strips (spec #chunk-crnr): two functions of a row slice,
    the region corners' ``(P1, P2)`` in numerator units and the outline corners' ``(X1, X2)``
    (``f / w``; None for a file without a RelSDF 3 outline).

    In a RelSDF 3 file a pixel whose nearest outline sample is below its maximum (outline mode,
    version 1.7) reads the bilinear corner samples ``K`` as outline corners, ``X = (R + 1) K - 1``,
    and its region colour takes ``S`` as it is; any other pixel reads them as region corners,
    ``P = 2 K - 1``, and its outline ``f / w`` as it is. The other reading gets ``(+inf, -inf)``,
    whose median with anything is that thing."""
    k = [_sample_linear(c, width, height, 255.0) for c in image.corners]
    mode = None
    if image.outline is not None and image.params.outline_metric == "relsdf3":
        from mcdf.plugins.corners import outline_mode

        mode = _nearest_strips(outline_mode(image.outline).view(np.uint8), width, height)
    inf = np.float32(np.inf)
    scale = np.float32(2.0) / field_unit
    offset = np.float32(1.0) / field_unit

    def region(strip: slice):
        p1, p2 = (c[strip] * scale - offset for c in k)
        if mode is not None:
            stroke = mode(strip).view(bool)
            p1[stroke], p2[stroke] = inf, -inf
        return p1, p2

    if mode is None:
        return region, None
    stretch, one = np.float32(RELSDF3_RANGE + 1.0), np.float32(1.0)

    def stroke(strip: slice):
        x1, x2 = (c[strip] * stretch - one for c in k)
        other = mode(strip) == 0
        x1[other], x2[other] = inf, -inf
        return x1, x2

    return region, _StrokeCorners(stroke)


class _StrokeCorners:
    """Outline corners for :func:`relsdf3_offset_rows` (spec #chunk-crnr, version 1.7).

    :meth:`median` turns a strip's ``f / w`` into ``X = median(X1, X2, x)``; :meth:`ramped`
    wraps the coverage function so that where ``X`` is an edge's pseudo-distance (not ``x``)
    the coverage is ``box(k - X, dFdx(X), dFdy(X))``: ``X`` is linear there, while the rounded
    field, whose gradient the other pixels use, is steeper near a tip."""

    def __init__(self, samples):
        self.samples = samples  # a strip's (X1, X2)
        self.last = None

    def median(self, x: np.ndarray, strip: slice) -> None:
        x1, x2 = self.samples(strip)
        sharp = np.maximum(np.minimum(x1, x2), np.minimum(np.maximum(x1, x2), x))
        self.last = (sharp, sharp != x)
        np.copyto(x, sharp)

    def ramped(self, rows, k):
        k = np.float32(k)

        def distance(strip: slice) -> np.ndarray:
            d = rows(strip)
            sharp, moved = self.last
            if moved.any():
                dx, dy = _quad_differences(sharp)
                ramp = box_coverage_offset(np.subtract(k, sharp), dx, dy, out=dx, signed=False)
                d[moved] = ramp[moved]
            return d

        return distance


def _shade_corners(out, gap, i1, i2, first_lower, unit, axes, tables, corners) -> None:
    """The region colours of a strip with corner channels (spec #chunk-crnr), into ``out``.

    ``S = N[lo] - N[hi]`` (lo, hi: the lower and higher of the two slots), ``M =
    median(P1, P2, S)``, ``t = box(M, dx, dy, unit)`` the weight of the lower slot's colour,
    ``axes = (dx, dy)`` (:func:`_ramp_axes`). With neutral corner samples (P1 = 1, P2 = -1)
    M = S, the rule without corners.
    """
    s = _negated_where(gap, ~first_lower)  # positive towards the lower slot
    p1, p2 = corners
    m = np.maximum(np.minimum(p1, p2), np.minimum(np.maximum(p1, p2), s))
    t = box_coverage_offset(m, *axes, least=float(unit), signed=False) + np.float32(0.5)
    lower = np.where(first_lower, i1, i2)
    higher = np.where(first_lower, i2, i1)
    for c in range(4):
        c_hi = cv2.LUT(higher, tables[c])
        np.add(c_hi, (cv2.LUT(lower, tables[c]) - c_hi) * t, out=out[c])


def _ramp_axes(fields: np.ndarray, code1: np.ndarray, code2: np.ndarray,
               scratch: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(|dFdx(N_s1)| + |dFdx(N_s2)|, |dFdy(N_s1)| + |dFdy(N_s2)|)`` per pixel (spec
    #render-shading): the two chosen fields' change over a pixel along x and along y, float32
    in numerator units.

    ``fields`` are a strip's (4, rows, W) numerators; ``code1``, ``code2`` the uint8 codes
    ``3 - s`` of :func:`_first_two`. The quad differences are taken of each of the four fields,
    then each pixel adds the two it chose (exact integers for u8 fields; u16 ones in int64, then
    float32): the first's and the second's are gathered by masked copies (each pixel has one of
    each), then added, ``a + b``, the same sum in either order. Their sum is :func:`fwidth`'s
    ``fwidth(N_s1) + fwidth(N_s2)``. ``scratch`` keeps the arrays from call to call.
    """
    buffers = {} if scratch is None else scratch
    n, rows, w = fields.shape
    if fields.dtype == np.float32 and rows % 2 == 0 and w % 2 == 0 and rows * w > 1:
        # the four fields stacked as one image: its row pairs and column pairs are each field's
        across, down = _quad_differences_even(fields.reshape(n * rows, w), buffers)
        across, down = across.reshape(n, rows, w), down.reshape(n, rows, w)
    else:
        wide = [f if fields.dtype == np.float32 else f.astype(np.int64) for f in fields]
        across = [_quad_difference(f, -1).astype(np.float32, copy=False) for f in wide]
        down = [_quad_difference(f, -2).astype(np.float32, copy=False) for f in wide]
    plane = code1.shape
    mask = _reused(buffers, "mask", plane, np.uint8)
    dx, dy = _reused(buffers, "dx", plane), _reused(buffers, "dy", plane)
    dx2, dy2 = _reused(buffers, "dx2", plane), _reused(buffers, "dy2", plane)
    for k in range(n):
        cv2.compare(code1, 3 - k, cv2.CMP_EQ, dst=mask)
        cv2.copyTo(across[k], mask, dx)
        cv2.copyTo(down[k], mask, dy)
        cv2.compare(code2, 3 - k, cv2.CMP_EQ, dst=mask)
        cv2.copyTo(across[k], mask, dx2)
        cv2.copyTo(down[k], mask, dy2)
    cv2.add(dx, dx2, dst=dx)
    cv2.add(dy, dy2, dst=dy)
    return dx, dy


def _shade_lone_pixel(out, fields, packed, tables, ink, o, cutoff, kept, field_unit, corners=None) -> None:
    """:func:`_shade` of a 1 x 1 strip as a 1 x 2 strip of the pixel twice (its fwidth stays 0)."""
    def twice(a):
        return None if a is None else np.repeat(a, 2, axis=-1)

    wide = np.empty((4, 1, 2), np.float32)
    wide_kept = None if kept is None else tuple(np.empty((1, 2), a.dtype) for a in kept)
    _shade(wide, twice(fields), twice(packed), tables, [v if np.ndim(v) == 0 else twice(v) for v in ink],
           twice(o), cutoff, wide_kept, field_unit, twice(corners))
    out[...] = wide[..., :1]
    for a, b in zip(kept or (), wide_kept or ()):
        a[...] = b[..., :1]


def _clamp_unit(v: np.ndarray) -> np.ndarray:
    """``clamp(v, 0, 1)`` in place."""
    return cv2.min(cv2.max(v, 0.0, dst=v), 1.0, dst=v)


def _negated_where(v: np.ndarray, negate: np.ndarray) -> np.ndarray:
    """``np.where(negate, -v, v)`` for float32 ``v`` >= 0 (or +-0), by setting the sign bit: several times faster."""
    bits = negate.view(np.uint8).astype(np.uint32)
    bits <<= np.uint32(31)
    bits |= v.view(np.uint32)
    return bits.view(np.float32)


#: Bilinear weights are whole multiples of 1 / WEIGHT_ONE along each axis (spec #render-sampling).
WEIGHT_ONE = 256


def _axis_taps(n_out: int, n_in: int):
    """Per output pixel along one axis: its two bilinear taps (clamped to the edge) and the
    second's weight in 1/256, exactly as spec #render-sampling computes them, in integers.

    ``U = floor((256 (2x + 1) n_in + n_out) / (2 n_out)) - 128`` is the pixel centre's texel
    position less half a texel, rounded to the nearest 1/256 (halves up).
    """
    u = _grid_position(n_out, n_in) - WEIGHT_ONE // 2
    i0 = u // WEIGHT_ONE
    weight = (u - i0 * WEIGHT_ONE).astype(np.uint32)
    return np.clip(i0, 0, n_in - 1), np.clip(i0 + 1, 0, n_in - 1), weight


def _on_grid(n_out: int, n_in: int) -> bool:
    """Whether every pixel centre along this axis lies exactly on the 1/256 texel grid (power-of-two zooms, for one)."""
    x = np.arange(n_out, dtype=np.int64)
    return bool(np.all((WEIGHT_ONE * (2 * x + 1) * n_in) % (2 * n_out) == 0))


def field_numerators(fields: np.ndarray, width: int, height: int) -> np.ndarray:
    """Bilinear numerators of the (4, h, w) region fields at the output pixel centres, (4, H, W).

    ``N = sum of wx * wy * q`` over the four taps, with integer weights (``wx + wx' = 256``):
    exact integers, ``N / (65536 (2^bits - 1))`` being the field sample (spec
    #render-sampling). For u8 fields (N < 2^24) float32 ``N / 2^24``, exact; for u16 the
    uint64 N. Two separable passes, each exact.
    """
    h, w = fields.shape[-2:]
    if fields.dtype == np.uint8 and _on_grid(width, w) and _on_grid(height, h):
        # Every weight is already a whole 1/256th and every product and sum an integer below
        # 2^24: OpenCV's float32 bilinear filter (GPU-style, clamp-to-edge) is then exact.
        out = np.empty((len(fields), height, width), np.float32)
        for k, f in enumerate(fields):
            _sample_linear(f, width, height, float(WEIGHT_ONE), out=out[k])
        return out
    c0, c1, a = _axis_taps(width, w)
    r0, r1, b = _axis_taps(height, h)
    wide = np.uint64 if fields.dtype.itemsize > 1 else np.uint32
    q = fields.astype(np.uint32)
    # across the row: (256 - a) q[i0] + a q[i1] < 2^24, exact in uint32
    across = q[:, :, c0] * (np.uint32(WEIGHT_ONE) - a) + q[:, :, c1] * a
    if wide is np.uint64:
        across = across.astype(np.uint64)
    out = np.empty((len(fields), height, width), wide)
    b = b.astype(wide)[:, None]
    nb = wide(WEIGHT_ONE) - b
    for k in range(len(fields)):
        np.add(across[k].take(r0, axis=0) * nb, across[k].take(r1, axis=0) * b, out=out[k])
    if wide is np.uint32:  # N < 2^24: exactly N / 2^24 in float32
        return out.astype(np.float32) * np.float32(2.0**-24)
    return out


def field_numerator_rows(fields: np.ndarray, width: int, height: int):
    """:func:`field_numerators` by blocks: a function of a row slice (and a column slice) giving
    those pixels' numerators, (4, rows, columns), the same values (C-contiguous for a column
    slice; in an array the next call may reuse); ``.dtype`` the numerators' type.

    u8 fields at whole power-of-two magnifications (every weight a whole 1/256th, every sum an
    integer below 2^24: OpenCV's float32 filter is exact there, whatever order or vector width it
    adds in) are filtered block by block, from the texels under the block and one more on each
    side, so that no tap is clamped that the whole image does not clamp: only the pixels drawn
    are computed (not the clear margins), right before they are shaded. Other sizes take the
    whole image's numerators once and slice them.
    """
    h, w = fields.shape[-2:]
    if not (fields.dtype == np.uint8 and width % w == 0 and height % h == 0
            and _on_grid(width, w) and _on_grid(height, h)):
        whole = field_numerators(fields, width, height)

        def sliced(rows: slice, cols: slice = slice(None)) -> np.ndarray:
            return whole[:, rows] if cols == slice(None) else np.ascontiguousarray(whole[:, rows, cols])

        sliced.dtype = whole.dtype
        return sliced
    kx, ky = width // w, height // h
    # as _sample_linear, in one pass: each u8 value made float32, then times 2^-8 (both exact)
    data = [np.multiply(f, np.float32(1.0 / WEIGHT_ONE), dtype=np.float32) for f in fields]
    buffer = {}

    def texels(start: int, stop: int, k: int, n: int) -> tuple[int, int]:
        # output pixels start..stop-1 tap texels (p + 0.5) / k - 0.5 and one up: within these
        return max(0, start // k - 1), min(n, (stop - 1) // k + 2)

    def block(rows: slice, cols: slice = slice(None)) -> np.ndarray:
        y0, y1, _ = rows.indices(height)
        x0, x1, _ = cols.indices(width)
        t0, t1 = texels(y0, y1, ky, h)
        c0, c1 = texels(x0, x1, kx, w)
        out = _reused(buffer, "numerators", (len(fields), y1 - y0, x1 - x0))
        for k, f in enumerate(data):
            sampled = cv2.resize(f[t0:t1, c0:c1], ((c1 - c0) * kx, (t1 - t0) * ky), interpolation=cv2.INTER_LINEAR)
            out[k] = sampled[y0 - t0 * ky : y1 - t0 * ky, x0 - c0 * kx : x1 - c0 * kx]
        return out

    block.dtype = np.dtype(np.float32)
    return block


def _packed(indices: np.ndarray) -> np.ndarray:
    """(4, h, w) uint8 index channels as one (h, w) uint32 per texel: channel k in byte 3 - k.

    So that a pixel's index for field slot ``3 - k`` (see :func:`_first_two`) is
    ``packed >> (8 * slot) & 255``, with one nearest-texel lookup for all four.
    """
    interleaved = cv2.merge(list(indices[::-1])) if len(indices) == 4 and indices.shape[1:] != (1, 1) else \
        np.ascontiguousarray(indices[::-1].transpose(1, 2, 0))  # cv2.merge: the same bytes, faster
    return interleaved.view("<u4")[..., 0].astype(np.uint32, copy=False)


def _first_two(numerators: np.ndarray, packed: np.ndarray, *, slots: bool = False, scratch: dict | None = None):
    """The two largest of four bilinear numerators (:func:`field_numerators`), ties to the lower slot.

    ``key << 2 | (3 - k)`` orders by numerator, ties to the lower slot, exactly as spec
    #render-shading selects (the key: N itself, or for u8 fields the bits of the float32
    ``N / 2^24``, which order as N does), and the largest and second largest of the four keys
    take 6 max/min operations. No rounding anywhere: nothing can flip a tie. ``scratch``, a
    dict that keeps the arrays from call to call (the results are then overwritten by the next
    call with it).

    Returns
    -------
    gap : (H, W) float32
        ``N[s1] - N[s2]`` in units of ``unit`` (exact for u8 fields).
    i1, i2 : (H, W) uint8
        Their LUT indices, from ``packed`` (:func:`_packed`, sampled).
    first_lower : (H, W) bool
        Whether s1 is lower than s2.
    unit : float32
        One numerator unit in ``gap``'s scale.
    code1, code2 : (H, W) uint8
        Only with ``slots``: ``3 - s`` of the largest and second largest slot (0-based ``s``).
    """
    floating = numerators.dtype == np.float32
    kind = np.uint32 if floating else np.uint64
    buffers = {} if scratch is None else scratch
    plane = numerators.shape[1:]
    keys = _reused(buffers, "keys", numerators.shape, kind)
    np.left_shift(numerators.view(np.uint32) if floating else numerators, kind(2), out=keys)
    np.bitwise_or(keys[:3], _SLOT_CODES[:3].astype(kind, copy=False), out=keys[:3])  # plane 3's code is 0
    k0, k1, k2, k3 = keys  # the tournament, in place: (k0, k1) -> (lo1, hi2), k3 -> first
    hi1 = np.maximum(k0, k1, out=_reused(buffers, "hi1", plane, kind))
    lo1 = np.minimum(k0, k1, out=k0)
    hi2 = np.maximum(k2, k3, out=k1)
    lo2 = np.minimum(k2, k3, out=k2)
    first = np.maximum(hi1, hi2, out=k3)
    second = np.minimum(hi1, hi2, out=hi1)
    np.maximum(second, np.maximum(lo1, lo2, out=lo1), out=second)
    code1 = np.bitwise_and(first, kind(3), out=_reused(buffers, "code1", plane, np.uint8), casting="unsafe")
    code2 = np.bitwise_and(second, kind(3), out=_reused(buffers, "code2", plane, np.uint8), casting="unsafe")

    def index(code, key):  # byte `code` of packed: the cast to uint8 keeps the low byte (modulo 256)
        shift = np.left_shift(code, np.uint8(3), out=_reused(buffers, "shift", plane, np.uint8))
        return np.right_shift(packed, shift, out=_reused(buffers, key, plane, np.uint8), casting="unsafe")

    i1, i2 = index(code1, "i1"), index(code2, "i2")
    gap = _reused(buffers, "gap", plane)
    if floating:  # multiples of 2^-24 below 1: their difference is exact
        first >>= kind(2)
        second >>= kind(2)
        np.subtract(first.view(np.float32), second.view(np.float32), out=gap)
        unit = np.float32(2.0**-24)
    else:
        first >>= kind(2)
        second >>= kind(2)
        np.subtract(first, second, out=gap, casting="unsafe")
        unit = np.float32(1.0)
    first_lower = np.greater(code1, code2, out=_reused(buffers, "lower", plane, bool))
    if slots:
        return gap, i1, i2, first_lower, unit, code1, code2
    return gap, i1, i2, first_lower, unit


#: Plane k of the keys of :func:`_first_two` carries 3 - k in its two low bits.
_SLOT_CODES = np.array([3, 2, 1, 0], np.uint32)[:, None, None]


def _channel_tables(lut: np.ndarray) -> np.ndarray:
    """(4, 256) float32: each channel of the (N, 4) LUT as a cv2.LUT table."""
    tables = np.zeros((4, 256), np.float32)
    tables[:, : len(lut)] = lut.T
    return tables


def _straight_rgba8_planar(colour: np.ndarray) -> np.ndarray:
    """:func:`to_straight_rgba8` of a planar (4, H, W) premultiplied image (overwritten), to (H, W, 4) uint8."""
    _, height, width = colour.shape
    if height == width == 1:  # OpenCV takes a (1, 1) array for a scalar: convert the pixel twice
        return _straight_rgba8_planar(np.repeat(colour, 2, axis=-1))[:, :1]
    opaque = colour[3].min() >= 1.0  # over a background: nothing to divide
    out = np.empty((height, width, 4), np.uint8)
    for rows in _strips(height, strip_rows(width)):
        _straight_rgba8_strip(colour[:, rows], out[rows], opaque)
    return out


def _straight_rgba8_strip(colour: np.ndarray, out: np.ndarray, opaque: bool | None = None,
                          scratch: dict | None = None) -> None:
    """:func:`_straight_rgba8_planar` of a (4, rows, W) strip (overwritten) into ``out`` (rows, W, 4).

    ``opaque`` None: whether the strip's alpha is all 1. Where it is, the division by alpha
    changes nothing, so a strip may decide alone as long as no alpha exceeds 1 (true of
    :func:`_shade`'s blends, ``a + (b - a) t`` of values in [0, 1] with t in [0, 1], and of
    compositing over a background: rounded to nearest, neither passes 1). ``scratch``, a dict
    that keeps the temporaries from strip to strip.
    """
    if colour.shape[1:] == (1, 1):  # OpenCV takes a (1, 1) array for a scalar
        out[...] = _straight_rgba8_planar(colour.copy())
        return
    if opaque is None:
        opaque = colour[3].min() >= 1.0
    buffers = {} if scratch is None else scratch
    alpha = colour[3]
    if not opaque:
        # Alpha below 2^-20 rounds to 0, and such pixels become (0, 0, 0, 0) below: the
        # floor only keeps x / 0 out of the division.
        divisor = cv2.max(alpha, 2.0**-20, dst=_reused(buffers, "divisor", alpha.shape))
    planes = []
    for c in range(4):  # alpha last: the colour channels divide by it first
        value = colour[c]
        if c < 3 and not opaque:
            cv2.divide(value, divisor, dst=value)
        # v * 255 + 0.5, two float32 operations (numpy's are the faster with a scalar here)
        np.add(np.multiply(value, _F255, out=value), _HALF, out=value)
        # premultiplied colours lie in [0, alpha], so value > 0 and the cast after the
        # upper clamp is floor(clamp(value)) (np.clip into uint8 runs 3x slower)
        cv2.min(value, 255.0, dst=value)
        plane = _reused(buffers, f"plane{c}", value.shape, np.uint8)
        np.copyto(plane, value, casting="unsafe")
        planes.append(plane)
    if not opaque:  # a pixel whose alpha rounds to 0 is (0, 0, 0, 0) (spec #render-shading)
        seen = cv2.compare(planes[3], 0, cv2.CMP_NE, dst=_reused(buffers, "seen", alpha.shape, np.uint8))
        for plane in planes[:3]:  # 255 where alpha > 0
            cv2.bitwise_and(plane, seen, dst=plane)
    if cv2.merge(planes, dst=out) is not out:  # OpenCV wrote elsewhere
        out[...] = cv2.merge(planes)


_F255, _HALF = np.float32(255.0), np.float32(0.5)


def top_two(fields, *payloads):
    """Per pixel, the largest and second largest of four fields, each with its payload values.

    A comparison tournament (ties go to the lower ID), as a shader would write it.

    Parameters
    ----------
    fields : (4, H, W) array
    payloads : (4, H, W) arrays
        Values that travel with their field (LUT indices, derivative widths).

    Returns
    -------
    (f1, *p1), (f2, *p2)
        The largest and second largest field, f1 >= f2, and their payloads.
    """
    a, b, c, d = fields
    ab, cd = a >= b, c >= d
    hi1, lo1 = np.where(ab, a, b), np.where(ab, b, a)
    hi2, lo2 = np.where(cd, c, d), np.where(cd, d, c)
    first = hi1 >= hi2
    run1 = lo1 >= hi2  # pair 1 won: its runner-up vs pair 2's winner
    run2 = lo2 > hi1  # pair 2 won: its runner-up vs pair 1's winner

    def pick(v):
        vh1, vl1 = np.where(ab, v[0], v[1]), np.where(ab, v[1], v[0])
        vh2, vl2 = np.where(cd, v[2], v[3]), np.where(cd, v[3], v[2])
        best = np.where(first, vh1, vh2)
        second = np.where(first, np.where(run1, vl1, vh2), np.where(run2, vl2, vh1))
        return best, second

    picked = [pick(v) for v in (fields, *payloads)]
    return tuple(p[0] for p in picked), tuple(p[1] for p in picked)


def to_straight_rgba8(premultiplied: np.ndarray) -> np.ndarray:
    """Premultiplied float RGBA in [0, 1] to straight-alpha uint8 (round half up)."""
    alpha = premultiplied[..., 3:4]
    if alpha.min() >= 1.0:  # opaque (over a background): nothing to divide
        rgb = premultiplied[..., :3]
    else:
        rgb = np.divide(premultiplied[..., :3], alpha, out=np.zeros_like(premultiplied[..., :3]), where=alpha > 0)
    out = np.empty(premultiplied.shape, np.uint8)
    np.clip(rgb * 255.0 + 0.5, 0, 255, out=out[..., :3], casting="unsafe")
    np.clip(alpha * 255.0 + 0.5, 0, 255, out=out[..., 3:4], casting="unsafe")
    out[out[..., 3] == 0] = 0  # alpha 0 is (0, 0, 0, 0) (spec #render-shading)
    return out


# Effects are checked by mcdf.effects (shared with the GL renderer); named here for callers.
from mcdf.effects import Effects, resolve_effects  # noqa: E402,F401


def _sprite_alpha(image, lut_alpha, ink_alpha, cutoff, width, height, dx, dy, softness, regions=None, o=None):
    """The shadow's alpha: max(region alpha, outline coverage x ink alpha) at pixel centres shifted
    by (dx, dy) texels, each ramped over ``softness`` texels (at least one pixel).

    ``regions`` (gap, i1, i2) and ``o`` may be given when they are the sprite's own
    samples (no shift).
    """
    cols, rows = _shifted_axis(width, image.width, dx), _shifted_axis(height, image.height, dy)
    if regions is None:
        field_max = float(np.iinfo(image.region_fields.dtype).max)
        fields = np.stack([_sample_linear_at(f, cols, rows, field_max) for f in image.region_fields])
        indices = image.region_indices.take(rows[3], axis=-2).take(cols[3], axis=-1)
        (f1, i1), (f2, i2) = top_two(fields, indices)
        regions = f1 - f2, i1, i2
    gap, i1, i2 = regions
    # the ramp: softness texels, at least one pixel (texels per pixel as fwidth of the texel
    # position, spec #render-fwidth); g * region_spread is the distance to the boundary in texels
    texels_per_pixel = 0.5 * ((image.width / width if width > 1 else 0.0)
                              + (image.height / height if height > 1 else 0.0))
    k = np.float32(max(softness, texels_per_pixel, 1e-6))
    t = np.clip(0.5 + gap * np.float32(image.params.region_spread) / k, 0.0, 1.0)
    a2 = lut_alpha[i2]
    alpha = a2 + (lut_alpha[i1] - a2) * t
    if image.outline is not None:
        if o is None:
            o = outline_samples(image.outline, image.params, width, height, shift=(dx, dy))
        coverage = np.clip(0.5 + outline_distance(o, image.params, cutoff) / k, 0.0, 1.0)
        if ink_alpha is None:  # per-texel outline colours: the alpha of the one at the shifted point
            ink_alpha = lut_alpha[image.outline_indices.take(rows[3], axis=0).take(cols[3], axis=1)]
        alpha = np.maximum(alpha, coverage * ink_alpha)
    return alpha


def outline_distance(o: np.ndarray, params, cutoff: float) -> np.ndarray:
    """Signed distance in texels (positive inside) from the outline's drawn edge, for the shadow.

    Exact for DF and SDF, ``(o - c) * 2 * outline_spread``. RelSDF stores distance relative
    to each line's half thickness ``w``: its inverse ``b^(r (0.5 - o)) = f / w`` gives
    ``(f_c - f) / w``, the distance of a line with ``w`` = 1 texel (thicker lines' shadows
    soften in proportion to their thickness).
    """
    if params.outline_metric in _BICUBIC_METRICS:  # o = -f / w (outline_samples): D = k - f / w, as RelSDF's
        return o - np.float32(outline_level(params, cutoff))
    if params.outline_metric == "relsdf":
        b, r = np.float32(params.relsdf_base), np.float32(params.relsdf_rate)
        return np.power(b, r * np.float32(0.5 - cutoff)) - np.power(b, r * (np.float32(0.5) - o))
    return (o - np.float32(cutoff)) * np.float32(2.0 * params.outline_spread)


def outline_level(params, cutoff: float) -> float:
    """The value at which :func:`outline_samples` draws the outline's edge: the cutoff, or for
    RelSDF 2 and 3 ``-k`` with ``k = min(b^(r (0.5 - c)), K_MAX)`` (spec #render-shading)."""
    if params.outline_metric not in _BICUBIC_METRICS:
        return cutoff
    k = float(np.float32(params.relsdf_base) ** (np.float32(params.relsdf_rate) * np.float32(0.5 - cutoff)))
    return -min(k, RELSDF3_K_MAX if params.outline_metric == "relsdf3" else RELSDF2_K_MAX)


def outline_samples(channel: np.ndarray, params, width: int, height: int, *, shift=None) -> np.ndarray:
    """The outline channel at output pixel centres (shifted by ``-shift`` = (dx, dy) texels for
    the shadow, as :func:`_shifted_axis`), float32: bilinear samples in [0, 1], or for RelSDF 2 ``-f / w`` from
    bicubic (Catmull-Rom) samples ``n``: ``-R sqrt(max(n, 0))`` (spec #render-sampling)."""
    scale = float(np.iinfo(channel.dtype).max)
    if params.outline_metric == "relsdf3":
        n = _relsdf3_bicubic(channel, width, height, shift)
        np.maximum(n, 0.0, out=n)
        np.sqrt(n, out=n)
        n *= np.float32(-1.0)
        return n
    if params.outline_metric != "relsdf2":
        if shift is None:
            return _sample_linear(channel, width, height, scale)
        h, w = channel.shape
        return _sample_linear_at(channel, _shifted_axis(width, w, shift[0]), _shifted_axis(height, h, shift[1]), scale)
    data = channel.astype(np.float32) * np.float32(1.0 / scale)
    h, w = channel.shape
    dx, dy = (0.0, 0.0) if shift is None else shift
    xt, xw = _cubic_taps(width, w, dx)
    yt, yw = _cubic_taps(height, h, dy)
    across = _cubic_across(data, xt, xw)
    n = across[yt[0]] * yw[0][:, None]
    for k in (1, 2, 3):
        n += across[yt[k]] * yw[k][:, None]
    np.maximum(n, 0.0, out=n)
    np.sqrt(n, out=n)
    n *= np.float32(-RELSDF2_RANGE)
    return n


def box_coverage_offset(d: np.ndarray, gx: np.ndarray, gy: np.ndarray, out: np.ndarray | None = None,
                        least: float = 1e-6, scratch: dict | None = None, signed: bool = True,
                        nonnegative: bool = False) -> np.ndarray:
    """The box filter's coverage of a pixel by a straight edge, less 0.5 (spec #render-shading,
    ``box``): float32 in [-0.5, 0.5], into ``out`` (which may be ``d``).

    ``d`` is the signed value at the pixel centre of a quantity that is 0 on the edge and
    positive inside, ``(gx, gy)`` its change over one output pixel along x and y, in the same
    unit: the edge lies ``d / |(gx, gy)|`` pixels from the centre. With ``m = max(|gx|, |gy|,
    least)``, ``n = min(|gx|, |gy|)``, ``h = (m + n) / 2``, ``u = min(|d|, h)`` and ``e = max(u -
    (h - n), 0)`` the offset is ``sign(d) min((u - e^2 / (2 n)) / m, 0.5)`` (``e`` = 0 where
    ``n`` = 0): linear, ``d / m``, while the edge crosses two opposite sides of the pixel,
    quadratic where it cuts off a corner, and ``sign(d) / 2`` from ``|d| = h`` on (spec's
    ``box``: ``min(s, p) + e`` there is ``u`` here): exactly where ``n`` = 0, else up to a few
    float32 steps less (the rounding of ``h - n``, ``e^2 / (2 n)``), so that a pixel's ramp
    cannot be skipped as saturated unless its gradient is 0 along one axis. Axis-aligned (``n``
    = 0) it is the linear ramp ``clamp(d / m, -0.5, 0.5)``. ``gx``, ``gy`` are not changed (``signed`` False:
    they are >= 0 already, and their absolute values are not taken); ``nonnegative``: ``d`` is
    >= 0 (or +0), so ``|d| = d`` and the sign is +: the same values without those two passes
    (2-D arrays); ``scratch``, a dict that keeps the temporaries from call to call.
    """
    if d.size == 1 or d.ndim != 2:  # OpenCV takes a (1, 1) array for a scalar: numpy's same operations
        m = np.maximum(np.abs(gx), np.abs(gy))
        n = np.minimum(np.abs(gx), np.abs(gy))
        np.maximum(m, np.float32(least), out=m)
        h = (m + n) * np.float32(0.5)
        u = np.minimum(np.abs(d), h)
        e = np.maximum(u - (h - n), np.float32(0.0))
        f = (u - e * e / np.maximum(n + n, np.float32(1e-30))) / m
        return np.copysign(np.minimum(f, np.float32(0.5)), d, out=out)
    buffers = {} if scratch is None else scratch
    m, n, u, e, a = (_reused(buffers, key, d.shape) for key in "mnuea")
    if signed:
        gx, gy = np.abs(gx, out=m), np.abs(gy, out=n)
    cv2.max(gx, gy, dst=u)
    cv2.min(gx, gy, dst=n)
    cv2.max(u, float(least), dst=m)
    cv2.addWeighted(m, 0.5, n, 0.5, 0.0, dst=u)  # h = (m + n) / 2
    cv2.subtract(u, n, dst=e)  # h - n
    cv2.min(d if nonnegative else np.abs(d, out=a), u, dst=u)  # u = min(|d|, h)
    cv2.max(cv2.subtract(u, e, dst=e), 0.0, dst=e)
    cv2.multiply(e, e, dst=e)
    cv2.max(n, 0.5e-30, dst=n)  # e = 0 where n = 0: e^2 / (2 n) = 0 there
    cv2.subtract(u, cv2.divide(e, n, dst=e, scale=0.5), dst=u)
    if nonnegative:
        return cv2.min(cv2.divide(u, m, dst=u), 0.5, dst=u if out is None else out)
    cv2.min(cv2.divide(u, m, dst=u), 0.5, dst=u)
    return np.copysign(u, d, out=out)


def relsdf3_coverage_offset(channel: np.ndarray, width: int, height: int, k: float) -> np.ndarray:
    """RelSDF 3 (metric 5, spec #field-values): the outline's coverage less 0.5 at every output
    pixel, float32 (H, W) in [-0.5, 0.5]: the box filter's coverage (:func:`box_coverage_offset`)
    of the pixel by the drawn edge ``f / w = k``, taken as straight.

    ``N`` is the bicubic (Catmull-Rom) sample of the squared taps ``q = (R t)^2`` and
    ``x = sqrt(max(N, 0))`` (``f / w``). The gradient ``(N_u, N_v)`` is the bilinear sample of
    the taps' central differences ``(q[i + 1] - q[i - 1]) / 2``: exact for straight lines, where
    ``q`` is quadratic and its derivative linear, and two cheap ``cv2.resize`` calls instead of
    two more bicubic passes. ``(N_u w / W, N_v h / H)`` is the change of ``N`` over a pixel along
    x and y, and ``2 (k - x) max(x, k / 4)`` the field whose zero is the edge and whose gradient
    is that of ``N`` (``grad x = grad N / (2 x)``) wherever ``x >= k / 4``; nearer a centre line,
    where ``x`` and the gradient both go to 0 and quantised samples leave their ratio undefined,
    ``k / 4`` stands for ``x``, which only lets the centre be drawn fuller. Unlike quad
    differences of ``x``, whose pairs straddling a thin line's centre see almost no change
    (``x`` has a cusp there), this ramps one pixel wide at every width.
    """
    return relsdf3_offset_rows(channel, width, height, k)(slice(0, height))


def relsdf3_offset_rows(channel: np.ndarray, width: int, height: int, k: float, corners=None, taps=None):
    """:func:`relsdf3_coverage_offset` by rows: a function of a row slice (and, without
    ``corners``, a column slice) giving those pixels, the same float32 values, computed for
    them alone, so that a strip's temporaries stay in cache (the renderer's loop) and its clear
    margins cost nothing. The array it returns is reused by the next call. ``corners``, the
    outline corners (:class:`_StrokeCorners`): ``x`` becomes ``median(X1, X2, x)`` (spec
    #chunk-crnr, version 1.7). ``taps``: ``(q, (du, dv))`` of :func:`_relsdf3_squares` and
    :func:`_relsdf3_gradient_taps`, if the caller has them."""
    if taps is None:
        q = _relsdf3_squares(channel)
        taps = q, _relsdf3_gradient_taps(q, width, height)
    n_rows = _relsdf3_bicubic_rows(channel, width, height, squares=taps[0])
    k = np.float32(k)
    du, dv = taps[1]
    g_u = _sample_linear(du, width, height, 1.0)
    g_v = _sample_linear(dv, width, height, 1.0)
    inside = float(k * np.float32(_RELSDF3_INSIDE))  # a float32 value (exact as OpenCV's double scalar)
    scratch = {"box": {}}

    def rows(strip: slice, cols: slice = slice(None)) -> np.ndarray:
        x = n_rows(strip, cols)
        gx, gy = g_u[strip, cols], g_v[strip, cols]
        if x.size == 1:  # OpenCV takes a (1, 1) array for a scalar: numpy's same operations
            np.sqrt(np.maximum(x, np.float32(0.0), out=x), out=x)
            if corners is not None:
                corners.median(x, strip)
            reach = np.maximum(x, np.float32(inside))
            np.subtract(k, x, out=x)
            x *= reach
            x += x
            return box_coverage_offset(x, gx, gy, out=x)
        cv2.sqrt(cv2.max(x, 0.0, dst=x), dst=x)
        if corners is not None:  # outline corners: median(X1, X2, x)
            corners.median(x, strip)
        reach = _reused(scratch, "reach", x.shape)
        cv2.max(x, inside, dst=reach)  # max(x, k / 4)
        np.subtract(k, x, out=x)
        cv2.multiply(x, reach, dst=x)
        cv2.add(x, x, dst=x)  # 2 (k - x) max(x, k / 4)
        return box_coverage_offset(x, gx, gy, out=x, scratch=scratch["box"])

    return rows if corners is None else corners.ramped(rows, k)


def _relsdf3_gradient_taps(q: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """The texel values whose bilinear samples are RelSDF 3's gradient ``(N_u w / W, N_v h / H)``
    (:func:`relsdf3_offset_rows`): the halves of the squared taps' ``q`` central differences
    (one-sided at the edges) times the scales, applied on the texels (a bilinear sample of
    ``c D`` is ``c`` times the sample of ``D``)."""
    h, w = q.shape
    du = np.empty_like(q)
    dv = np.empty_like(q)
    if w > 1:
        du[:, 1:-1] = q[:, 2:] - q[:, :-2]
        du[:, 0] = q[:, 1] - q[:, 0]
        du[:, -1] = q[:, -1] - q[:, -2]
    else:
        du[...] = 0.0
    if h > 1:
        dv[1:-1] = q[2:] - q[:-2]
        dv[0] = q[1] - q[0]
        dv[-1] = q[-1] - q[-2]
    else:
        dv[...] = 0.0
    du *= np.float32(0.5 * w / width)
    dv *= np.float32(0.5 * h / height)
    return du, dv


def relsdf3_far_texels(channel: np.ndarray) -> np.ndarray:
    """The RelSDF 3 texels whose every output pixel has the outline offset exactly -0.5
    (:func:`relsdf3_offset_rows`; no outline corners): (h, w) bool, each pixel reading its nearest texel.

    Those are the texels whose 5 x 5 neighbours (clamped to the edge) are all at the channel's
    maximum, the far field ``f / w = R``. A pixel's bicubic taps and the central differences
    under its bilinear gradient taps lie within two texels of its nearest one, so there ``N`` is
    about ``R^2`` (``x`` above every ``k``: ``d`` < 0), the gradient exactly 0, and the box
    coverage the step ``-0.5`` exactly (``m`` = 1e-6, ``n`` = 0).
    """
    top = (channel == np.iinfo(channel.dtype).max).view(np.uint8)
    return cv2.erode(top, np.ones((5, 5), np.uint8), borderType=cv2.BORDER_REPLICATE).view(bool)


def _relsdf3_squares(channel: np.ndarray) -> np.ndarray:
    """RelSDF 3's squared taps ``(R t)^2`` of the stored samples ``t`` (float32)."""
    scale = float(np.iinfo(channel.dtype).max)
    taps = np.multiply(channel, np.float32(RELSDF3_RANGE / scale), dtype=np.float32)  # made float32, then scaled
    taps *= taps
    return taps


def _relsdf3_bicubic(channel: np.ndarray, width: int, height: int, shift=None) -> np.ndarray:
    """RelSDF 3's bicubic (Catmull-Rom) sample ``N`` of the squared taps ``(R t)^2`` at output
    pixel centres (shifted by ``-shift`` texels): separable passes, float32 (H, W)."""
    return _relsdf3_bicubic_rows(channel, width, height, shift)(slice(0, height))


#: The y pass of :func:`_relsdf3_bicubic_rows` goes by phases when every phase has this many rows.
_PHASE_ROWS = 8


def _relsdf3_bicubic_rows(channel: np.ndarray, width: int, height: int, shift=None, squares=None):
    """:func:`_relsdf3_bicubic` by rows: a function of a row slice (and a column slice) giving
    those pixels of ``N`` (the x pass done once, on the small (h, W) array; the y pass per
    slice, the same float32 operations on every pixel). The array it returns is reused by the
    next call. ``squares``: :func:`_relsdf3_squares` of the channel, if the caller has them."""
    taps = _relsdf3_squares(channel) if squares is None else squares
    h, w = channel.shape
    dx, dy = (0.0, 0.0) if shift is None else shift
    xt, xw = _cubic_taps(width, w, dx)
    yt, yw = _cubic_taps(height, h, dy)
    across = _cubic_across(taps, xt, xw)
    period = height // math.gcd(height, h)  # output rows after which the y taps' weights repeat
    buffer = {}

    def out(strip: slice, cols: slice) -> np.ndarray:
        return _reused(buffer, "n", (len(range(*strip.indices(height))), len(range(*cols.indices(width)))))

    if shift is None and height // period >= _PHASE_ROWS and width > 1:
        phases = _YPhases(across, height, yw, period)
        whole = None

        def rows(strip: slice, cols: slice = slice(None)) -> np.ndarray:
            nonlocal whole
            start, stop, _ = strip.indices(height)
            if (stop - start) // period >= _PHASE_ROWS or min(period, stop - start) <= _PHASE_ROWS:
                # each phase a long enough run of rows, or few phases (the few rows of a clear margin's strip)
                return phases.into(out(strip, cols), start, stop, cols)
            if whole is None:  # short strips, long periods: every row once, then slices
                whole = phases.into(np.empty((height, width), np.float32), 0, height)
            n = out(strip, cols)
            n[...] = whole[strip, cols]
            return n

        return rows

    def rows(strip: slice, cols: slice = slice(None)) -> np.ndarray:
        # along y: rows of the (h, W) array times per-row weights
        n = out(strip, cols)
        part = across[:, cols]
        np.take(part, yt[0][strip], axis=0, out=n)
        n *= yw[0][strip][:, None]
        for j in (1, 2, 3):
            taken = part[yt[j][strip]]
            taken *= yw[j][strip][:, None]
            n += taken
        return n

    return rows


def _cubic_across(taps: np.ndarray, xt, xw) -> np.ndarray:
    """The x pass of a bicubic sample, ``sum of taps[:, xt[i]] xw[i]`` in that order, on the small
    (h, W) array, C-contiguous: computed on the transpose, whose gathers are whole rows (a
    column gather ``taps[:, xt]`` comes out column-major, and the y pass's row views of it
    ran 3-4 times slower)."""
    transposed = np.ascontiguousarray(taps.T)
    across = transposed[xt[0]]
    across *= xw[0][:, None]
    for i in (1, 2, 3):
        taken = transposed[xt[i]]
        taken *= xw[i][:, None]
        across += taken
    return np.ascontiguousarray(across.T)


class _YPhases:
    """The y pass of :func:`_relsdf3_bicubic_rows` by phases: output rows ``p, p + period, ...``
    share their four weights, and their taps step by ``q = h * period / height`` texel rows, so
    each tap is one scalar times a row-strided view of ``across`` (rows past the edges clamped
    by two rows of edge padding), multiplied and added in place (``cv2.scaleAdd``): the sums of
    the per-row gathers without their (H, W) copies."""

    def __init__(self, across: np.ndarray, height: int, yw, period: int) -> None:
        h, width = across.shape
        self.q = h * period // height
        self.period, self.yw = period, yw
        count = height // period
        # the unclamped first tap (texel i0 - 1) of each output row of the first period, as _cubic_taps
        u = ((np.arange(period, dtype=np.float64) + 0.5) * (h / height) - 0.5).astype(np.float32)
        self.first = np.floor(u).astype(np.int64) - 1 + 2  # + 2: the padding
        bottom = max(0, int(self.first.max()) + 3 + self.q * (count - 1) - (h + 2) + 1)
        self.pad = np.pad(across, ((2, bottom), (0, 0)), mode="edge")

    def into(self, n: np.ndarray, start: int, stop: int, cols: slice = slice(None)) -> np.ndarray:
        """Output rows ``start:stop`` (of the columns ``cols``) into ``n`` (stop - start, columns)."""
        period, q, pad, yw = self.period, self.q, self.pad[:, cols], self.yw
        for p in range(period):
            r = start + (p - start) % period  # the first row of phase p in the slice
            if r >= stop:
                continue
            count = len(range(r, stop, period))
            f = int(self.first[p]) + q * ((r - p) // period)
            view = n[r - start :: period]
            np.multiply(pad[f : f + q * count : q], yw[0][p], out=view)
            for j in (1, 2, 3):
                cv2.scaleAdd(pad[f + j : f + j + q * count : q], float(yw[j][p]), view, dst=view)
        return n


def _catmull_rom(a: np.ndarray):
    """The four Catmull-Rom weights of taps i0 - 1 .. i0 + 2 at fraction ``a`` (float32)."""
    a2, a3 = a * a, a * a * a
    return (np.float32(0.5) * (-a3 + 2 * a2 - a), np.float32(0.5) * (3 * a3 - 5 * a2 + 2),
            np.float32(0.5) * (-3 * a3 + 4 * a2 + a), np.float32(0.5) * (a3 - a2))


def _cubic_taps(n_out: int, n_in: int, shift: float = 0.0):
    """Per output pixel along one axis (its centre shifted by -shift texels): its four bicubic
    taps (clamped to the edge) and their weights."""
    u = ((np.arange(n_out, dtype=np.float64) + 0.5) * (n_in / n_out) - shift - 0.5).astype(np.float32)
    i0 = np.floor(u)
    weights = _catmull_rom(u - i0)
    i0 = i0.astype(np.int64)
    return [np.clip(i0 + k, 0, n_in - 1) for k in (-1, 0, 1, 2)], weights


def _shifted_axis(n_out: int, n_in: int, shift: float):
    """Bilinear taps and weights, and the nearest texel, of output pixel centres shifted by -shift texels."""
    centre = (np.arange(n_out) + 0.5) * (n_in / n_out) - shift
    u = centre - 0.5
    i0 = np.floor(u)
    weight = (u - i0).astype(np.float32)
    i0 = i0.astype(np.int64)
    nearest = np.clip(np.floor(np.floor(centre * WEIGHT_ONE + 0.5) / WEIGHT_ONE).astype(np.int64), 0, n_in - 1)
    return np.clip(i0, 0, n_in - 1), np.clip(i0 + 1, 0, n_in - 1), weight, nearest


def _sample_linear_at(channel: np.ndarray, cols, rows, scale: float) -> np.ndarray:
    """Separable bilinear samples (float32 weights), clamp-to-edge, at shifted pixel centres."""
    data = channel.astype(np.float32) * np.float32(1.0 / scale)
    c0, c1, a, _ = cols
    r0, r1, b, _ = rows
    across = data[:, c0] * (1 - a) + data[:, c1] * a
    return across[r0] * (1 - b)[:, None] + across[r1] * b[:, None]


@hookimpl
def mcdf_register_stages(register):
    register("renderer", "cpu", render_cpu, description="numpy/OpenCV reference renderer")
