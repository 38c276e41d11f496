"""Region colouring: IDs 1-4 so that no two nearby regions of different colours share one.

Touching regions always form a planar map, which four IDs can colour (four-colour
theorem). But a renderer reads a field and an index *near* a region too (bilinear
footprint, nearest-texel indices), so regions that lie within ``reach`` pixels of each
other must also differ; that graph need not be planar. Regions of the same colour may
share an ID even when close: their fields merge, their colour is the same.

Search order: greedy DSATUR (:func:`dsatur`, on the near pairs' arrays), then networkx's
other greedy strategies, then an exact backtracking search with a step budget. Fallback
when four IDs cannot separate every pair: a least-cost assignment (:func:`_least_cost`:
branch and bound on the graph's 4-core, with a step budget) that lets the weakest pairs
(fewest pixel pairs within reach) share an ID; the pairs are reported in
:attr:`Colouring.conflicts` and the encoder warns about them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from mcdf import hookimpl
from mcdf.geometry import per_pixel
from mcdf.model import N_REGION_IDS
from mcdf.stages import Colouring

if TYPE_CHECKING:  # networkx is imported where a graph is built or searched, not with the stage
    import networkx as nx

_STRATEGIES = ("DSATUR", "largest_first", "smallest_last", "connected_sequential_bfs")
SEARCH_BUDGET = 200_000
MAX_SEARCH_NODES = 600
#: Branch-and-bound steps of the fallback's least-cost search, all parts of the core together.
#: (The generated cartoons' and OpenMoji's fallback cores, up to 17 nodes, need at most 660;
#: a step costs tens of microseconds on a dense 40-node core.)
LEAST_COST_BUDGET = 2_000
#: Parts of the fallback's core larger than this get single-node moves only.
MAX_EXACT_NODES = 80


def region_graph(regions: np.ndarray, region_colours: np.ndarray, *, reach: float):
    """Graph of regions of different colours lying within ``reach`` pixels of each other.

    Parameters
    ----------
    regions : (H, W) ndarray of int
        Region label of every pixel, 0..R-1.
    region_colours : (R,) ndarray of int
        Colour (LUT index) of each region.
    reach : float
        Pixel centres at most this far apart count as near (at least 1.5, so that
        8-neighbours always count). Past 12 pixels (inputs over 6 times the field size at the
        default reach of 2 texels), offsets beyond the 8-neighbours are sampled every
        ``reach // 6`` pixels, so the cost follows the field size, not the input's: a pair
        further apart than ``reach - reach // 6``, or a region thinner than ``reach // 6``
        (a third of a texel), may then be missed beyond its touching neighbours.

    Returns
    -------
    networkx.Graph
        Nodes 0..R-1; edge attribute ``weight`` = number of near pixel pairs.
    """
    n_regions, lo, hi, counts = near_pairs(regions, region_colours, reach=reach)
    return _as_graph(n_regions, lo, hi, counts)


def _as_graph(n_regions: int, lo: np.ndarray, hi: np.ndarray, counts: np.ndarray):
    import networkx as nx

    graph = nx.Graph()
    graph.add_nodes_from(range(n_regions))
    graph.add_weighted_edges_from(zip(lo.tolist(), hi.tolist(), counts.tolist()))
    return graph


def near_pairs(regions: np.ndarray, region_colours: np.ndarray, *, reach: float, weights: bool = True):
    """The edges of :func:`region_graph` as arrays: ``(R, lo, hi, weight)``, pairs ``lo < hi`` in increasing order.

    With ``weights=False``: the same pairs, weight None, searched from fewer pixels. Of two
    regions within ``reach``, the closest two pixels both lie on a region boundary (a pixel with an
    8-neighbour of another region: were one of them inside, its 8-neighbour towards the other
    would be closer), so only boundary pixels are searched from. (Not with the sampled offsets
    past a reach of 12, where the closest pair may fall between the samples.)
    """
    n_regions = int(regions.max()) + 1 if regions.size else 0
    region_colours = np.asarray(region_colours)
    reach = max(float(reach), 1.5)
    r = int(np.floor(reach))
    h, w = regions.shape
    empty = np.zeros(0, np.int64)
    if n_regions < 2:
        return n_regions, empty, empty, empty if weights else None
    # Offsets past the image's own extent meet only padding: clip them per axis, so a strip
    # (65535x1, whose reach in pixels is huge along it) pads and loops over its length alone,
    # not over a (2r + 1)^2 square (before: 1.1 GB and 30 s for a 65535x1 PNG at --size 64).
    ry, rx = min(r, max(h - 1, 0)), min(r, max(w - 1, 0))
    # Regions of one colour never pair (each region has one colour): only pixels with another
    # colour within the box around them can, and a pair is two pixels of different colours.
    # Colours are dense codes (uint8 when there are at most 255 of them, -1 / 255 is padding).
    _, colour_code = np.unique(region_colours, return_inverse=True)
    n_codes = int(colour_code.max()) + 1
    code_type = np.uint8 if n_codes < 255 else np.int32
    pad_code = 255 if code_type is np.uint8 else -1
    colour = per_pixel(colour_code.astype(code_type), regions)
    kernel = np.ones((2 * ry + 1, 2 * rx + 1), np.uint8)
    probe = colour if code_type is np.uint8 else colour.astype(np.float32)  # exact below 2**24
    near = cv2.dilate(probe, kernel) != cv2.erode(probe, kernel)
    step = max(1, int(reach // 6)) if reach > 12 else 1
    boundary_only = not weights and step == 1
    if boundary_only and n_regions < 1 << 24:
        # Only boundary pixels (an 8-neighbour of another region), found on the whole map at once
        # (region numbers exact in float32).
        as_float = regions.astype(np.float32)
        square = np.ones((3, 3), np.uint8)
        near &= cv2.dilate(as_float, square) != cv2.erode(as_float, square)
        boundary_only = False
    near = np.flatnonzero(near.ravel())
    if near.size == 0:
        return n_regions, empty, empty, empty if weights else None
    y, x = np.divmod(near, w)
    # Flat indices into the padded maps: one 1-D gather per offset (2-D fancy indexing costs several times that).
    padded_width = w + 2 * rx
    base = (y + ry) * padded_width + (x + rx)
    padded_colour = np.full((h + 2 * ry, padded_width), pad_code, code_type)
    padded_colour[ry : ry + h, rx : rx + w] = colour
    padded_colour = padded_colour.ravel()
    padded = np.zeros((h + 2 * ry, padded_width), np.int32)
    padded[ry : ry + h, rx : rx + w] = regions
    padded = padded.ravel()
    a = regions.ravel()[near].astype(np.int64)
    if boundary_only:
        # Only boundary pixels (padding reads as region 0: a few more pixels at the image's
        # border, which find nothing but true pairs).
        edge = np.zeros(near.size, bool)
        for dy, dx in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
            edge |= padded[base + (dy * padded_width + dx)] != a
        near, base, a = near[edge], base[edge], a[edge]
    ca = colour.ravel()[near]
    keys = []
    # The maps read at base + offset as views that start at the offset (every offset here is
    # positive: dy > 0, or dy = 0 and dx > 0), read at base: no index arithmetic per offset.
    for dy in range(0, ry + 1):
        for dx in range(-rx, rx + 1):
            if (dy == 0 and dx <= 0) or dx * dx + dy * dy > reach * reach:
                continue  # each unordered offset once
            if step > 1 and dx * dx + dy * dy > 2 and (dy % step or dx % step):
                continue
            shift = dy * padded_width + dx
            cb = padded_colour[shift:][base]
            pair = np.flatnonzero((cb != ca) & (cb != pad_code))
            if pair.size:
                pa, pb = a[pair], padded[shift:][base[pair]]
                keys.append(np.minimum(pa, pb) * n_regions + np.maximum(pa, pb))
    if not keys:
        return n_regions, empty, empty, empty if weights else None
    keys = np.concatenate(keys)
    if not weights:  # which pairs, not how many pixel pairs each
        if n_regions * n_regions <= 1 << 24:
            seen = np.zeros(n_regions * n_regions, bool)
            seen[keys] = True
            pairs = np.flatnonzero(seen)
        else:
            pairs = np.unique(keys)
        return n_regions, pairs // n_regions, pairs % n_regions, None
    if n_regions * n_regions <= 1 << 22:  # counting beats sorting while the table is small
        counts = np.bincount(keys, minlength=n_regions * n_regions)
        pairs = np.flatnonzero(counts)
        counts = counts[pairs]
    else:
        pairs, counts = np.unique(keys, return_counts=True)
    return n_regions, pairs // n_regions, pairs % n_regions, counts.astype(np.int64)


def colour_graph(graph: nx.Graph) -> Colouring:
    """Give every node an ID in 1..4 with no edge inside one ID, or the fallback."""
    import networkx as nx

    nodes = sorted(graph.nodes)
    if not nodes:
        return Colouring(ids=np.zeros(0, np.uint8), method="empty")
    for strategy in _STRATEGIES:
        colours = nx.greedy_color(graph, strategy=strategy)
        if max(colours.values(), default=0) < N_REGION_IDS:
            return Colouring(ids=_as_ids(colours, nodes), method=f"greedy {strategy}")
    # The search recurses once per node; very large graphs go straight to the fallback.
    colours = _backtrack(graph, SEARCH_BUDGET) if len(nodes) <= MAX_SEARCH_NODES else None
    if colours is not None:
        return Colouring(ids=_as_ids(colours, nodes), method="backtracking")
    # The least weight left sharing an ID, searched from the greedy assignment (never worse).
    colours, _ = _least_cost(graph, _min_conflict(graph), LEAST_COST_BUDGET)
    conflicts = sorted(
        (min(a, b), max(a, b), int(d["weight"])) for a, b, d in graph.edges(data=True) if colours[a] == colours[b]
    )
    return Colouring(ids=_as_ids(colours, nodes), conflicts=conflicts, method="fallback min-conflict")


def colour_regions(regions: np.ndarray, region_colours: np.ndarray, *, reach: float = 4.0) -> Colouring:
    """Colour the regions of a label map; see :func:`region_graph` and :func:`colour_graph`.

    The same IDs as ``colour_graph(region_graph(...))``: the first strategy, DSATUR, runs on the
    pairs' arrays (:func:`dsatur`, networkx's order exactly); networkx is imported and the graph
    built only when it needs more than four IDs.
    """
    n_regions, lo, hi, _ = near_pairs(regions, region_colours, reach=reach, weights=False)
    if n_regions == 0:
        return Colouring(ids=np.zeros(0, np.uint8), method="empty")
    colours = dsatur(n_regions, lo, hi)  # DSATUR reads the pairs alone
    if colours.max() < N_REGION_IDS:
        return Colouring(ids=(colours + 1).astype(np.uint8), method=f"greedy {_STRATEGIES[0]}")
    # the other strategies, the search and the fallback weigh the pairs: counted in full
    n_regions, lo, hi, counts = near_pairs(regions, region_colours, reach=reach)
    return colour_graph(_as_graph(n_regions, lo, hi, counts))


def dsatur(n: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Greedy colours (0, 1, ...) of nodes 0..n-1 with edges ``lo``-``hi``, in DSATUR order.

    ``networkx.greedy_color(graph, "DSATUR")`` for a graph whose nodes were added as 0..n-1:
    each step colours, of the uncoloured nodes, the one with the most distinct colours among
    its neighbours, then the most neighbours, then the lowest number, with the lowest colour
    no neighbour has. Here the saturations are kept up to date as nodes are coloured, instead
    of recounted from every coloured node at each step (networkx: steps x edges).
    """
    lo, hi = np.asarray(lo, np.int64), np.asarray(hi, np.int64)
    ends = np.concatenate([lo, hi])
    others = np.concatenate([hi, lo])
    order = np.argsort(ends, kind="stable")
    starts = np.searchsorted(ends[order], np.arange(n + 1))
    neighbours = others[order].tolist()
    starts = starts.tolist()
    degree = np.diff(starts)
    # One key per node, largest first: saturation, then degree, then the lowest node (argmax's first).
    key = degree.astype(np.int64)
    big = int(degree.max(initial=0)) + 1
    done = np.int64(-1)
    seen = [0] * n  # per node: bit mask of its neighbours' colours
    colours = [0] * n
    for _ in range(n):
        node = int(np.argmax(key))
        key[node] = done
        used = seen[node]
        colour = (~used & (used + 1)).bit_length() - 1  # the lowest colour not in use
        colours[node] = colour
        bit = 1 << colour
        for m in neighbours[starts[node] : starts[node + 1]]:
            if not seen[m] & bit:
                seen[m] |= bit
                if key[m] >= 0:
                    key[m] += big
    return np.array(colours, np.int64)


