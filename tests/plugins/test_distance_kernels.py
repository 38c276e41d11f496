"""The distance, region and flatten kernels give the same results as the slow, obvious ones they replace."""

import cv2
import numpy as np
import pytest


def reference_nearest_source(mask: np.ndarray, at=None) -> np.ndarray:
    """nearest_source as first written: OpenCV's labels on the whole image, one table lookup per pixel."""
    sources = np.flatnonzero(mask.ravel())
    _, labels = cv2.distanceTransformWithLabels((~mask).view(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    if at is not None:
        labels = labels[np.ix_(*at)]
    return np.concatenate(([0], sources))[labels.astype(np.intp)]


def nearest_source_masks(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for i in range(count):
        h, w = (int(v) for v in rng.integers(1, 70, 2))
        kind = i % 4
        if kind == 0:  # noise of any density
            mask = rng.random((h, w)) < rng.uniform(0.01, 0.99)
        elif kind == 1:  # dense sources around a few noisy holes (the bounding-box path)
            mask = np.ones((h, w), bool)
            for _ in range(int(rng.integers(1, 4))):
                y, x, r = int(rng.integers(0, h)), int(rng.integers(0, w)), int(rng.integers(1, 12))
                box = (slice(max(0, y - r), y + r), slice(max(0, x - r), x + r))
                mask[box] = rng.random(mask[box].shape) < 0.2
        elif kind == 2:  # thin lines of non-sources (outlines, antialiased edges)
            mask = np.ones((h, w), np.uint8)
            cv2.line(mask, tuple(int(v) for v in rng.integers(0, 70, 2)), tuple(int(v) for v in rng.integers(0, 70, 2)), 0,
                     int(rng.integers(1, 6)))
            mask = mask.astype(bool)
        else:  # a few sources, or a few holes
            mask = np.zeros((h, w), bool)
            mask[rng.integers(0, h, 3), rng.integers(0, w, 3)] = True
            if rng.random() < 0.5:
                mask = ~mask
        if mask.any():
            at = None
            if rng.random() < 0.5:
                at = (np.sort(rng.integers(0, h, int(rng.integers(1, h + 1)))),
                      np.sort(rng.integers(0, w, int(rng.integers(1, w + 1)))))
            yield mask, at


@pytest.mark.parametrize("seed", [0, 1])
def test_nearest_source_is_the_whole_image_one(seed):
    from mcdf.distance import nearest_source, nearest_value

    rng_of = np.random.default_rng(seed + 100)
    for mask, at in nearest_source_masks(seed, 400):
        ours, reference = nearest_source(mask, at=at), reference_nearest_source(mask, at)
        assert ours.dtype == reference.dtype and np.array_equal(ours, reference)
        # of=: the whole map's answers at the pixels asked for (any order, repeats, sources too)
        of = rng_of.integers(0, mask.size, int(rng_of.integers(0, 2 * mask.size + 1)))
        some = nearest_source(mask, of=of)
        assert some.dtype == np.int64 and np.array_equal(some, reference_nearest_source(mask, None).ravel()[of])
        # nearest_value: the nearest source's value, as looked up through the whole map
        values = rng_of.random(int(mask.sum())).astype(np.float32)
        image = np.zeros(mask.size, np.float32)
        image[mask.ravel()] = values
        assert np.array_equal(nearest_value(mask, values), image[reference_nearest_source(mask, None)])
    everywhere = np.ones((5, 7), bool)
    assert np.array_equal(nearest_source(everywhere), np.arange(35).reshape(5, 7))
    assert np.array_equal(nearest_source(everywhere, of=np.array([3, 0, 34])), [3, 0, 34])
    with pytest.raises(ValueError):
        nearest_source(np.zeros((5, 7), bool))


def reference_touching_conflicts(regions, ids, colours):
    """touching_conflicts as first written: per pixel pair, on whole ID and colour maps."""
    found = set()
    h, w = regions.shape
    id_map, colour_map = ids[regions], np.asarray(colours)[regions]
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        window_a = (slice(0, h - dy), slice(max(0, -dx), w - max(0, dx)))
        window_b = (slice(dy, h), slice(max(0, dx), w - max(0, -dx)))
        bad = (id_map[window_a] == id_map[window_b]) & (colour_map[window_a] != colour_map[window_b])
        pa, pb = regions[window_a][bad], regions[window_b][bad]
        found.update((int(min(a, b)), int(max(a, b))) for a, b in zip(pa, pb))
    return found


def test_touching_conflicts_are_the_pixel_ones():
    from mcdf.api import touching_conflicts

    rng = np.random.default_rng(8)
    for _ in range(60):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        n = int(rng.integers(1, 12))
        regions = rng.integers(0, n, (h, w)).astype(np.int32)
        if rng.random() < 0.5:
            regions = cv2.resize(regions.astype(np.uint8), (w * 3, h * 3), interpolation=cv2.INTER_NEAREST).astype(np.int32)
        ids = rng.integers(1, 3, n).astype(np.uint8)
        colours = rng.integers(0, 3, n)
        assert touching_conflicts(regions, ids, colours) == reference_touching_conflicts(regions, ids, colours)


def test_neighbour_across_is_the_first_of_the_eight():
    from mcdf.distance import _NEIGHBOURS, neighbour_across

    rng = np.random.default_rng(9)
    for _ in range(40):
        h, w = (int(v) for v in rng.integers(1, 30, 2))
        mask = rng.random((h, w)) < rng.uniform(0.1, 0.9)
        pixels = np.flatnonzero(np.ones(h * w, bool))
        expected = []
        for p in pixels:
            y, x = divmod(int(p), w)
            across = [(y + dy) * w + (x + dx) for dy, dx in _NEIGHBOURS
                      if 0 <= y + dy < h and 0 <= x + dx < w and mask[y + dy, x + dx] != mask[y, x]]
            expected.append(across[0] if across else p)
        assert np.array_equal(neighbour_across(mask.ravel(), pixels, h, w), np.array(expected, np.int64))


def test_float64_hypot_is_numpys():
    from mcdf.distance import _hypot

    rng = np.random.default_rng(10)
    x = (rng.integers(-600, 600, 200_000) + rng.random(200_000)).astype(np.float32)
    y = np.concatenate([(rng.standard_normal(100_000) * 3), rng.integers(-600, 600, 100_000) - rng.random(100_000)]).astype(np.float32)
    assert np.array_equal(_hypot(x, y), np.hypot(x, y))


def reference_unmix(observed, nearest, palette, *, tolerance=0.06, chunk=8192):
    """flatten's _unmix as first written: the residual as a norm over the 4-long channel axis."""
    out = nearest.copy()
    explained = np.zeros(len(observed), bool)
    for start in range(0, len(observed), chunk):
        c = observed[start : start + chunk]
        a = palette[nearest[start : start + chunk]]
        towards = palette[None, :, :] - a[:, None, :]
        norm2 = np.einsum("npk,npk->np", towards, towards)
        offset = c - a
        alpha = np.clip(np.einsum("nk,npk->np", offset, towards) / np.maximum(norm2, 1e-12), 0.0, 1.0)
        residual = np.linalg.norm(offset[:, None, :] - alpha[..., None] * towards, axis=2)
        residual[norm2 < 1e-6] = np.linalg.norm(offset, axis=1)[:, None].repeat(norm2.shape[1], 1)[norm2 < 1e-6]
        best = np.argmin(residual, axis=1)
        rows = np.arange(len(c))
        out[start : start + chunk] = np.where(alpha[rows, best] > 0.5, best, nearest[start : start + chunk])
        explained[start : start + chunk] = residual[rows, best] <= tolerance
    return out, explained


def test_unmix_is_the_first_one():
    from mcdf.plugins.flatten import _unmix

    rng = np.random.default_rng(11)
    for n, p in ((1, 1), (50, 3), (9000, 12), (20000, 40)):
        palette = rng.random((p, 4)).astype(np.float32)
        if p > 2:
            palette[1] = palette[0]  # a repeated colour: zero-length mixing lines
        nearest = rng.integers(0, p, n)
        mix = rng.random((n, 1)).astype(np.float32)
        observed = (mix * palette[nearest] + (1 - mix) * palette[rng.integers(0, p, n)]
                    + rng.normal(0, 0.03, (n, 4))).astype(np.float32)
        for ours, reference in zip(_unmix(observed, nearest, palette), reference_unmix(observed, nearest, palette)):
            assert ours.dtype == reference.dtype and np.array_equal(ours, reference)


def reference_tangent_distance(dist, to_edge, labels, edge, origin, ex, ey, qx, qy, ux, uy, half, keep=None,
                               where=None, label_base=0):
    """_tangent_distance as first specified, one pixel and one segment at a time: the segments of the
    square around the pixel's nearest edge pixel in raster order, then two rounds of its 8
    neighbours' best segments (as they stood at the round's start), each measured unless it lies in
    that square, is the pixel's best already or is none; a segment replaces the best only when nearer."""
    from mcdf.distance import TANGENT_NEIGHBOURS, TANGENT_REACH

    bh, bw = edge.shape
    r = TANGENT_NEIGHBOURS
    todo = (to_edge <= TANGENT_REACH) & ~edge
    if where is not None:
        todo &= where
    index = {(int(y), int(x)): i for i, (y, x) in enumerate(zip(ey - origin[0], ex - origin[1]))}
    h32 = np.float32(half)

    def distance(y, x, k):
        vx = np.float32(x + origin[1]) - np.float32(qx[k])
        vy = np.float32(y + origin[0]) - np.float32(qy[k])
        nx, ny = np.float32(ux[k]), np.float32(uy[k])
        across = vx * nx + vy * ny
        along = max(abs(vy * nx - vx * ny) - h32, np.float32(0.0))
        return np.sqrt(across * across + along * along)

    pixels = [(int(y), int(x)) for y, x in zip(*np.nonzero(todo))]
    best, best_k = {}, {}
    for y, x in pixels:
        near = int(labels[y, x]) - label_base
        b, bk = dist[y, x], near
        ny, nx = int(ey[near] - origin[0]), int(ex[near] - origin[1])
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                k = index.get((ny + dy, nx + dx))
                if k is not None and distance(y, x, k) < b:
                    b, bk = distance(y, x, k), k
        best[y, x], best_k[y, x] = b, bk
    for _ in range(2):
        offered = dict(best_k)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if not (dy or dx):
                    continue
                for y, x in pixels:
                    q = (y + dy, x + dx)
                    k = offered.get(q, index.get(q))
                    if k is None or k == best_k[y, x]:
                        continue
                    near = int(labels[y, x]) - label_base
                    if abs(int(ey[k]) - int(ey[near])) <= r and abs(int(ex[k]) - int(ex[near])) <= r:
                        continue
                    d = distance(y, x, k)
                    if d < best[y, x]:
                        best[y, x], best_k[y, x] = d, k
    for (y, x), b in best.items():
        dist[y, x] = b


@pytest.mark.parametrize("wide", [False, True])
def test_tangent_distances_are_the_one_at_a_time_ones(monkeypatch, wide):
    # the batched kernel measures the same segments as the one-at-a-time reference, bit for bit, on
    # antialiased drawn lines and rings; wide: an image past 2^14 pixels (int32 coordinate pairs)
    import mcdf.distance as distance
    from mcdf import testing
    from mcdf.distance import premultiplied, subpixel_signed_distance
    from mcdf.plugins.flatten import flatten_colours

    shapes = [testing.line((6, 10), (58, 40), 3, testing.BLACK), testing.line((8, 60), (60, 8), 7, testing.BLACK),
              testing.line((30, 4), (31, 60), 2, testing.BLACK)]
    rgba = testing.draw((64, 64), shapes, background=testing.WHITE)
    if wide:
        rgba = np.concatenate([np.full((64, 16400, 4), 255, np.uint8), rgba], axis=1)
    flat = flatten_colours(rgba)
    mask = flat.labels == np.argmin(flat.palette[:, :3].sum(axis=1))
    args = (mask, premultiplied(rgba).reshape(-1, 4), flat.labels, premultiplied(flat.palette))
    ours = subpixel_signed_distance(*args, tangent=0.7, with_points=True)
    monkeypatch.setattr(distance, "_tangent_distance", reference_tangent_distance)
    reference = subpixel_signed_distance(*args, tangent=0.7)
    assert np.array_equal(ours[0].view(np.uint32), reference.view(np.uint32))
    assert not np.array_equal(ours[0], ours[1])  # the segments changed something
