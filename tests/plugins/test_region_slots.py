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


def test_the_active_box_gives_the_whole_planes_weights(monkeypatch):
    # order_costs samples only the box where a flip can be: every order's weight is the one the
    # whole planes give, bit for bit, on real fields (the bundled emoji's, with and without their
    # outline's samples hidden) and on the synthetic bands
    from pathlib import Path

    import mcdf
    from mcdf import slots

    examples = Path(__file__).resolve().parents[2] / "examples" / "openmoji"
    cases = [(bands(), None), (bands()[[1, 0, 2, 3]], None)]
    for name, size in (("1F409", 128), ("1F365", 128), ("1F6D1", 96)):
        path = examples / f"{name}.svg"
        if not path.exists():
            continue
        image = mcdf.encode(mcdf.load_image(path, input_size=2 * size), size=size, fit=False)
        fields = image.region_fields.astype(np.float32) / 255
        hidden = np.repeat(np.repeat(image.outline > 200, 2, 0), 2, 1)
        cases += [(fields, None), (fields, hidden)]
    boxes = [slots._active_box(f) for f, _ in cases]
    assert any(b is not None and (b[1] - b[0]) * (b[3] - b[2]) < f.shape[1] * f.shape[2] for b, (f, _) in zip(boxes, cases))
    cropped = [slots.order_costs(f, h) for f, h in cases]
    monkeypatch.setattr(slots, "_active_box", lambda f: (0, f.shape[1], 0, f.shape[2]))
    whole = [slots.order_costs(f, h) for f, h in cases]
    assert cropped == whole
    assert any(max(c.values()) > 0 for c in whole)