def verify_colouring(graph: nx.Graph, ids: np.ndarray) -> list[tuple[int, int]]:
    """Edges whose two ends share an ID (empty for a valid colouring)."""
    return [(a, b) for a, b in graph.edges if ids[a] == ids[b]]


def _as_ids(colours: dict, nodes: list) -> np.ndarray:
    return np.array([colours[n] + 1 for n in nodes], np.uint8)


def _backtrack(graph: nx.Graph, budget: int) -> dict | None:
    """Exact 4-colouring by DSATUR-ordered backtracking, or None past ``budget`` steps."""
    neighbours = {n: set(graph.neighbors(n)) for n in graph.nodes}
    colours: dict = {}
    steps = 0

    def pick():
        # most distinct neighbour colours first, then most neighbours, then lowest id
        return max(
            (n for n in neighbours if n not in colours),
            key=lambda n: (len({colours[m] for m in neighbours[n] if m in colours}), len(neighbours[n]), -n),
        )

    def solve() -> bool:
        nonlocal steps
        if len(colours) == len(neighbours):
            return True
        steps += 1
        if steps > budget:
            return False
        node = pick()
        used = {colours[m] for m in neighbours[node] if m in colours}
        for c in range(N_REGION_IDS):
            if c not in used:
                colours[node] = c
                if solve():
                    return True
                del colours[node]
                if steps > budget:
                    return False
        return False

    return colours if solve() else None


