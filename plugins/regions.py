"""RegSDF: four region fields, four index channels and the colour LUT (paper 3.3).

Field k is the signed distance to the union of the regions with ID k, normalised like
an SDF (0.5 on region boundaries), computed at input resolution and area-downsampled.
Index channel k holds, at each texel centre, the LUT index of the nearest region with
ID k (read from the edge pixels the field's distance measured to, see
:func:`_nearest_region_pixel`). Since nearby regions never share an ID (see the colouring
stage), that is the region whose field the renderer reads there.
"""

from __future__ import annotations

import cv2
import numpy as np

from mcdf import hookimpl
from mcdf.distance import FAR, nearest_source
from mcdf.geometry import per_pixel, texel_centres
from mcdf.model import N_REGION_IDS
from mcdf.stages import FlatImage


def region_channels(
    layer: FlatImage,
    regions: np.ndarray,
    region_ids: np.ndarray,
    region_lut_index: np.ndarray,
    *,
    spread: float,
    size: tuple[int, int],
) -> tuple[np.ndarray, np.ndarray]:
    """Build the RegSDF channels.

    Parameters
    ----------
    layer : FlatImage
        The colour layer the regions were cut from (with its antialiased source, edges
        are placed with sub-pixel accuracy).
    regions : (H, W) ndarray of int
        Region label of every pixel, 0..R-1.
    region_ids : (R,) ndarray of uint8
        ID 1..4 of each region.
    region_lut_index : (R,) ndarray of int
        LUT colour of each region.
    spread : float
        Pixels (input resolution) from a boundary to where a field saturates at 0 or 1.
    size : (width, height)
        Field resolution.

    Returns
    -------
    fields : (4, h, w) ndarray of float32 in [0, 1]
    indices : (4, h, w) ndarray of uint8
    """
    width, height = size
    h, w = regions.shape
    id_map = per_pixel(region_ids, regions)
    rows, cols = texel_centres(h, height), texel_centres(w, width)
    fields = np.zeros((N_REGION_IDS, height, width), np.float32)
    indices = np.zeros((N_REGION_IDS, height, width), np.uint8)
    region_lut_index = np.asarray(region_lut_index)
    memo = {}  # what one ID's distances leave for another's (the complement of an ID covered by outlines)
    for k in range(N_REGION_IDS):
        mask = id_map == k + 1
        if not mask.any():
            continue  # unused ID: field 0 everywhere, index 0
        # The field saturates `spread` pixels from the edge: only distances up to there count,
        # and only on the box the distance returns (beyond it, FAR with the mask's sign: the
        # saturated values, one table lookup of the mask).
        # One colour among this ID's regions (most IDs): the nearest region's colour is that one,
        # and the distance need not say which region each pixel's edge pixel belongs to.
        # (Regions of this ID absent from the map, if any, change nothing: the lookup below
        # finds present regions only, so it gives the same answer, just slower.)
        colours = np.unique(region_lut_index[region_ids == k + 1])
        near = {}
        sd = layer.signed_distance(mask, limit=spread, memo=memo, boxed=True,
                                   nearest=near if len(colours) > 1 else None)
        if isinstance(sd, tuple):  # (a layer without a source returns the plain distance)
            sd, (y0, y1, x0, x1) = sd
        else:
            y0, y1, x0, x1 = 0, h, 0, w
        if (y0, y1, x0, x1) == (0, h, 0, w):
            n = _normalised(sd, spread)
        else:
            # The saturated values around the box, the box's own normalised in place there.
            n = np.empty((h, w), np.float32)
            far = _normalised(_FAR_BY_SIDE, spread)
            for part in (np.s_[:y0], np.s_[y1:], np.s_[y0:y1, :x0], np.s_[y0:y1, x1:]):
                if mask[part].size:
                    cv2.LUT(mask[part].view(np.uint8), far, dst=n[part])
            _normalised(sd, spread, out=n[y0:y1, x0:x1])
        fields[k] = cv2.resize(n, (width, height), interpolation=cv2.INTER_AREA)
        if len(colours) == 1:
            indices[k] = colours[0]
            continue
        indices[k] = region_lut_index[regions.ravel()[_nearest_region_pixel(mask, rows, cols, near)]]
    return fields, indices


def _nearest_region_pixel(mask: np.ndarray, rows: np.ndarray, cols: np.ndarray, near: dict) -> np.ndarray:
    """At the texel centres ``np.ix_(rows, cols)``, a pixel (flat index) of the nearest region of ``mask``.

    Inside the mask the pixel itself. Outside, near the mask's regions (on the distance's box, within
    its limit and a few pixels of their edges), the mask pixel at the edge pixel the distance
    measured to (``near["mask_pixel"]``: the regions of one ID lie apart, so the nearest edge pixel
    is the nearest region's). Beyond the box, where the field is 0 and a renderer reads no index,
    the answer of the nearest texel that has one (a lookup on the texel grid, a quarter of the
    pixels' at 2 pixels a texel). Without edge pixels (a mask the outline covers all round),
    ``nearest_source``'s lookup on the pixels.
    """
    h, w = mask.shape
    if "mask_pixel" not in near:
        return nearest_source(mask, at=(rows, cols))
    (y0, y1, x0, x1), pixel = near["mask_pixel"]
    found = rows[:, None] * w + cols[None, :]  # inside: the texel centre itself
    known = mask[np.ix_(rows, cols)]
    in_rows, in_cols = np.flatnonzero((rows >= y0) & (rows < y1)), np.flatnonzero((cols >= x0) & (cols < x1))
    boxed = np.zeros(known.shape, bool)
    boxed[np.ix_(in_rows, in_cols)] = True
    boxed &= ~known
    found[boxed] = pixel[np.ix_(rows[in_rows] - y0, cols[in_cols] - x0)][boxed[np.ix_(in_rows, in_cols)]]
    known |= boxed
    if not known.all():
        found = found.ravel()[nearest_source(known)]
    return found


def _normalised(sd: np.ndarray, spread: float, out: np.ndarray | None = None) -> np.ndarray:
    """``clip(0.5 + sd / (2 spread), 0, 1)`` in float32 (a new array, or into ``out``)."""
    n = np.divide(sd, np.float32(2.0 * spread), out=out, dtype=np.float32)
    n += np.float32(0.5)  # in float32 and in place
    np.maximum(np.float32(0.0), n, out=n)  # np.clip's bits (no NaN here), in half its time
    np.minimum(n, np.float32(1.0), out=n)
    return n


#: By whether a pixel is inside (0, 1), the distance beyond the box of ``signed_distance(boxed=True)``, as a byte table.
_FAR_BY_SIDE = np.where(np.arange(256) == 0, -FAR, FAR).astype(np.float32)


@hookimpl
def mcdf_register_stages(register):
    register("regions", "regsdf", region_channels, description="Four region SDFs, index channels and LUT")
