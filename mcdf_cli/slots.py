"""The order of the region ID classes over the four slots (issue 13: no seam through a fill).

Any permutation of the four IDs is as valid a colouring as the colouring stage's (the same
classes of regions, the same fields): :func:`slot_order` picks the one whose fields the
renderer's rule (spec #render-shading) draws with the fewest seams, and the encoder applies it
to whatever the ``regions`` stage returned.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np

#: Adjacent samples whose oriented difference S changes sign with both |S| above this (field
#: units; a true boundary crosses with |S| below 1/8 at half-texel steps for spread 4) are a flip.
FLIP_MARGIN = 0.08

#: Least flip weight (field units summed over half-texel sample pairs) a new slot order must save.
MIN_GAIN = 64.0


def slot_order(fields: np.ndarray, hidden: np.ndarray | None = None) -> np.ndarray:
    """The order of the four ID classes over the slots that draws fewest seams (identity unless clearly better).

    The renderer (spec #render-shading) orients ``G = f[s1] - f[s2]`` by slot order, ``S = G`` if
    ``s1 < s2`` else ``-G``, and ramps over ``fwidth(S)``. Inside a region (``s1`` fixed) the
    runner-up ``s2`` changes wherever two other fields cross (the medial line between two
    neighbours: a stroke between two fills, the far side of a triple junction); when the two
    lie on opposite sides of ``s1`` in slot order, ``S`` jumps from ``-G`` to ``+G``, ``fwidth(S)``
    is about ``2G`` to ``4G`` and ``t`` drops to 0.75: a dotted hairline of the runner-up's colour
    through the fill. Any permutation of the slots is as valid a colouring (the same classes, the
    same fields), so the one with the least flip weight over the fields sampled at half-texel
    steps (the weight: the smaller ``|S|`` of each flipping pair, less ``FLIP_MARGIN``) is taken,
    when it saves at least ``MIN_GAIN`` and a tenth of the identity's weight.

    Parameters
    ----------
    fields : (4, h, w) float array in [0, 1]
    hidden : (2h, 2w) bool array, optional
        Samples the outline covers: a flip there is never seen.
    """
    k = fields.shape[0]
    costs = order_costs(fields, hidden)
    identity = tuple(range(k))
    if not costs:
        return np.arange(k)
    best = min(costs, key=lambda order: (costs[order], order != identity, order))
    if costs[identity] - costs[best] < max(MIN_GAIN, 0.1 * costs[identity]):
        best = identity  # no file changes for a few samples' worth
    return np.array(best)


def order_costs(fields: np.ndarray, hidden: np.ndarray | None = None) -> dict[tuple, float]:
    """The flip weight of every order of the classes over the slots (see :func:`slot_order`).

    Empty where nothing can flip (fields smaller than 2 x 2 texels, or no texel where two
    fields are above 0 or the leading class changes): every order's weight is 0 there.
    """
    k, h, w = fields.shape
    if h < 2 or w < 2:
        return {}
    fields = np.asarray(fields, np.float32)
    if hidden is not None and hidden.shape != (2 * h, 2 * w):
        hidden = None
    # Only the box where a flip can be (_active_box) is sampled: the same samples there as from
    # the whole planes (a 2x bilinear sample reads the texels within one of it; the box's own
    # border samples, clamped, lie where nothing flips), in the same order.
    box = _active_box(fields)
    if box is None:
        return {}
    y0, y1, x0, x1 = box
    sampled = [cv2.resize(np.ascontiguousarray(f[y0:y1, x0:x1]), (2 * (x1 - x0), 2 * (y1 - y0)),
                          interpolation=cv2.INTER_LINEAR) for f in fields]
    if hidden is not None:
        hidden = hidden[2 * y0 : 2 * y1, 2 * x0 : 2 * x1]
    # Which class leads and which classes tie for second place do not depend on the order, nor
    # does G: only the orientation does. So the flipping pairs are gathered once, by the pair of
    # (leader, runners-up) keys either side with their summed weight, and each order is a lookup.
    key, g = _keys(sampled)
    seen = None if hidden is None else ~hidden
    n_keys = k << k
    pairs, weights = [], []
    for axis in (0, 1):
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis], b[axis] = slice(1, None), slice(None, -1)
        a, b = tuple(a), tuple(b)
        ka, kb = key[a], key[b]
        weight = np.minimum(g[a], g[b])
        weight -= np.float32(FLIP_MARGIN)
        pick = (ka != kb) & (weight > 0)
        if seen is not None:
            pick &= seen[a] & seen[b]
        pairs.append(ka[pick].astype(np.intp) * n_keys + kb[pick])
        weights.append(weight[pick])
    # Summed in the samples' order, axis 0 first, as one accumulation (float64).
    weights = np.bincount(np.concatenate(pairs), np.concatenate(weights).astype(np.float64),
                          minlength=n_keys * n_keys).reshape(n_keys, n_keys)
    # Per order (24) and key: does the leader's slot lie below every runner-up's (S > 0)?
    orders = list(itertools.permutations(range(k)))
    slot = np.argsort(np.array(orders), axis=1)  # slot of each class, per order
    leader, runners = np.divmod(np.arange(n_keys), 1 << k)
    member = (runners[:, None] >> np.arange(k)) & 1 == 1  # (n_keys, k)
    runner_slot = np.where(member[None], slot[:, None, :], k).min(axis=2)  # (orders, n_keys)
    ahead = member.any(axis=1)[None] & (slot[:, leader] < runner_slot)
    return {order: float(weights[ahead[i][:, None] != ahead[i][None, :]].sum()) for i, order in enumerate(orders)}


#: Texels of margin around the active texels (:func:`_active_box`).
_BOX_MARGIN = 2


def _active_box(fields: np.ndarray) -> tuple[int, int, int, int] | None:
    """The texels ``(y0, y1, x0, x1)`` outside which no two samples flip, or None where none can.

    A texel where one field alone is above 0, with the same leading class as its 8 neighbours,
    is quiet: a sample that reads only quiet texels (the 2 x 2 around it) has that one class
    above 0, the others tied at 0, so the same key as its neighbours that do too (adjacent
    samples share a texel, so a leader too). A flip needs a sample that reads a texel that is
    not quiet, within one texel of it: the box of those texels, grown by
    :data:`_BOX_MARGIN`, holds every flipping pair away from its own (clamped) border samples.
    """
    k, h, w = fields.shape
    above = np.zeros((h, w), np.uint8)
    for plane in fields:
        above += plane > 0
    leader = _leader(fields)
    kernel = np.ones((3, 3), np.uint8)
    loud = (above != 1) | (cv2.dilate(leader, kernel) != cv2.erode(leader, kernel))
    rows = np.flatnonzero(loud.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(loud.any(axis=0))
    m = _BOX_MARGIN
    return max(int(rows[0]) - m, 0), min(int(rows[-1]) + m + 1, h), max(int(cols[0]) - m, 0), min(int(cols[-1]) + m + 1, w)


def _leader(fields: np.ndarray) -> np.ndarray:
    """``np.argmax(fields, axis=0)`` as uint8 (the first class holding the largest value; fields hold no NaN).

    On whole planes: a reduction over the first axis of a (k, h, w) array runs k-long inner
    loops per texel, several times as long as k - 1 comparisons of whole planes.
    """
    if len(fields) > 8 or fields.dtype not in (np.float32, np.uint8, np.uint16):
        return np.argmax(fields, axis=0).astype(np.uint8)
    top = fields[0].copy()
    leader = np.zeros(top.shape, np.uint8)
    above = np.empty(top.shape, np.uint8)
    for cls in range(1, len(fields)):
        cv2.compare(fields[cls], top, cv2.CMP_GT, dst=above)  # strictly larger: ties keep the first
        above &= np.uint8(cls)
        cv2.max(leader, above, dst=leader)  # cls exceeds every class before it
        cv2.max(top, fields[cls], dst=top)
    return leader


def _keys(f) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: ``leader * 2^k + (bit mask of the classes tied for second place)``, and G.

    ``f``: the four fields (equal-shape float32 planes). The leader is the first class holding
    the largest value (as ``argmax``), the runners-up the others holding the second largest
    (counted with multiplicity: a tie for the top makes it the second too). On whole planes:
    the two values by a sorting network, the key from which classes hold each (a table).
    """
    a, b, c, d = f
    # OpenCV's min/max/compare (the same values as numpy's, without its NaN handling: fields
    # have none), into few buffers: the planes are large and fresh ones cost page faults.
    hi_ab, hi_cd = cv2.max(a, b), cv2.max(c, d)
    top = cv2.max(hi_ab, hi_cd)
    second = cv2.min(hi_ab, hi_cd, dst=hi_ab)
    low = cv2.min(a, b, dst=hi_cd)
    cv2.max(second, low, dst=second)
    cv2.max(second, cv2.min(c, d, dst=low), dst=second)
    code = np.zeros(top.shape, np.uint8)
    held = np.empty(top.shape, np.uint8)
    for value, shift in ((top, 4), (second, 0)):
        for cls, plane in enumerate(f):
            cv2.compare(plane, value, cv2.CMP_EQ, dst=held)  # 255 where equal
            held &= np.uint8(1 << (shift + cls))
            code |= held
    return cv2.LUT(code, _KEY_TABLE, dst=held), cv2.subtract(top, second, dst=top)


def _key_table() -> np.ndarray:
    """``(classes at the top) << 4 | (classes at the second value)`` -> the key of :func:`_keys`."""
    table = np.zeros(256, np.uint8)
    for at_top in range(1, 16):
        leader = (at_top & -at_top).bit_length() - 1
        for at_second in range(16):
            table[at_top << 4 | at_second] = leader << 4 | (at_second & ~(1 << leader))
    return table


_KEY_TABLE = _key_table()


def _flip_cost(f: np.ndarray, hidden: np.ndarray | None = None) -> float:
    """Flip weight of the slot order of ``f`` (see :func:`slot_order`)."""
    s1 = np.argmax(f, axis=0)
    top = np.take_along_axis(f, s1[None], 0)[0]
    rest = f.copy()
    np.put_along_axis(rest, s1[None], -np.inf, 0)
    s2 = np.argmax(rest, axis=0)
    g = top - np.take_along_axis(rest, s2[None], 0)[0]
    oriented = np.where(s1 < s2, g, -g)
    seen = np.ones(oriented.shape, bool) if hidden is None else ~hidden
    cost = 0.0
    for a, b, ok in ((oriented[:, 1:], oriented[:, :-1], seen[:, 1:] & seen[:, :-1]),
                     (oriented[1:], oriented[:-1], seen[1:] & seen[:-1])):
        flip = ((a > 0) != (b > 0)) & ok
        weight = np.minimum(np.abs(a), np.abs(b)) - FLIP_MARGIN
        cost += float(weight[flip & (weight > 0)].sum())
    return cost