def _min_conflict(graph: nx.Graph) -> dict:
    """Greedy DSATUR order; each node takes the ID with the least conflicting weight."""
    import networkx as nx

    order = list(nx.greedy_color(graph, strategy="DSATUR"))  # insertion order = visiting order
    colours: dict = {}
    for node in order:
        cost = [0] * N_REGION_IDS
        for m, d in graph[node].items():
            if m in colours:
                cost[colours[m]] += d["weight"]
        colours[node] = int(np.argmin(cost))
    for _ in range(3):  # a few passes of local improvement
        for node in order:
            cost = [0] * N_REGION_IDS
            for m, d in graph[node].items():
                cost[colours[m]] += d["weight"]
            colours[node] = int(np.argmin(cost))
    return colours


def _peel(graph: nx.Graph) -> tuple[list, list]:
    """The nodes of the 4-core, and the others in the order they were peeled off.

    A node with fewer than four neighbours left always finds a free ID once they are coloured,
    so colouring the core first and the peeled nodes back in reverse order costs nothing more:
    the least cost of the graph is the least cost of its core.
    """
    degree = {n: graph.degree(n) for n in graph.nodes}
    queue = sorted(n for n, d in degree.items() if d < N_REGION_IDS)
    peeled, gone = [], set()
    while queue:
        node = queue.pop()
        if node in gone:
            continue
        gone.add(node)
        peeled.append(node)
        for m in graph[node]:
            if m not in gone:
                degree[m] -= 1
                if degree[m] == N_REGION_IDS - 1:
                    queue.append(m)
    return sorted(n for n in graph.nodes if n not in gone), peeled


