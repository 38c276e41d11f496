"""The encoder's slot order (mcdf.slots.slot_order): no seam through a fill."""

import numpy as np

from mcdf.slots import _flip_cost, slot_order


def bands(width=96, height=200, stripe=(44, 52), spread=8.0):
    """Fields of three vertical bands A | R | B (R a narrow stripe), in slots 0, 1, 2; slot 3 unused."""
    x = np.arange(width, dtype=np.float32) + 0.5
    lo, hi = stripe
    d_a = lo - x                          # signed distance, positive inside A (x < lo)
    d_r = np.minimum(x - lo, hi - x)      # inside R
    d_b = x - hi                          # inside B
    fields = np.zeros((4, height, width), np.float32)
    for k, d in enumerate((d_a, d_r, d_b)):
        fields[k] = np.clip(0.5 + d / (2 * spread), 0, 1)
    return fields


def test_a_stripe_between_two_fills_leaves_the_middle_slot():
    fields = bands()
    assert _flip_cost(np.stack([np.repeat(np.repeat(f, 2, 0), 2, 1) for f in fields])) > 0  # R in slot 1: a seam
    order = list(slot_order(fields))
    slot = {cls: order.index(cls) for cls in range(4)}  # the slot each class moves to
    # A and B, whose fields cross inside R, end on the same side of R
    assert (slot[0] < slot[1]) == (slot[2] < slot[1])
    assert _flip_cost(np.stack([np.repeat(np.repeat(f, 2, 0), 2, 1) for f in fields[order]])) == 0


def test_fields_without_seams_keep_their_slots():
    fields = bands()[[1, 0, 2, 3]]  # R already in slot 0
    assert list(slot_order(fields)) == [0, 1, 2, 3]
    assert list(slot_order(np.zeros((4, 8, 8), np.float32))) == [0, 1, 2, 3]
