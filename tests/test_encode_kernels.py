"""The encoder's fast kernels (slot order, region graph, ...) give the results of the plain ones they replace.

Each reference below is the code as first written (whole-array numpy, a Python loop per
permutation, ...); the fast versions must agree exactly, on random inputs with many ties
and on fields of drawn sprites.
"""

import itertools

import cv2
import numpy as np
import pytest

import mcdf
from mcdf import slots, testing


def reference_keys(f):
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


def reference_slot_order(fields, hidden=None):
    k, h, w = fields.shape
    if h < 2 or w < 2:
        return np.arange(k)
    sampled = np.stack([cv2.resize(np.asarray(f, np.float32), (2 * w, 2 * h), interpolation=cv2.INTER_LINEAR)
                        for f in fields])
    if hidden is not None and hidden.shape != sampled.shape[1:]:
        hidden = None
    key, g = reference_keys(sampled)
    seen = np.ones(g.shape, bool) if hidden is None else ~hidden
    n_keys = k << k
    weights = np.zeros((n_keys, n_keys))
    for axis in (0, 1):
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis], b[axis] = slice(1, None), slice(None, -1)
        ka, kb = key[tuple(a)], key[tuple(b)]
        weight = np.minimum(g[tuple(a)], g[tuple(b)]) - slots.FLIP_MARGIN
        pick = (ka != kb) & (weight > 0) & seen[tuple(a)] & seen[tuple(b)]
        np.add.at(weights, (ka[pick], kb[pick]), weight[pick])
    leader, runners = np.divmod(np.arange(n_keys), 1 << k)
    costs = {}
    for order in itertools.permutations(range(k)):
        slot = np.argsort(order)
        ahead = np.zeros(n_keys, bool)
        for key_value in range(n_keys):
            classes = [c for c in range(k) if runners[key_value] >> c & 1]
            if classes:
                ahead[key_value] = slot[leader[key_value]] < min(slot[c] for c in classes)
        costs[order] = float(weights[ahead[:, None] != ahead[None, :]].sum())
    identity = tuple(range(k))
    best = min(costs, key=lambda order: (costs[order], order != identity, order))
    if costs[identity] - costs[best] < max(slots.MIN_GAIN, 0.1 * costs[identity]):
        best = identity
    return np.array(best)


def random_fields(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for i in range(count):
        h, w = (int(v) for v in rng.integers(2, 48, 2))
        fields = rng.random((4, h, w)).astype(np.float32)
        if i % 3 == 0:  # many exact ties, for the top and for second place
            fields = np.round(fields * 3) / 3
        if i % 4 == 1:  # smooth fields whose orders differ: a real chance of a better slot order
            y, x = np.mgrid[0:h, 0:w].astype(np.float32)
            centres = rng.uniform(0, max(h, w), (4, 2))
            fields = np.stack([np.clip(1 - np.hypot(y - cy, x - cx) / (0.4 * max(h, w)), 0, 1)
                               for cy, cx in centres]).astype(np.float32)
        if i % 5 == 2:  # a stripe between two fills in the middle slot: a seam another order removes
            h, w = int(rng.integers(60, 200)), int(rng.integers(60, 120))
            x = np.arange(w, dtype=np.float32) + 0.5
            lo = float(rng.integers(10, w - 20))
            hi = lo + float(rng.integers(4, 12))
            fields = np.zeros((4, h, w), np.float32)
            for k, d in zip(rng.permutation(3)[[0, 1, 2]] if i % 10 == 7 else (0, 1, 2),
                            (lo - x, np.minimum(x - lo, hi - x), x - hi)):
                fields[k] = np.clip(0.5 + d / 16.0, 0, 1)
        hidden = rng.random((2 * h, 2 * w)) < 0.2 if i % 2 else None
        yield fields, hidden


@pytest.mark.parametrize("seed", [0, 1])
def test_slot_order_is_the_reference(seed):
    changed = 0
    for fields, hidden in random_fields(seed, 60):
        expected = reference_slot_order(fields, hidden)
        assert np.array_equal(slots.slot_order(fields, hidden), expected)
        changed += not np.array_equal(expected, np.arange(4))
        sampled = [cv2.resize(f, (2 * fields.shape[2], 2 * fields.shape[1])) for f in fields]
        key, g = slots._keys(sampled)
        ref_key, ref_g = reference_keys(np.stack(sampled))
        assert np.array_equal(key, ref_key) and np.array_equal(g, ref_g)
    assert changed  # the cases include orders other than the identity


def test_slot_order_of_encoded_sprites_is_the_reference(monkeypatch):
    seen = []
    fast = slots.slot_order

    def both(fields, hidden=None):
        order = fast(fields, hidden)
        seen.append(np.array_equal(order, reference_slot_order(fields, hidden)))
        return order

    monkeypatch.setattr(slots, "slot_order", both)
    mcdf.encode(testing.smiley(128), size=64, fit=False)
    rings = testing.draw((160, 160), [testing.disc(80, 80, 60, (200, 40, 40, 255)),
                                      testing.disc(80, 80, 40, (40, 200, 40, 255)),
                                      testing.disc(80, 80, 20, (40, 40, 200, 255)),
                                      testing.line((0, 80), (160, 80), 6, (250, 220, 30, 255))])
    mcdf.encode(rings, size=80, outline_metric="none", fit=False)
    assert seen and all(seen)
