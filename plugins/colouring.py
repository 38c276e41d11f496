"""Region colouring: IDs 1-4 so that no two nearby regions of different colours share one.

Touching regions always form a planar map, which four IDs can colour (four-colour
theorem). But a renderer reads a field and an index *near* a region too (bilinear
footprint, nearest-texel indices), so regions that lie within ``reach`` pixels of each
other must also differ; that graph need not be planar. Regions of the same colour may
share an ID even when close: their fields merge, their colour is the same.

Search order: networkx's greedy strategies, then an exact backtracking search with a
step budget. Fallback when four IDs cannot separate every pair: a minimum-conflict
assignment that lets the weakest pairs (fewest pixels within reach) share an ID; the
pairs are reported in :attr:`Colouring.conflicts` and the encoder warns about them.
"""

from __future__ import annotations

import cv2
import networkx as nx
import numpy as np

from mcdf import hookimpl
from mcdf.model import N_REGION_IDS
from mcdf.stages import Colouring

_STRATEGIES = ("DSATUR", "largest_first", "smallest_last", "connected_sequential_bfs")
SEARCH_BUDGET = 200_000
MAX_SEARCH_NODES = 600


def region_graph(regions: np.ndarray, region_colours: np.ndarray, *, reach: float) -> nx.Graph:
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
    n_regions = int(regions.max()) + 1 if regions.size else 0
    graph = nx.Graph()
    graph.add_nodes_from(range(n_regions))
    reach = max(float(reach), 1.5)
    r = int(np.floor(reach))
    h, w = regions.shape
    # Offsets past the image's own extent meet only padding: clip them per axis, so a strip
    # (65535x1, whose reach in pixels is huge along it) pads and loops over its length alone,
    # not over a (2r + 1)^2 square (before: 1.1 GB and 30 s for a 65535x1 PNG at --size 64).
    ry, rx = min(r, max(h - 1, 0)), min(r, max(w - 1, 0))
    padded = np.full((h + 2 * ry, w + 2 * rx), -1, np.int64)
    padded[ry : ry + h, rx : rx + w] = regions
    # Only pixels with another region within reach can pair up: look at those alone.
    kernel = np.ones((2 * ry + 1, 2 * rx + 1), np.uint8)
    as_float = regions.astype(np.float32)  # exact for fewer than 2**24 regions
    near = np.flatnonzero((cv2.dilate(as_float, kernel) != cv2.erode(as_float, kernel)).ravel())
    y, x = np.divmod(near, w)
    # Flat indices into the padded map: one 1-D gather per offset (2-D fancy indexing costs several times that).
    padded_width = w + 2 * rx
    base = (y + ry) * padded_width + (x + rx)
    flat_padded = padded.ravel()
    a = regions.ravel()[near].astype(np.int64)
    keys = []
    step = max(1, int(reach // 6)) if reach > 12 else 1
    for dy in range(0, ry + 1):
        for dx in range(-rx, rx + 1):
            if (dy == 0 and dx <= 0) or dx * dx + dy * dy > reach * reach:
                continue  # each unordered offset once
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


def colour_graph(graph: nx.Graph) -> Colouring:
    """Give every node an ID in 1..4 with no edge inside one ID, or the fallback."""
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
    colours = _min_conflict(graph)
    conflicts = sorted(
        (min(a, b), max(a, b), int(d["weight"])) for a, b, d in graph.edges(data=True) if colours[a] == colours[b]
    )
    return Colouring(ids=_as_ids(colours, nodes), conflicts=conflicts, method="fallback min-conflict")


def colour_regions(regions: np.ndarray, region_colours: np.ndarray, *, reach: float = 4.0) -> Colouring:
    """Colour the regions of a label map; see :func:`region_graph` and :func:`colour_graph`."""
    return colour_graph(region_graph(regions, np.asarray(region_colours), reach=reach))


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


@hookimpl
def mcdf_register_stages(register):
    register("colouring", "graph", colour_regions, description="Four-colour the region adjacency graph (networkx)")