def _least_cost(graph: nx.Graph, start: dict, budget: int) -> tuple[dict, bool]:
    """IDs of least total conflict weight (pixel pairs within reach), by branch and bound from ``start``, within ``budget`` steps.

    The core (:func:`_peel`) is searched one connected part at a time; nodes in a static order
    (each next the one most heavily tied to those before it), IDs tried cheapest first and a new
    ID only as the lowest unused one (the four are interchangeable). A branch stops when its cost
    plus, for every node still open, its cheapest ID against the nodes already coloured reaches
    the best known. Past the budget (or in a part of more than :data:`MAX_EXACT_NODES`) the best
    found so far is kept; it is never worse than ``start`` improved by single-node moves.

    Returns
    -------
    colours : dict
        ID (0..3) of every node.
    complete : bool
        Whether every part was searched to the end: the cost is then the least there is.
    """
    import networkx as nx

    core, peeled = _peel(graph)
    colours = dict(start)
    steps_left, complete = budget, True
    for part in sorted((sorted(p) for p in nx.connected_components(graph.subgraph(core))), key=lambda p: p[0]):
        index = {n: i for i, n in enumerate(part)}
        adj = [[(index[m], int(d["weight"])) for m, d in graph[n].items() if m in index] for n in part]
        best = _improved([colours[n] for n in part], adj)
        best_cost = _total(best, adj)
        if best_cost and (len(part) > MAX_EXACT_NODES or steps_left <= 0):
            complete = False
        elif best_cost:
            best, best_cost, used = _branch_and_bound(adj, best, best_cost, steps_left)
            complete &= used <= steps_left
            steps_left -= used
        colours.update(zip(part, best))
    present = set(core)
    for node in reversed(peeled):  # fewer than four neighbours present before it: a free ID
        taken = {colours[m] for m in graph[node] if m in present}
        if colours[node] in taken:
            colours[node] = min(c for c in range(N_REGION_IDS) if c not in taken)
        present.add(node)
    return colours, complete


