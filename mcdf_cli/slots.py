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
    k, h, w = fields.shape
    if h < 2 or w < 2:
        return np.arange(k)
    sampled = np.stack([cv2.resize(np.asarray(f, np.float32), (2 * w, 2 * h), interpolation=cv2.INTER_LINEAR)
                        for f in fields])
    if hidden is not None and hidden.shape != sampled.shape[1:]:
        hidden = None
    # Which class leads and which classes tie for second place do not depend on the order, nor
    # does G: only the orientation does. So the flipping pairs are gathered once, by the pair of
    # (leader, runners-up) keys either side with their summed weight, and each order is a lookup.
    key, g = _keys(sampled)
    seen = np.ones(g.shape, bool) if hidden is None else ~hidden
    n_keys = k << k
    weights = np.zeros((n_keys, n_keys))
    for axis in (0, 1):
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis], b[axis] = slice(1, None), slice(None, -1)
        ka, kb = key[tuple(a)], key[tuple(b)]
        weight = np.minimum(g[tuple(a)], g[tuple(b)]) - FLIP_MARGIN
        pick = (ka != kb) & (weight > 0) & seen[tuple(a)] & seen[tuple(b)]
        np.add.at(weights, (ka[pick], kb[pick]), weight[pick])
    leader, runners = np.divmod(np.arange(n_keys), 1 << k)
    costs = {}
    for order in itertools.permutations(range(k)):
        slot = np.argsort(order)  # slot of each class
        ahead = np.zeros(n_keys, bool)  # S > 0: the leader's slot is below the runner-up's
        for key_value in range(n_keys):
            classes = [c for c in range(k) if runners[key_value] >> c & 1]
            if classes:
                ahead[key_value] = slot[leader[key_value]] < min(slot[c] for c in classes)
        costs[order] = float(weights[ahead[:, None] != ahead[None, :]].sum())
    identity = tuple(range(k))
    best = min(costs, key=lambda order: (costs[order], order != identity, order))
    if costs[identity] - costs[best] < max(MIN_GAIN, 0.1 * costs[identity]):
        best = identity  # no file changes for a few samples' worth
    return np.array(best)


def _keys(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: ``leader * 2^k + (bit mask of the classes tied for second place)``, and G."""
    k = f.shape[0]
    s1 = np.argmax(f, axis=0)
    top = np.take_along_axis(f, s1[None], 0)[0]
    rest = f.copy()
    np.put_along_axis(rest, s1[None], -np.inf, 0)
    second = rest.max(axis=0)
    runners = np.zeros(s1.shape, np.int64)
    for c in range(k):
        runners |= (rest[c] == second).astype(np.int64) << c
    return s1.astype(np.int64) * (1 << k) + runners, top - second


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
