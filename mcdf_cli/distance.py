"""Euclidean distance transforms shared by the stages (thin wrappers over OpenCV).

Distances are measured between pixel centres, in pixels. A pixel's boundary lies half a
pixel from its centre, which :func:`signed_distance` accounts for.
"""

from __future__ import annotations

import cv2
import numpy as np

#: Distance reported where there is nothing to measure to (an empty mask).
FAR = np.float32(1e6)


def distance_to(mask: np.ndarray) -> np.ndarray:
    """Distance from every pixel to the nearest pixel where ``mask`` is True (exact EDT).

    Parameters
    ----------
    mask : (H, W) ndarray of bool

    Returns
    -------
    (H, W) ndarray of float32
        0 on the mask; :data:`FAR` everywhere if the mask is empty.

    Examples
    --------
    >>> m = np.zeros((1, 5), bool); m[0, 0] = True
    >>> distance_to(m).tolist()
    [[0.0, 1.0, 2.0, 3.0, 4.0]]
    """
    if not mask.any():
        return np.full(mask.shape, FAR, np.float32)
    return cv2.distanceTransform((~mask).view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def signed_distance(mask: np.ndarray) -> np.ndarray:
    """Signed distance to the boundary of ``mask``: positive inside, negative outside.

    The boundary is the pixel edges between mask and non-mask pixels, so a mask pixel
    next to a non-mask pixel gets +0.5 and its neighbour -0.5.

    Examples
    --------
    >>> m = np.zeros((1, 6), bool); m[0, :3] = True
    >>> signed_distance(m).tolist()
    [[2.5, 1.5, 0.5, -0.5, -1.5, -2.5]]
    """
    if not mask.any():
        return np.full(mask.shape, -FAR, np.float32)
    if mask.all():
        return np.full(mask.shape, FAR, np.float32)
    # The same float32 numbers as np.where(mask, inside - 0.5, 0.5 - outside), in the EDTs' own arrays.
    inside = cv2.distanceTransform(mask.view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    outside = cv2.distanceTransform((~mask).view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    np.subtract(np.float32(0.5), outside, out=outside)
    inside -= np.float32(0.5)
    np.copyto(outside, inside, where=mask)
    return outside


def nearest_source(mask: np.ndarray, *, at: tuple[np.ndarray, np.ndarray] | None = None,
                   of: np.ndarray | None = None) -> np.ndarray:
    """Flat index (into ``mask.ravel()``) of the nearest True pixel of ``mask``, per pixel.

    Uses OpenCV's 5x5 chamfer approximation of the Euclidean metric, which can pick a
    neighbour of the exact nearest pixel in near-ties. ``mask`` must not be empty.

    Parameters
    ----------
    mask : (H, W) ndarray of bool
    at : (rows, cols) of int arrays, optional
        Only the pixels ``np.ix_(rows, cols)`` (texel centres, say): the answer for them,
        without the full-size lookup.
    of : 1-D int array, optional
        Only these pixels (flat indices): ``nearest_source(mask).ravel()[of]``, without the
        full-size map (the outline's pixels, say, where the sources are everything else).

    Returns
    -------
    (H, W) ndarray of int64, or (len(rows), len(cols)) with ``at``, or (len(of),) with ``of``.

    Examples
    --------
    >>> m = np.zeros((1, 4), bool); m[0, 0] = m[0, 3] = True
    >>> nearest_source(m).tolist()
    [[0, 0, 3, 3]]
    """
    return _nearest_indices(mask, _chamfer_labels(mask), at, of)


def _nearest_indices(mask, chamfer, at, of) -> np.ndarray:
    """:func:`nearest_source` from ``_chamfer_labels(mask)``."""
    h, w = mask.shape
    if chamfer is None:  # every pixel is a source
        if of is not None:
            return np.asarray(of, np.int64).copy()
        nearest = np.arange(h * w, dtype=np.int64).reshape(h, w)
        return nearest if at is None else nearest[np.ix_(*at)]
    (y0, y1, x0, x1), crop, labels = chamfer
    sources = np.flatnonzero(crop)
    # OpenCV numbers the source pixels 1..N in raster order. (Gathers run fastest with
    # intp indices; np.take with int32 ones takes a slow path, several times slower.)
    cropped = (y1 - y0, x1 - x0) != (h, w)
    cw = x1 - x0
    if of is not None and not cropped:  # box indices are image ones
        return sources[labels.ravel()[np.asarray(of, np.intp)].astype(np.intp) - 1].astype(np.int64, copy=False)
    if of is not None:  # off the box every pixel is a source; in it, a source's label is its own
        of = np.asarray(of, np.intp)
        oy, ox = np.divmod(of, w)
        in_box = (oy >= y0) & (oy < y1) & (ox >= x0) & (ox < x1)
        found = of.astype(np.int64)
        where = np.flatnonzero(in_box)
        near = sources[labels.ravel()[(oy[where] - y0) * cw + (ox[where] - x0)].astype(np.intp) - 1]
        found[where] = (near // cw + y0) * w + (near % cw + x0)
        return found
    if at is not None and not cropped:
        rows, cols = (np.asarray(v, np.intp) for v in at)
        return sources[labels[np.ix_(rows, cols)].astype(np.intp) - 1].astype(np.int64, copy=False)
    if at is not None:  # a source's label is its own: look up the pixels asked for alone
        rows, cols = (np.asarray(v, np.intp) for v in at)
        in_rows, in_cols = (rows >= y0) & (rows < y1), (cols >= x0) & (cols < x1)
        found = sources[labels[np.ix_(np.where(in_rows, rows - y0, 0), np.where(in_cols, cols - x0, 0))]
                        .astype(np.intp) - 1]
        found = (found // cw + y0) * w + (found % cw + x0)
        outside = ~(in_rows[:, None] & in_cols[None, :])  # off the box: every pixel there is a source
        if outside.any():
            found[outside] = (rows[:, None] * w + cols[None, :])[outside]
        return found.astype(np.int64, copy=False)
    if not cropped and 2 * sources.size < h * w:  # sparse sources: look every pixel up
        return np.concatenate(([0], sources))[labels.astype(np.intp)]
    # Dense sources, or a box: sources are their own nearest, only the others are looked up.
    others = np.flatnonzero(~crop)
    found = sources[labels.ravel()[others].astype(np.intp) - 1]
    if cropped:  # box indices to image ones
        others = (others // cw + y0) * w + (others % cw + x0)
        found = (found // cw + y0) * w + (found % cw + x0)
    nearest = np.arange(h * w, dtype=np.int64)
    nearest[others] = found
    return nearest.reshape(h, w)


def _chamfer_labels(mask: np.ndarray):
    """OpenCV's 5x5 chamfer labels of the sources ``mask`` on the box where they can differ from
    a pixel's own: ``((y0, y1, x0, x1), the box's mask, flat, its labels)``, or None when every
    pixel is a source. ValueError when none is.

    Only the pixels that are no source have an answer other than themselves, and OpenCV's two
    chamfer passes reach at most 2 pixels per step: on the bounding box of those pixels grown by
    2 (or the image border) they give the same labels as on the whole image, the ring of sources
    around it standing in for everything beyond. The labels number the box's sources 1..N in
    raster order (a source keeps its own).
    """
    h, w = mask.shape
    open_rows = np.flatnonzero(~mask.all(axis=1))
    if open_rows.size == 0:
        if not mask.any():
            raise ValueError("nearest_source needs at least one True pixel")
        return None
    open_cols = np.flatnonzero(~mask.all(axis=0))
    y0, y1 = max(int(open_rows[0]) - 2, 0), min(int(open_rows[-1]) + 3, h)
    x0, x1 = max(int(open_cols[0]) - 2, 0), min(int(open_cols[-1]) + 3, w)
    crop = np.ascontiguousarray(mask[y0:y1, x0:x1]).ravel()
    if not crop.any():  # no source in the box, so none anywhere (a source outside would lie on its ring)
        raise ValueError("nearest_source needs at least one True pixel")
    _, labels = cv2.distanceTransformWithLabels(
        (~crop).view(np.uint8).reshape(y1 - y0, x1 - x0), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    return (y0, y1, x0, x1), crop, labels


def nearest_value(mask: np.ndarray, values: np.ndarray, *, of: np.ndarray | None = None) -> np.ndarray:
    """Per pixel, the value of the nearest True pixel of ``mask`` (the one :func:`nearest_source` picks).

    ``values`` holds one value per True pixel, in raster order (``values[i]`` belongs to the
    i-th of ``np.flatnonzero(mask)``). The same numbers as ``image.ravel()[nearest_source(mask)]``
    with ``image[mask] = values``; on OpenCV's labels directly (a source's label is its rank)
    where they cover the image, without the index map. ``mask`` must not be empty. ``of``
    (flat indices): only those pixels' values, a 1-D array (as :func:`nearest_source`'s ``of``).

    Examples
    --------
    >>> m = np.zeros((1, 5), bool); m[0, 0] = m[0, 4] = True
    >>> nearest_value(m, np.array([1.5, 7.0])).tolist()
    [[1.5, 1.5, 1.5, 7.0, 7.0]]
    """
    values = np.asarray(values)
    count = int(np.count_nonzero(mask))
    if count == 0:
        raise ValueError("nearest_value needs at least one True pixel")
    if len(values) != count:
        raise ValueError(f"nearest_value needs one value per True pixel ({count}), got {len(values)}")
    h, w = mask.shape
    chamfer = _chamfer_labels(mask)
    if chamfer is not None and (chamfer[0][1] - chamfer[0][0], chamfer[0][3] - chamfer[0][2]) == (h, w):
        # labels of the whole image: a label is its source's rank in values, plus 1 (0 never: a source exists)
        labels = chamfer[2] if of is None else chamfer[2].ravel()[np.asarray(of, np.intp)]
        return np.concatenate((values[:1], values))[labels.astype(np.intp)]
    image = np.zeros(h * w, values.dtype)
    image[mask.ravel()] = values
    return image[_nearest_indices(mask, chamfer, None, of)]


def premultiplied(rgba: np.ndarray) -> np.ndarray:
    """uint8 straight-alpha RGBA (..., 4) to premultiplied float32 in [0, 1]."""
    c = rgba.astype(np.float32)
    c *= np.float32(1 / 255)
    # One channel at a time: a (..., 3) by (..., 1) broadcast runs a 3-long inner loop per pixel.
    pixels = c.reshape(-1, 4)
    for channel in range(3):
        pixels[:, channel] *= pixels[:, 3]
    return c


def subpixel_signed_distance(
    mask: np.ndarray,
    observed: np.ndarray,
    labels: np.ndarray,
    palette: np.ndarray,
    *,
    tolerance: float = 0.1,
    limit: float | None = None,
    tangent: float = 0.0,
    with_points: bool = False,
    tangent_where: np.ndarray | None = None,
    memo: dict | None = None,
    boxed: bool = False,
    nearest: dict | None = None,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Signed distance to the edge of ``mask``, placed with sub-pixel accuracy from antialiasing.

    A binary mask puts every edge on pixel boundaries, so its distance field draws
    staircases and facets. The source's antialiased edge pixels say where the edge
    really lies: a pixel whose colour is a mix ``a * c_in + (1 - a) * c_out`` of the
    colours on either side is a fraction ``a`` inside. As in the anti-aliased EDT of
    Gustavson and Strand (2011), each edge pixel then gives a point on the true edge (its
    centre moved along the coverage gradient by the distance that coverage implies for
    a straight edge of that direction), and every pixel measures its distance to the
    edge point of the nearest edge pixel. Where a pixel is no such two-colour mix (a
    third colour covers the edge, as an outline does over region boundaries) its
    coverage is taken as binary, except on a conflation seam: between two opaque colours
    a pixel that lets the background through (two shapes antialiased along the same edge,
    one over the other) is ``a c_in + b c_out`` with ``a + b < 1``, and the inside's share
    is ``a`` where the inside lies on top (``b = (1 - a)^2``) or ``1 - b`` where the outside
    does (``a = (1 - b)^2``), whichever fits better (OpenMoji 1F6B7's black ring over red:
    the edge points' RMS error against a 4x raster 0.14 -> 0.10 px).

    Parameters
    ----------
    mask : (H, W) ndarray of bool
    observed : (H * W, 4) ndarray of float32
        The source image, premultiplied (:func:`premultiplied`), one row per pixel.
    labels : (H, W) ndarray of int
        The flat colour each pixel was given, as an index into ``palette``.
    palette : (P, 4) ndarray of float32
        Premultiplied flat colours.
    tolerance : float
        Largest distance (premultiplied RGBA, 0-1 units) of a pixel's colour from the
        two-colour mix for its coverage to be trusted.
    limit : float, optional
        Only distances up to ``limit`` pixels are wanted (a field that saturates there):
        pixels farther from the edge get some distance past ``limit`` (:data:`FAR` off the
        bounding box of the edge plus that margin, where no work is done), with their sign.
    tangent : float
        0 (the default): every pixel measures its distance to the edge point of its nearest
        edge pixel. Greater than 0: pixels within :data:`TANGENT_REACH` pixels of an edge pixel
        measure it to the nearest of the short tangent segments (this many pixels either side)
        through the edge points of the edge pixels around them (:func:`_tangent_distance`).
        Edge points lie about a pixel apart, so the nearest *point* is up to half a pixel off
        along the edge and its distance too long by ``e^2 / 2d``; and the nearest edge *pixel*,
        found by pixel-centre distance, may hold a farther point (the far side of a thin
        line). On resvg rasters of OpenMoji line art the distances of the pixels either side of
        the edge pixels came out 0.10-0.18 px too long on average (rms 0.2-0.25 px), with
        segments of 0.7 px 0.00-0.05 (rms 0.08-0.13); the edge pixels' own are unchanged.
    with_points : bool
        Also return the distances to the nearest edge pixels' points (what ``tangent=0``
        gives), as a second array, from the same pass.
    tangent_where : (H, W) ndarray of bool, optional
        With ``tangent``: only these pixels measure to the segments (the others keep the
        nearest point's distance, and cost nothing).
    memo : dict, optional
        A dict the caller keeps over the masks of one image (a new one per image). Where a
        mask has no edge pixel (an outline covers all its boundaries) its distances are
        exact ones, from two EDTs; they are kept there, and a later mask that is the
        complement of such a mask gets their negation (the same numbers) without the EDTs.
    boxed : bool
        With ``limit`` (not with ``with_points``): return ``(sd, (y0, y1, x0, x1))``, the distances
        on that box of the image only; outside it every pixel's distance is :data:`FAR` with its
        sign (the same numbers as without ``boxed``), so a caller whose field saturates there need
        not touch those pixels. The box may be the whole image.
    nearest : dict, optional
        With ``boxed``, receives ``nearest["mask_pixel"] = (box, pixel)`` where the distances come
        from edge points: ``pixel`` (box-sized, int64) is, per pixel of the box, the mask pixel
        (an image flat index) at the edge pixel whose point it measured to (that pixel itself, or
        its partner across the edge). It is the nearest region of the mask's regions wherever
        they lie a few pixels or more apart, at no cost beyond the distance's own: the regions
        stage's index channels read it (left empty where the mask has no edge pixel).

    Returns
    -------
    (H, W) ndarray of float32, positive inside (a pair with ``with_points``).

    Notes
    -----
    With ``limit`` all the work is done on the window of the image around the mask's boundary
    pixels that the limit reaches (the boundary's bounding box grown by the limit and a few
    pixels): the same numbers as on the whole image, at the cost of the window, so the many small
    masks of a region map (one per region ID) cost what their boundaries need.
    """
    if boxed and with_points:
        raise ValueError("subpixel_signed_distance: boxed and with_points do not go together")
    keep = {} if with_points else None
    sd = _subpixel_signed_distance(mask, observed, labels, palette, tolerance, limit, tangent, keep, tangent_where,
                                   memo, boxed, nearest)
    if not with_points:
        return sd
    points = sd.copy()
    if "changed" in keep:
        at, before = keep["changed"]
        points[at] = np.where(points[at] > 0, before, -before)
    return sd, points


def _subpixel_signed_distance(mask, observed, labels, palette, tolerance, limit, tangent, keep, tangent_where,
                              memo=None, boxed=False, nearest=None):
    """:func:`subpixel_signed_distance`; ``keep`` (a dict, or None) receives what the tangent step changed."""
    h, w = mask.shape
    if not mask.any() or mask.all():
        sd = signed_distance(mask)
        return (sd, (0, h, 0, w)) if boxed else sd
    # With a limit, the window around the boundary that the work below reads: the bounding box
    # of the boundary pixels (within a pixel of both the mask's box and its complement's),
    # grown by the limit's margin and one more pixel. Boundary pixels, their partners, the
    # coverage gradient's 3x3 reads and the distances' box all lie inside it, away from its
    # border wherever that is not the image's, so it gives the whole image's numbers.
    wy0, wy1, wx0, wx1 = 0, h, 0, w
    if limit is not None:
        grow = int(np.ceil(limit)) + 4
        bx, by, bw, bh = cv2.boundingRect(mask.view(np.uint8))
        cx, cy, cw, ch = cv2.boundingRect(cv2.compare(mask.view(np.uint8), 0, cv2.CMP_EQ))
        wy0, wy1 = max(max(by, cy) - 1 - grow, 0), min(min(by + bh, cy + ch) + 1 + grow, h)
        wx0, wx1 = max(max(bx, cx) - 1 - grow, 0), min(min(bx + bw, cx + cw) + 1 + grow, w)
    windowed = (wy0, wy1, wx0, wx1) != (0, h, 0, w)
    local = np.ascontiguousarray(mask[wy0:wy1, wx0:wx1]) if windowed else mask
    lh, lw = local.shape
    flat_mask = local.ravel()

    def to_image(index):  # window flat indices to image ones
        return (index // lw + wy0) * w + (index % lw + wx0) if windowed else index

    # Boundary pixels (mask pixels next to non-mask pixels and vice versa), each with a
    # partner: its nearest 8-neighbour on the other side.
    kernel = np.ones((3, 3), np.uint8)
    m8 = local.view(np.uint8)
    # dilation less erosion, 0 or 1, read as bool: np.nonzero runs about 10 times as fast on bool as on bytes
    band = np.flatnonzero(cv2.morphologyEx(m8, cv2.MORPH_GRADIENT, kernel).view(bool))
    inside = flat_mask[band]
    partner = neighbour_across(flat_mask, band, lh, lw)
    band_at, partner_at = to_image(band), to_image(partner)

    # Coverage of the boundary pixels, from the two colours either side.
    flat_labels = labels.ravel()
    # (np.take along axis 0 gathers whole rows: several times faster than indexing with an array)
    obs = np.take(observed, band_at, axis=0)
    own, other = flat_labels[band_at], flat_labels[partner_at]
    c_in = np.take(palette, np.where(inside, own, other), axis=0)
    c_out = np.take(palette, np.where(inside, other, own), axis=0)
    axis = c_in - c_out
    norm2 = np.einsum("ij,ij->i", axis, axis)
    seen = obs - c_out
    alpha = np.clip(np.einsum("ij,ij->i", seen, axis) / np.maximum(norm2, 1e-12), 0.0, 1.0)
    seen -= alpha[:, None] * axis
    seen *= seen  # the residual's length: the channels' squares summed in order, as np.linalg.norm does
    residual = np.sqrt(seen[:, 0] + seen[:, 1] + seen[:, 2] + seen[:, 3])
    trusted = (norm2 > 0.01) & (residual <= tolerance)
    # Against transparency a third colour does not hide the coverage: an opaque side's share
    # is the pixel's alpha over the two sides' alphas whatever colours mix in it (a fill and a
    # stroke ending at the same edge, antialiased one over the other: resvg's conflation).
    opacity = c_in[:, 3] - c_out[:, 3]
    by_alpha = ~trusted & (np.abs(opacity) >= 0.5)
    alpha = np.where(by_alpha, np.clip((obs[:, 3] - c_out[:, 3]) / np.where(by_alpha, opacity, 1.0), 0.0, 1.0), alpha)
    trusted |= by_alpha
    # Between two opaque colours a pixel that lets the background through is a conflation seam
    # (two shapes antialiased along the same edge, one drawn over the other): its colour is
    # ``a c_in + b c_out`` with ``a + b < 1``, which no two-colour mix fits (it was taken as binary,
    # its edge point half a pixel or more off). The colour drawn on top keeps its share of the
    # pixel, the one under it keeps its share of the rest: ``b = (1 - a)^2`` with the inside on top,
    # ``a = (1 - b)^2`` with the outside on top; the better fit says which, and the inside's share
    # of the pixel is ``a`` or ``1 - b``.
    seam = ~trusted & (c_in[:, 3] >= 0.99) & (c_out[:, 3] >= 0.99) & (obs[:, 3] < 0.99) & (norm2 > 0.01)
    if seam.any():
        si, so, sv = c_in[seam], c_out[seam], obs[seam]
        gii = np.einsum("ij,ij->i", si, si)
        gio = np.einsum("ij,ij->i", si, so)
        goo = np.einsum("ij,ij->i", so, so)
        ri = np.einsum("ij,ij->i", si, sv)
        ro = np.einsum("ij,ij->i", so, sv)
        det = np.maximum(gii * goo - gio * gio, 1e-12)
        a = np.clip((goo * ri - gio * ro) / det, 0.0, 1.0)
        b = np.clip((gii * ro - gio * ri) / det, 0.0, 1.0)
        rest = sv - a[:, None] * si - b[:, None] * so
        fits = np.sqrt(np.einsum("ij,ij->i", rest, rest)) <= tolerance
        inside_on_top = np.abs(b - (1 - a) ** 2) <= np.abs(a - (1 - b) ** 2)
        share = np.where(inside_on_top, a, 1 - b)
        at = np.flatnonzero(seam)[fits]
        alpha[at] = share[fits]
        trusted[at] = True
    alpha = np.where(trusted, alpha, inside.astype(np.float32)).astype(np.float32)
    coverage = local.astype(np.float32).ravel()
    coverage[band] = alpha

    # Edge pixels: partly covered ones, and inside boundary pixels of sharp or untrusted edges.
    partner_sharp = coverage[partner] <= 0.0  # the pixel across holds none of the edge
    is_edge = ((alpha > 0.0) & (alpha < 1.0)) | (inside & (~trusted | ((alpha >= 1.0) & partner_sharp)))
    if not is_edge.any():
        sd = _exact_signed_distance(mask, band_at, limit, memo)
        return (sd, (0, h, 0, w)) if boxed else sd
    coverage = coverage.reshape(lh, lw)
    e = band[is_edge]  # in raster order, as band is
    edge = np.zeros(lh * lw, bool)
    edge[e] = True
    ey, ex = np.divmod(e, lw)
    # Coverage gradient (3x3 Sobel) at the edge pixels only, clamped to the image as np.pad(mode="edge")
    # (the window's border is the image's wherever an edge pixel lies next to it).
    ys = (np.maximum(ey - 1, 0), ey, np.minimum(ey + 1, lh - 1))
    xs = (np.maximum(ex - 1, 0), ex, np.minimum(ex + 1, lw - 1))
    window = lambda dy, dx: coverage[ys[dy + 1], xs[dx + 1]]  # noqa: E731
    gx = (window(-1, 1) + 2 * window(0, 1) + window(1, 1)) - (window(-1, -1) + 2 * window(0, -1) + window(1, -1))
    gy = (window(1, -1) + 2 * window(1, 0) + window(1, 1)) - (window(-1, -1) + 2 * window(-1, 0) + window(-1, 1))
    length = np.hypot(gx, gy)
    ux = np.divide(gx, length, out=np.zeros_like(length), where=length > 1e-6)
    uy = np.divide(gy, length, out=np.zeros_like(length), where=length > 1e-6)
    offset = _edge_offset(ux, uy, coverage.ravel()[e])  # > 0: the centre lies outside
    if windowed:  # image coordinates from here on
        ey, ex = ey + wy0, ex + wx0
    # The point on the true edge nearest each edge pixel's centre (image coordinates, so
    # that a crop below rounds exactly as the whole image does).
    qx = (ex + offset * ux).astype(np.float32)
    qy = (ey + offset * uy).astype(np.float32)

    # Every pixel measures its distance to the edge point of its nearest edge pixel; with
    # a limit, only within the edge's bounding box grown by it (beyond, |sd| > limit).
    y0, y1, x0, x1 = 0, h, 0, w
    if limit is not None:
        margin = int(np.ceil(limit)) + 2
        y0, y1 = max(int(ey[0]) - margin, 0), min(int(ey[-1]) + margin + 1, h)
        x0, x1 = max(int(ex.min()) - margin, 0), min(int(ex.max()) + margin + 1, w)
    box = (slice(y0, y1), slice(x0, x1))
    crop = edge.reshape(lh, lw)[y0 - wy0 : y1 - wy0, x0 - wx0 : x1 - wx0]
    # nearest_source numbers crop pixels; the edge pixels in raster order are the same
    # ones as e's, so OpenCV's label - 1 indexes qx, qy directly.
    to_edge, labels = cv2.distanceTransformWithLabels((~crop).view(np.uint8), cv2.DIST_L2, 5,
                                                      labelType=cv2.DIST_LABEL_PIXEL)
    # Both coordinates of the edge points in one gather (as complex64: x real, y imaginary), the
    # first one twice: OpenCV's labels count from 1.
    q = np.empty(len(e) + 1, np.complex64)
    q.real[1:], q.imag[1:] = qx, qy
    q[0] = q[1]
    # In strips of rows, so that the gathered points and their float64 squares stay in cache.
    dist = np.empty(labels.shape, np.float32)
    columns = np.arange(x0, x1, dtype=np.float32)
    rows = np.arange(y0, y1, dtype=np.float32)[:, None]
    strip = max(1, _STRIP_PIXELS // max(x1 - x0, 1))
    for r0 in range(0, y1 - y0, strip):
        near = q[labels[r0 : r0 + strip].astype(np.intp)]
        dx = np.subtract(columns, near.real)
        dy = np.subtract(rows[r0 : r0 + strip], near.imag)
        if limit is None:
            dist[r0 : r0 + strip] = _hypot(dx, dy)
        else:
            # Beyond the limit any distance past it will do: a cheap one (within 1e-6 of the
            # true one) everywhere, then the exact one (np.hypot's bits, from _hypot: faster than
            # libm's hypot on the quarter or more of the pixels where it may count) there.
            part = dist[r0 : r0 + strip]
            np.multiply(dx, dx, out=part)
            part += np.square(dy)
            np.sqrt(part, out=part)
            # (only those pixels: near a limit of a few pixels, a third or less of the box)
            near_limit = np.flatnonzero((part < limit * 1.001 + 0.01).ravel())
            part.ravel()[near_limit] = _hypot(dx.ravel()[near_limit], dy.ravel()[near_limit])
    if tangent > 0:
        where = None if tangent_where is None else tangent_where[box]
        _tangent_distance(dist, to_edge, labels, crop, (y0, x0), ex, ey, qx, qy, ux, uy, tangent, keep, where,
                          label_base=1)
    # positive inside: times +1 inside and -1 outside (-0.0 at 0, as np.negative), by a table of the mask
    np.multiply(dist, cv2.LUT(np.ascontiguousarray(mask[box]).view(np.uint8), _SIGN), out=dist)
    dist[ey - y0, ex - x0] = -offset  # edge pixels know their side from their coverage
    if boxed:
        if nearest is not None:  # per box pixel, the mask pixel at (or across from) its edge pixel
            inner = np.where(inside[is_edge], band_at[is_edge], partner_at[is_edge])
            nearest["mask_pixel"] = (y0, y1, x0, x1), inner[labels.astype(np.intp) - 1]
        return dist, (y0, y1, x0, x1)
    if y0 == 0 and x0 == 0 and y1 == h and x1 == w:
        sd = dist
    else:
        sd = _far_outside_box(mask)
        sd[box] = dist
    return sd.astype(np.float32, copy=False)


def _exact_signed_distance(mask, band, limit, memo):
    """:func:`signed_distance` of a mask with no edge pixels, whose boundary pixels are ``band``.

    With ``limit``, only on the bounding box of ``band`` grown by ``2 * ceil(limit) + 2``
    (beyond, ``FAR`` with the sign), where an EDT of the box gives the whole image's
    numbers: every pixel's nearest pixel across lies in ``band``. A box grown by twice the
    limit keeps every distance up to ``2 * limit`` exact, for callers that read that far
    (the corners stage clamps at 8 with limit 4). With ``memo``, the complement of a mask
    done before gets its negation.
    """
    if memo is not None:
        for done, sd in memo.setdefault("exact", []):
            if np.array_equal(mask, ~done):
                return -sd
    h, w = mask.shape
    if limit is None:
        sd = signed_distance(mask)
    else:
        margin = 2 * int(np.ceil(limit)) + 2
        rows, cols = np.divmod(band, w)
        y0, y1 = max(int(rows[0]) - margin, 0), min(int(rows[-1]) + margin + 1, h)
        x0, x1 = max(int(cols.min()) - margin, 0), min(int(cols.max()) + margin + 1, w)
        if y0 == 0 and x0 == 0 and y1 == h and x1 == w:
            sd = signed_distance(mask)
        else:
            sd = _far_outside_box(mask)
            sd[y0:y1, x0:x1] = signed_distance(mask[y0:y1, x0:x1])
    if memo is not None:
        memo["exact"].append((mask, sd))
    return sd


#: Pixels at most this far (chamfer distance, pixels) from an edge pixel measure their distance to
#: tangent segments (``subpixel_signed_distance(tangent=...)``); farther ones keep the nearest point's.
#: Beyond a few pixels the nearest point's error (``e^2 / 2d``) is negligible: 4 and 6 measured the
#: same as 16 on 19 OpenMoji (``benchmarks/artefacts.py --zooms 2,8``: PSNR and edge band medians
#: within 0.04 dB / 0.05 levels), and the outline's tangent distances on every line cost 2.7 exact
#: EDTs more than nearest points at 4, 3.5 at 6 and 6.6 at 16 (``benchmarks/speed.py``).
TANGENT_REACH = 4
#: The segments measured: those of the edge pixels within this many pixels (a square) of a pixel's
#: nearest edge pixel.
TANGENT_NEIGHBOURS = 2


def _far_outside_box(mask: np.ndarray) -> np.ndarray:
    """float32 ``FAR`` inside ``mask``, ``-FAR`` outside (one table lookup of the mask's bytes)."""
    return cv2.LUT(np.ascontiguousarray(mask).view(np.uint8), _FAR_SIGNED)


#: By whether a pixel is inside (0, 1): the sign of its distance.
_SIGN = np.full(256, 1.0, np.float32)
_SIGN[0] = -1.0
#: By whether a pixel is inside (0, 1): FAR with that sign.
_FAR_SIGNED = _SIGN * FAR
#: Pixels a strip of the nearest-point distances of :func:`subpixel_signed_distance` holds (its temporaries, a few
#: hundred kB, stay in cache).
_STRIP_PIXELS = 1 << 14


def _tangent_distance(dist, to_edge, labels, edge, origin, ex, ey, qx, qy, ux, uy, half, keep=None, where=None,
                      label_base=0):
    """Lower ``dist`` (unsigned, on the box at ``origin``) to the distance to the nearest tangent segment.

    Each edge pixel's segment runs through its edge point ``(qx, qy)`` along the edge
    (perpendicular to the unit normal ``(ux, uy)``), ``half`` pixels either side. Pixels that are
    no edge pixel and lie within :data:`TANGENT_REACH` of one measure their distance to the
    segments of the edge pixels around their nearest edge pixel (``labels``, indices into the
    edge arrays; :data:`TANGENT_NEIGHBOURS`): the nearest one by pixel-centre distance is within
    a pixel or two, along the edge, of the one whose segment is nearest. The result never
    exceeds the nearest-point distance it replaces. With ``keep`` (a dict), the image indices and
    old values of the pixels measured go to ``keep["changed"]``. ``where`` (box-sized bool,
    optional): only those pixels are measured. ``label_base``: the label of the first edge pixel
    (OpenCV's labels count from 1).

    The work follows the segments that exist: each edge pixel lists the edge pixels of its
    square (a thin curve: a few of its 25 places), and the pixels, sorted by how many their
    nearest edge pixel lists, measure the j-th of them as one prefix of that order. Then each
    pixel tries its 8 neighbours' best segments, twice; a segment it has measured already
    cannot lower its distance (a segment gives the same float32 distance each time, and only a
    smaller one replaces the best), so only segments outside its square are measured, and the
    second round only those of the neighbours whose best segment the first round changed (a
    few dozen pixels an image). Every pixel ends with the distance, and the segment, that
    measuring each candidate in turn gives.
    """
    bh, bw = edge.shape
    todo = (to_edge <= TANGENT_REACH) & ~edge
    if where is not None:
        todo &= where
    todo = np.flatnonzero(todo.ravel())
    if todo.size == 0:
        return
    r = TANGENT_NEIGHBOURS
    # Edge pixel indices as a box-sized plane framed by r (len(e): none).
    fw = bw + 2 * r
    n = len(ex)
    plane = np.full((bh + 2 * r) * fw, n, np.int32)
    at = (ey - origin[0] + r) * fw + (ex - origin[1] + r)
    plane[at] = np.arange(n, dtype=np.int32)
    # Each edge pixel's segment (point x, y and unit normal x, y), the last one far away: none.
    # (one row of 16 bytes per segment: np.take along axis 0 gathers all four in one read, a third
    # faster than four gathers)
    far = np.float32(1e7)
    segment = np.empty((n + 1, 4), np.float32)
    for column, (v, end) in enumerate(((qx, far), (qy, far), (ux, 1.0), (uy, 0.0))):
        segment[:n, column], segment[n, column] = v, end
    h = np.float32(half)
    # The edge pixels in each edge pixel's square, in raster order: members[first[i]:][:listed[i]].
    square = np.array([dy * fw + dx for dy in range(-r, r + 1) for dx in range(-r, r + 1)], np.intp)
    around = plane[at[:, None] + square[None, :]]
    found = around != n
    listed = found.sum(axis=1)  # at least 1: an edge pixel lies in its own square
    members = around[found].astype(np.intp)
    first = np.cumsum(listed) - listed
    del around, found
    nearest = labels.ravel()[todo].astype(np.intp)
    if label_base:
        nearest -= label_base
    ty, tx = np.divmod(todo, bw)
    fx = (tx + origin[1]).astype(np.float32)
    fy = (ty + origin[0]).astype(np.float32)

    # The square: the pixels by decreasing count of their nearest edge pixel's segments (a radix
    # sort of small integers), so that the j-th segments are measured on one prefix.
    count = listed[nearest]
    order = np.argsort(np.uint8(len(square)) - count.astype(np.uint8), kind="stable")
    prefix = np.searchsorted(-count[order], -np.arange(len(square)), side="left")  # how many have > j
    sorted_x, sorted_y = fx[order], fy[order]
    best = dist.ravel()[todo[order]]
    best_k = nearest[order]  # whose point gave the distance so far
    base = first[best_k]
    for j in range(len(square)):
        m = int(prefix[j])
        if m == 0:
            break
        k = members[base[:m] + j]
        d = _segment_distance(sorted_x[:m], sorted_y[:m], k, segment, h)
        b = best[:m]
        better = d < b
        np.minimum(b, d, out=b)  # in place: best's first m
        np.copyto(best_k[:m], k, where=better)
    del members, first, base, sorted_x, sorted_y
    best[order], best_k[order] = best.copy(), best_k.copy()  # back to raster order: neighbours lie near in memory

    def measure(k, sel):
        """Lower best at the pixels sel to their distances to the segments k."""
        d = _segment_distance(fx[sel], fy[sel], k, segment, h)
        b = best[sel]
        better = d < b
        best[sel] = np.minimum(b, d)
        best_k[sel] = np.where(better, k, best_k[sel])

    # Then each pixel tries its 8 neighbours' best segments (twice): in a line a few pixels
    # thick the nearest edge pixel by centre distance can lie on the far side (a tie), and
    # none of the segments around it is the near side's.
    here = (ty + r) * fw + (tx + r)
    ky = np.append(ey, np.int64(-4 * r - 4)).astype(np.int32)  # none: outside every square
    kx = np.append(ex, np.int64(-4 * r - 4)).astype(np.int32)
    cy, cx = ky[nearest] + np.int32(r), kx[nearest] + np.int32(r)  # the square's far corner
    side = np.uint32(2 * r)
    offsets = [dy * fw + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]
    plane[here] = best_k
    before = best_k.copy()
    # The coordinates (y, x) of the edge pixel whose segment each place of the plane offers, as
    # one pair of int16 (int32 past 2^14 pixels) read as one number: one gather and one
    # subtraction test both axes.
    small = max(origin[0] + bh, origin[1] + bw) + 4 * r + 8 < 2**14
    coordinate, pair, unsigned = (np.int16, np.int32, np.uint16) if small else (np.int32, np.int64, np.uint32)
    yx = np.full((plane.size, 2), -4 * r - 4, coordinate)
    yx[at, 0], yx[at, 1] = ey, ex
    yx[here, 0], yx[here, 1] = ky[best_k], kx[best_k]
    yx = yx.view(pair).ravel()
    corner = np.empty((len(todo), 2), coordinate)
    corner[:, 0], corner[:, 1] = cy, cx
    for offset in offsets:
        g = here + offset
        # (far corner - coordinate) as unsigned is at most 2r exactly inside the square
        outside = (corner - yx[g].view(coordinate).reshape(-1, 2)).view(unsigned) > unsigned(2 * r)
        sel = np.flatnonzero(outside.view(np.uint16).ravel() != 0)  # either axis (np.nonzero is fastest on bool)
        if sel.size:
            k = plane[g[sel]].astype(np.intp)
            sel, k = sel[k != n], k[k != n]
            if sel.size:
                measure(k, sel)
    # The second round: a neighbour whose best segment the first round left alone offers the one
    # measured then; only the moved ones' new bests are tried, direction by direction as before.
    moved = np.flatnonzero(best_k != before)
    if moved.size:
        plane[here] = np.arange(n + 1, n + 1 + len(todo))  # the pixels' places, as n + 1 + index
        offered, at_moved = best_k[moved], here[moved]
        for offset in offsets:
            p = plane[at_moved - offset].astype(np.intp) - (n + 1)  # the pixels whose neighbour there moved
            ok = p >= 0
            p, k = p[ok], offered[ok]
            new = ((cy[p] - ky[k]).view(np.uint32) > side) | ((cx[p] - kx[k]).view(np.uint32) > side)
            if new.any():
                measure(k[new], p[new])
    if keep is not None:
        keep["changed"] = (ty + origin[0], tx + origin[1]), dist.ravel()[todo].copy()
    dist.ravel()[todo] = best


def _segment_distance(x, y, k, segment, half):
    """Distances (float32) from the points ``(x, y)`` to the tangent segments ``k`` (:func:`_tangent_distance`)."""
    s = np.take(segment, k, axis=0)
    vx = np.subtract(x, s[:, 0])
    vy = np.subtract(y, s[:, 1])
    nx, ny = s[:, 2], s[:, 3]
    across = vx * nx
    across += vy * ny
    along = vy * nx
    along -= vx * ny
    # past the segment's end the rest is along the edge: |along| - half, as along - clip(along)
    np.abs(along, out=along)
    along -= half
    np.maximum(along, 0.0, out=along)
    across *= across
    along *= along
    across += along
    np.sqrt(across, out=across)
    return across


def _hypot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``np.hypot`` of float32 arrays, bit for bit, in two thirds of the time.

    glibc's ``hypotf`` is the float64 square root of the float64 sum of squares (exact
    squares of float32 values), rounded to float32: the same operations on whole arrays.
    """
    x = x.astype(np.float64)
    y = y.astype(np.float64)
    np.multiply(x, x, out=x)
    np.multiply(y, y, out=y)
    x += y
    np.sqrt(x, out=x)
    return x.astype(np.float32)


_NEIGHBOURS = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def neighbour_across(flat_mask: np.ndarray, pixels: np.ndarray, h: int, w: int) -> np.ndarray:
    """For each pixel, an 8-neighbour on the other side of the mask (4-neighbours first).

    Parameters
    ----------
    flat_mask : (h * w,) bool array, the mask raveled.
    pixels : int array of flat indices into it.

    Returns
    -------
    int64 array of flat indices: the first neighbour across in the order of ``_NEIGHBOURS``, or the
    pixel itself where none is. The outline's junction pixels pair with the same neighbours as the
    sub-pixel distance does through it.
    """
    # The mask framed by 2s (off the image: on neither side), so that one gather per
    # direction replaces bounds checks and index arithmetic on both axes. Each pixel's
    # neighbours across make an 8-bit code (bit k: direction k), whose lowest set bit
    # a table turns into the offset of the first of them (0: none, the pixel itself).
    framed = np.full((h + 2, w + 2), 2, np.uint8)
    framed[1:-1, 1:-1] = flat_mask.reshape(h, w)
    framed = framed.ravel()
    # (y + 1) * (w + 2) + (x + 1), less w + 3: each direction reads the framed mask from its
    # offset + w + 3 on (at least 0), with no index sums per direction
    at = pixels + 2 * (pixels // w)
    other_side = (~flat_mask[pixels]).view(np.uint8)
    code = np.zeros(len(pixels), np.uint8)
    for k, (dy, dx) in enumerate(_NEIGHBOURS):
        across = framed[dy * (w + 2) + dx + w + 3 :][at] == other_side
        code |= across.view(np.uint8) << np.uint8(k)
    return pixels + _FIRST_ACROSS[w][code]


class _FirstAcross(dict):
    """Per image width: the flat offset of the first direction set in each 8-bit code (0 for none)."""

    def __missing__(self, w: int) -> np.ndarray:
        offsets = np.array([dy * w + dx for dy, dx in _NEIGHBOURS], np.int64)
        codes = np.arange(256)
        first = np.zeros(256, np.int64)
        for k in range(7, -1, -1):  # the lowest set bit wins
            first = np.where((codes >> k) & 1, offsets[k], first)
        if len(self) > 16:
            self.clear()
        self[w] = first
        return first


_FIRST_ACROSS = _FirstAcross()


def _edge_offset(ux: np.ndarray, uy: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Distance from a pixel centre to a straight edge of unit normal (ux, uy) covering a fraction a.

    Positive when the centre lies outside (a < 0.5). Gustavson and Strand (2011), eq. 4.
    """
    gx, gy = np.abs(ux), np.abs(uy)
    hi, lo = np.maximum(gx, gy), np.minimum(gx, gy)
    flat = hi < 1e-6
    hi = np.where(flat, 1.0, hi)
    lo = np.where(flat, 0.0, lo)
    a1 = 0.5 * lo / hi
    near_out = 0.5 * (hi + lo) - np.sqrt(2.0 * hi * lo * a)
    middle = (0.5 - a) * hi
    near_in = -0.5 * (hi + lo) + np.sqrt(2.0 * hi * lo * (1.0 - a))
    return np.where(a < a1, near_out, np.where(a < 1.0 - a1, middle, near_in)).astype(np.float32)