def _total(colours: list, adj: list) -> int:
    return sum(w for a, edges in enumerate(adj) for b, w in edges if a < b and colours[a] == colours[b])


def _improved(colours: list, adj: list, passes: int = 20) -> list:
    """Single-node moves to the cheapest ID until none helps (or ``passes`` rounds)."""
    colours = list(colours)
    for _ in range(passes):
        moved = False
        for a, edges in enumerate(adj):
            cost = [0] * N_REGION_IDS
            for b, w in edges:
                cost[colours[b]] += w
            c = min(range(N_REGION_IDS), key=cost.__getitem__)
            if cost[c] < cost[colours[a]]:
                colours[a] = c
                moved = True
        if not moved:
            break
    return colours


def _branch_and_bound(adj: list, best: list, best_cost: int, budget: int) -> tuple[list, int, int]:
    """Least-cost IDs of one connected graph (``adj``: (neighbour, cost) lists); see :func:`_least_cost`.

    Returns the best IDs, their cost and the steps taken (``budget + 1`` when cut short).
    """
    n = len(adj)
    strength = [sum(w for _, w in edges) for edges in adj]
    order = [max(range(n), key=lambda a: (strength[a], -a))]
    tie = [0] * n
    position = {order[0]: 0}
    for b, w in adj[order[0]]:
        tie[b] += w
    while len(order) < n:
        a = max((a for a in range(n) if a not in position), key=lambda a: (tie[a], strength[a], -a))
        position[a] = len(order)
        order.append(a)
        for b, w in adj[a]:
            tie[b] += w
    # Only the nodes after a node in the order see its ID: their costs per ID against the
    # coloured nodes, and the cheapest of them, kept up to date (the bound in O(degree) a step).
    later = [[(b, w) for b, w in adj[a] if position[b] > position[a]] for a in range(n)]
    costs = [[0] * N_REGION_IDS for _ in range(n)]
    cheapest = [0] * n
    colours = [0] * n
    state = {"best": list(best), "cost": best_cost, "steps": 0}

    def solve(i: int, cost: int, rest: int, allowed: int) -> None:
        # rest: the cheapest IDs of the open nodes summed; allowed: the IDs used so far and one more
        if i == n:
            if cost < state["cost"]:
                state["best"], state["cost"] = list(colours), cost
            return
        state["steps"] += 1
        if state["steps"] > budget:
            return
        node = order[i]
        here = costs[node]
        rest -= cheapest[node]
        for c in sorted(range(allowed), key=here.__getitem__):
            new = cost + here[c]
            if new + rest >= state["cost"]:
                break  # cheapest first: the rest cost as much or more
            grown = 0
            for b, w in later[node]:
                costs[b][c] += w
                low = min(costs[b])
                grown += low - cheapest[b]
                cheapest[b] = low
            if new + rest + grown < state["cost"]:
                colours[node] = c
                solve(i + 1, new, rest + grown, min(max(allowed, c + 2), N_REGION_IDS))
            for b, w in later[node]:
                costs[b][c] -= w
                cheapest[b] = min(costs[b])
            if state["steps"] > budget:
                return

    solve(0, 0, 0, 1)
    return state["best"], state["cost"], state["steps"]


@hookimpl
def mcdf_register_stages(register):
    register("colouring", "graph", colour_regions, description="Four-colour the region adjacency graph (networkx)")
