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


def reference_region_graph(regions, region_colours, *, reach):
    """The region graph as first written: every pixel with another region in its box, one gather per offset."""
    import networkx as nx

    n_regions = int(regions.max()) + 1 if regions.size else 0
    graph = nx.Graph()
    graph.add_nodes_from(range(n_regions))
    reach = max(float(reach), 1.5)
    r = int(np.floor(reach))
    h, w = regions.shape
    ry, rx = min(r, max(h - 1, 0)), min(r, max(w - 1, 0))
    padded = np.full((h + 2 * ry, w + 2 * rx), -1, np.int64)
    padded[ry : ry + h, rx : rx + w] = regions
    kernel = np.ones((2 * ry + 1, 2 * rx + 1), np.uint8)
    as_float = regions.astype(np.float32)
    near = np.flatnonzero((cv2.dilate(as_float, kernel) != cv2.erode(as_float, kernel)).ravel())
    y, x = np.divmod(near, w)
    padded_width = w + 2 * rx
    base = (y + ry) * padded_width + (x + rx)
    flat_padded = padded.ravel()
    a = regions.ravel()[near].astype(np.int64)
    keys = []
    step = max(1, int(reach // 6)) if reach > 12 else 1
    for dy in range(0, ry + 1):
        for dx in range(-rx, rx + 1):
            if (dy == 0 and dx <= 0) or dx * dx + dy * dy > reach * reach:
                continue
            if step > 1 and dx * dx + dy * dy > 2 and (dy % step or dx % step):
                continue
            b = flat_padded[base + (dy * padded_width + dx)]
            differ = (a != b) & (b >= 0)
            if differ.any():
                pa, pb = a[differ], b[differ]
                keep = region_colours[pa] != region_colours[pb]
                lo, hi = np.minimum(pa[keep], pb[keep]), np.maximum(pa[keep], pb[keep])
                keys.append(lo * n_regions + hi)
    if keys:
        pairs, counts = np.unique(np.concatenate(keys), return_counts=True)
        graph.add_weighted_edges_from(
            (int(p // n_regions), int(p % n_regions), int(c)) for p, c in zip(pairs, counts)
        )
    return graph


def random_region_maps(seed: int, count: int):
    """Label maps with regions 0..R-1 (blocky, speckled, strips) and a colour per region, some shared."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        h, w = (int(v) for v in rng.integers(1, 50, 2))
        labels = rng.integers(0, int(rng.integers(1, 40)), (h, w))
        if i % 2:  # blocks a few pixels wide
            f = int(rng.integers(2, 5))
            labels = np.repeat(np.repeat(labels, f, 0), f, 1)
        _, regions = np.unique(labels, return_inverse=True)
        regions = regions.reshape(labels.shape).astype(np.int32)
        n = int(regions.max()) + 1
        colours = rng.integers(0, max(1, n // 2 + 1), n) if i % 3 else np.arange(n)
        if i % 7 == 3:
            colours = colours * 37 % 300  # more than 255 distinct values possible: not uint8 codes
        yield regions, colours, float(rng.choice([1.0, 1.5, 2.9, 4.0, 7.5, 13.0, 26.0]))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_region_graph_is_the_reference(seed):
    from mcdf.plugins.colouring import colour_graph, colour_regions, region_graph

    for regions, colours, reach in random_region_maps(seed, 50):
        expected = reference_region_graph(regions, colours, reach=reach)
        graph = region_graph(regions, colours, reach=reach)
        assert list(graph.nodes) == list(expected.nodes)
        assert list(graph.edges(data="weight")) == list(expected.edges(data="weight"))
        fast, slow = colour_regions(regions, colours, reach=reach), colour_graph(expected)
        assert np.array_equal(fast.ids, slow.ids) and fast.method == slow.method and fast.conflicts == slow.conflicts


def test_dsatur_is_networkx_greedy_dsatur():
    import networkx as nx

    from mcdf.plugins.colouring import dsatur

    rng = np.random.default_rng(5)
    for i in range(120):
        n = int(rng.integers(1, 60))
        graph = nx.gnp_random_graph(n, float(rng.uniform(0.02, 0.5)), seed=i)
        graph = nx.Graph([(a, b) for a, b in graph.edges if a != b]) if i % 2 else graph
        relabelled = nx.Graph()
        relabelled.add_nodes_from(range(n))
        relabelled.add_edges_from(graph.edges)
        edges = np.array(sorted((min(e), max(e)) for e in relabelled.edges), np.int64).reshape(-1, 2)
        expected = nx.greedy_color(relabelled, strategy="DSATUR")
        assert dsatur(n, edges[:, 0], edges[:, 1]).tolist() == [expected[v] for v in range(n)]


def test_the_colouring_stage_does_not_import_networkx():
    import subprocess
    import sys

    code = ("import sys, numpy as np, mcdf.plugins.colouring as c; "
            "r = np.repeat(np.arange(4), 10)[None].repeat(8, 0).astype(np.int32); "
            "print(c.colour_regions(r, np.arange(4), reach=2).method, 'networkx' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["greedy", "DSATUR", "False"]


def reference_nearest_source(mask):
    """Every pixel's nearest True pixel, from OpenCV's labels over the whole image."""
    h, w = mask.shape
    _, labels = cv2.distanceTransformWithLabels((~mask).view(np.uint8), cv2.DIST_L2, 5,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    return np.concatenate(([0], np.flatnonzero(mask)))[labels]


@pytest.mark.parametrize("seed", [0, 1])
def test_nearest_source_at_some_pixels_is_the_whole_lookup(seed):
    from mcdf.distance import nearest_source

    rng = np.random.default_rng(seed)
    for i in range(150):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        mask = rng.random((h, w)) < rng.uniform(0.01, 0.99)
        if i % 3 == 0:
            mask = cv2.dilate(mask.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
        if i % 5 == 0:  # sources all round a small hole: the lookup box is cropped
            mask[:] = True
            mask[int(rng.integers(0, h)), int(rng.integers(0, w))] = False
        if not mask.any():
            continue
        rows = np.sort(rng.integers(0, h, int(rng.integers(1, h + 1))))
        cols = np.sort(rng.integers(0, w, int(rng.integers(1, w + 1))))
        expected = reference_nearest_source(mask)
        assert np.array_equal(nearest_source(mask), expected)
        found = nearest_source(mask, at=(rows, cols))
        assert found.dtype == np.int64 and np.array_equal(found, expected[np.ix_(rows, cols)])


def test_per_pixel_is_numpy_indexing():
    from mcdf.geometry import per_pixel

    rng = np.random.default_rng(4)
    shapes = [(1, 1), (4, 1), (1, 4), (2, 3), (9, 8), (37, 53)]
    for label_type in (np.uint8, np.int16, np.uint16, np.int32, np.int64):
        for table_type in (np.uint8, np.int32, np.int64, np.bool_, np.float32):
            for n in (1, 7, 256, 300):
                for shape in shapes:
                    labels = rng.integers(0, n, shape).astype(label_type)
                    table = rng.integers(0, 1000, n).astype(table_type)
                    found = per_pixel(table, labels)
                    assert found.dtype == table.dtype and np.array_equal(found, table[labels])
    with pytest.raises(IndexError):
        per_pixel(np.arange(7, dtype=np.uint8), np.full((20, 20), 9, np.int32))


def reference_touching_conflicts(regions, ids, colours):
    """touching_conflicts as first written: every touching pair of regions, then the judgement."""
    h, w = regions.shape
    n = len(ids)
    pairs = []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = regions[0 : h - dy, max(0, -dx) : w - max(0, dx)]
        b = regions[dy:h, max(0, dx) : w - max(0, -dx)]
        meet = a != b
        if meet.any():
            pa, pb = a[meet].astype(np.int64), b[meet].astype(np.int64)
            pairs.append(np.unique(np.minimum(pa, pb) * n + np.maximum(pa, pb)))
    if not pairs:
        return set()
    pairs = np.unique(np.concatenate(pairs))
    lo, hi = pairs // n, pairs % n
    bad = (ids[lo] == ids[hi]) & (colours[lo] != colours[hi])
    return set(zip(lo[bad].tolist(), hi[bad].tolist()))


def reference_connected_regions(labels, min_area=4):
    """connected_regions as first written (np.unique, a scatter for the region colours)."""
    from mcdf.distance import nearest_source

    regions = np.zeros(labels.shape, np.int32)
    next_label = 0
    for colour in np.unique(labels):
        count, comp = cv2.connectedComponents((labels == colour).view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
        inside = comp > 0
        regions[inside] = comp[inside] + (next_label - 1)
        next_label += count - 1
    areas = np.bincount(regions.ravel(), minlength=next_label)
    small = areas[regions] < min_area
    if small.any() and not small.all():
        regions = regions.ravel()[nearest_source(~small)].reshape(regions.shape)
        labels = np.where(small, labels.ravel()[nearest_source(~small)].reshape(labels.shape), labels)
    present = np.bincount(regions.ravel(), minlength=next_label) > 0
    renumber = (np.cumsum(present) - 1).astype(np.int32)
    regions = renumber[regions]
    region_colour = np.empty(int(present.sum()), labels.dtype)
    region_colour[regions.ravel()] = labels.ravel()
    return regions, region_colour


@pytest.mark.parametrize("seed", [0, 1])
def test_connected_regions_and_touching_conflicts_are_the_reference(seed):
    from mcdf.api import connected_regions, touching_conflicts

    rng = np.random.default_rng(seed)
    shapes = [(1, 1), (4, 1), (1, 4), (2, 3), (8, 9)]
    for i in range(120):
        shape = shapes[i] if i < len(shapes) else tuple(int(v) for v in rng.integers(1, 60, 2))
        labels = rng.integers(0, int(rng.integers(1, 8)), shape).astype(np.int32)
        if i % 2 and i >= len(shapes):  # blocky maps: large regions with small ones between
            labels = cv2.resize(labels.astype(np.uint8), (shape[1] * 3, shape[0] * 3),
                                interpolation=cv2.INTER_NEAREST).astype(np.int32)
        if i % 7 == 3:
            labels = labels * 97  # labels past a byte
        if i % 11 == 5:
            labels = labels.astype(np.int64)
        for min_area in (1, 4, 30):
            ours, expected = connected_regions(labels, min_area=min_area), reference_connected_regions(labels, min_area)
            for a, b in zip(ours, expected):
                assert a.dtype == b.dtype and np.array_equal(a, b)
        regions, colours = ours
        ids = rng.integers(1, 5, len(colours)).astype(np.uint8)
        for region_colours in (colours, colours * 1000 - 7):
            assert touching_conflicts(regions, ids, region_colours) == reference_touching_conflicts(
                regions, ids, region_colours)


def _antialiased_labels(rng, h, w, colours):
    """A label map of smooth blobs, its palette and a source with its edges blurred (antialiased)."""
    f = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), float(rng.uniform(1, 6)))
    labels = np.digitize(f, np.quantile(f, np.linspace(0, 1, colours + 1)[1:-1])).astype(np.int32)
    palette = (rng.random((colours, 4)) * 255).astype(np.uint8)
    palette[:, 3] = np.where(rng.random(colours) < 0.3, 0, 255)
    source = cv2.GaussianBlur(palette[labels].astype(np.float32), (3, 3), float(rng.uniform(0.3, 1.0)))
    return labels, palette, np.clip(np.rint(source), 0, 255).astype(np.uint8)


def _random_case(rng, low, high, small_blob):
    """(h, w, labels, palette, source): :func:`_antialiased_labels` of 2-4 colours at a random size in
    [low, high), or with ``small_blob`` its labels one small blob far from the image's border (a small window)."""
    h, w = (int(v) for v in rng.integers(low, high, 2))
    labels, palette, source = _antialiased_labels(rng, h, w, int(rng.integers(2, 5)))
    if small_blob:
        labels[:] = 0
        y, x = int(rng.integers(0, h)), int(rng.integers(0, w))
        labels[max(y - 3, 0) : y + 3, max(x - 4, 0) : x + 4] = 1
    return h, w, labels, palette, source


@pytest.mark.parametrize("seed", [0, 1])
def test_limited_subpixel_distance_is_the_whole_images(seed):
    """With a limit the distance works on a window around the boundary: within the limit the
    numbers are those of the whole image's distance, beyond it past the limit with their sign,
    and ``boxed=True`` gives the same numbers on its box (FAR with the sign beyond)."""
    from mcdf.distance import FAR, premultiplied, subpixel_signed_distance

    rng = np.random.default_rng(seed)
    for i in range(40):
        h, w, labels, palette, source = _random_case(rng, 8, 90, small_blob=i % 4 == 0)
        observed, pm = premultiplied(source).reshape(-1, 4), premultiplied(palette)
        for k in np.unique(labels):
            mask = labels == k
            whole = subpixel_signed_distance(mask, observed, labels, pm)
            for limit in (2.0, 4.0):
                sd = subpixel_signed_distance(mask, observed, labels, pm, limit=limit)
                near = np.abs(whole) <= limit
                assert np.array_equal(sd[near], whole[near])
                assert (np.sign(sd[~near]) == np.sign(whole[~near])).all() and (np.abs(sd[~near]) > limit).all()
                boxed, (y0, y1, x0, x1) = subpixel_signed_distance(mask, observed, labels, pm, limit=limit, boxed=True)
                full = np.where(mask, FAR, -FAR).astype(np.float32)
                full[y0:y1, x0:x1] = boxed
                assert np.array_equal(full.view(np.uint32), sd.view(np.uint32))


def test_region_indices_are_the_nearest_regions_where_they_show():
    """The index channels read the nearest region from the distance's edge pixels: inside an ID's
    regions each texel keeps its own region's colour, and where the ID's field is above 0 (where a
    renderer may read the index) all but a few texels on the midlines between two of its regions
    get the colour ``nearest_source`` (the nearest pixel of the ID's regions) gives."""
    from mcdf.distance import nearest_source
    from mcdf.geometry import per_pixel, texel_centres
    from mcdf.plugins import regions as regsdf

    seen = []
    fast = regsdf.region_channels

    def checked(layer, regions, ids, lut, *, spread, size):
        fields, indices = fast(layer, regions, ids, lut, spread=spread, size=size)
        (h, w), (width, height) = regions.shape, size
        rows, cols = texel_centres(h, height), texel_centres(w, width)
        id_map = per_pixel(ids, regions)
        lut = np.asarray(lut)
        for k in range(4):
            mask = id_map == k + 1
            if not mask.any() or len(np.unique(lut[np.asarray(ids) == k + 1])) < 2:
                continue
            expected = lut[regions.ravel()[nearest_source(mask, at=(rows, cols))]]
            inside = mask[np.ix_(rows, cols)]
            shown = fields[k] > 0
            seen.append((np.array_equal(indices[k][inside], expected[inside]),
                         np.count_nonzero((indices[k] != expected) & shown) / max(np.count_nonzero(shown), 1)))
        return fields, indices

    import dataclasses

    from mcdf.pluginmanager import default_registry

    class Checking:  # the default registry, its regions stage checked
        def get(self, kind, name):
            stage = default_registry().get(kind, name)
            return dataclasses.replace(stage, function=checked) if kind == "regions" else stage

        def names(self, kind):
            return default_registry().names(kind)

    registry = Checking()
    spots = testing.draw((192, 192), [testing.disc(40 + 56 * (i % 3), 40 + 56 * (i // 3), 18,
                                                   ((60 * i) % 256, 200 - 20 * i, 40 + 25 * i, 255)) for i in range(9)]
                         + [testing.line((0, 96), (192, 96), 5, (20, 20, 20, 255))])
    for rgba in (testing.smiley(128), spots):
        mcdf.encode(rgba, size=96, fit=False, registry=registry)
    assert seen and all(same for same, _ in seen) and max(share for _, share in seen) <= 0.005


@pytest.mark.parametrize("seed", [0, 1])
def test_region_fields_are_the_whole_images_distances(seed):
    """Each region field is its ID's limited distance on the whole image, normalised and area-reduced:
    the field plane filled around the distance's box by a table of the mask and normalised in place
    inside it (a plane left unwritten anywhere, or a box put in the wrong place, differs)."""
    from mcdf.api import connected_regions
    from mcdf.plugins import regions as regsdf
    from mcdf.stages import FlatImage

    rng = np.random.default_rng(seed)
    boxed_somewhere = False
    for i in range(16):
        h, w, labels, palette, source = _random_case(rng, 24, 96, small_blob=i % 4 == 0)
        layer = FlatImage(labels=labels, palette=palette, source=source)
        regions, colours = connected_regions(labels, min_area=1)
        ids = (np.arange(len(colours)) % 4 + 1).astype(np.uint8)
        spread, size = 3.0, (max(w // 2, 1), max(h // 2, 1))
        fields, indices = regsdf.region_channels(layer, regions, ids, colours, spread=spread, size=size)
        id_map = ids[regions]
        for k in range(4):
            mask = id_map == k + 1
            if not mask.any():
                assert not fields[k].any() and not indices[k].any()
                continue
            _, box = layer.signed_distance(mask, limit=spread, boxed=True)
            boxed_somewhere |= box != (0, h, 0, w)
            whole = layer.signed_distance(mask, limit=spread)
            expected = cv2.resize(np.clip(0.5 + whole / np.float32(2 * spread), 0, 1).astype(np.float32), size,
                                  interpolation=cv2.INTER_AREA)
            # (within 1e-6: OpenCV's exact EDT, taken where a mask has no edge pixel, may differ by an
            # ulp from call to call)
            np.testing.assert_allclose(fields[k], expected, rtol=0, atol=1e-6)
    assert boxed_somewhere


def test_squared_relative_distance_is_the_formula():
    """RelSDF 2/3's ``min((max(w - d, 0) / (w R))^2, 2.25)`` computed in place: the same float32 numbers
    as the formula, for float32 and float64 distances alike."""
    from mcdf.plugins.field_metrics import RELSDF2_AVERAGED_UP_TO, _squared_relative_distance
    from mcdf.stages import Outline

    rng = np.random.default_rng(3)
    w = rng.uniform(0.5, 9.0, (40, 50)).astype(np.float32)
    for dtype in (np.float32, np.float64):
        sd = rng.uniform(-80.0, 10.0, w.shape).astype(dtype)
        outline = Outline(mask=sd > 0, skeleton=sd > 5, signed_distance=sd, half_width=w, colour=(0, 0, 0, 255),
                          regions=None)
        f = np.maximum(w - sd, 0.0)
        ratio = f / (w * np.float32(5.0))
        expected = np.minimum(ratio * ratio, np.float32(RELSDF2_AVERAGED_UP_TO)).astype(np.float32)
        got = _squared_relative_distance(outline, 5.0)
        assert got.dtype == np.float32 and np.array_equal(got, expected)
        assert np.array_equal(outline.half_width, w)  # the widths are read, not written


def test_signed_distance_is_the_two_edts():
    """``signed_distance``: the EDT inside less a half, a half less the EDT outside, on whole masks and on
    strided views of one (within an ulp: OpenCV's exact EDT is not always bit-identical between calls)."""
    from mcdf.distance import signed_distance

    rng = np.random.default_rng(4)
    big = cv2.GaussianBlur(rng.random((120, 150)).astype(np.float32), (0, 0), 6) > 0.5
    for mask in (big, big[7:101, 13:140]):
        inside = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        outside = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        sd = signed_distance(mask)
        assert sd.dtype == np.float32 and sd.shape == mask.shape
        np.testing.assert_allclose(sd, np.where(mask, inside - 0.5, 0.5 - outside), rtol=1e-6, atol=0)
        assert (sd[mask] >= 0.5).all() and (sd[~mask] <= -0.5).all()
