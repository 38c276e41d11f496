"""The colouring fallback's least-cost search: exact on small graphs, within its budget, and what it skips."""

import itertools

import networkx as nx
import numpy as np

from mcdf.plugins import colouring
from mcdf.plugins.colouring import _least_cost, _min_conflict, _peel, colour_graph, verify_colouring


def total_cost(graph: nx.Graph, colours) -> int:
    return sum(d["weight"] for a, b, d in graph.edges(data=True) if colours[a] == colours[b])


def brute_force(graph: nx.Graph) -> int:
    """Least cost over every assignment with node 0 at ID 0 (IDs are interchangeable)."""
    nodes = sorted(graph.nodes)
    best = None
    edges = [(a, b, d["weight"]) for a, b, d in graph.edges(data=True)]
    for rest in itertools.product(range(4), repeat=len(nodes) - 1):
        colours = (0, *rest)
        cost = sum(w for a, b, w in edges if colours[a] == colours[b])
        best = cost if best is None else min(best, cost)
    return best


def random_graph(rng, n: int, p: float) -> nx.Graph:
    graph = nx.gnp_random_graph(n, p, seed=int(rng.integers(1 << 30)))
    for a, b in graph.edges:
        graph[a][b]["weight"] = int(rng.integers(1, 60))
    return graph


def test_least_cost_is_the_brute_force_minimum_on_small_dense_graphs():
    # 8 nodes, dense enough to need the fallback: the search ends within its budget on these and
    # must find the exact minimum (the greedy start with local passes misses it on some)
    rng = np.random.default_rng(3)
    greedy_worse = 0
    for _ in range(12):
        graph = random_graph(rng, 8, 0.8)
        start = _min_conflict(graph)
        colours, complete = _least_cost(graph, start, 100_000)
        assert complete
        assert total_cost(graph, colours) == brute_force(graph)
        greedy_worse += total_cost(graph, start) > total_cost(graph, colours)
    assert greedy_worse > 0  # the search does more than the start


def test_peeled_nodes_cost_nothing():
    # a K5 (needs a conflict) with a tail of low-degree nodes hanging off every node
    graph = nx.complete_graph(5)
    for a in range(5):
        for k in range(3):
            graph.add_edge(a, 5 + 3 * a + k)
    nx.set_edge_attributes(graph, 5, "weight")
    core, peeled = _peel(graph)
    assert core == [0, 1, 2, 3, 4] and sorted(peeled) == list(range(5, 20))
    colours, complete = _least_cost(graph, _min_conflict(graph), 10_000)
    assert complete
    bad = verify_colouring(graph, np.array([colours[n] for n in range(20)]))
    assert len(bad) == 1 and bad[0][0] < 5 and bad[0][1] < 5  # one pair of the K5, nothing in the tails


def test_the_fallback_reports_the_least_weight_the_graph_allows():
    # two K5s joined by a heavy edge, each K5 with one light pair: each must leave exactly one
    # pair sharing an ID, and the light ones are the cheapest
    graph = nx.disjoint_union(nx.complete_graph(5), nx.complete_graph(5))
    nx.set_edge_attributes(graph, 40, "weight")
    graph.add_edge(0, 5, weight=500)
    graph[1][2]["weight"] = 3
    graph[6][9]["weight"] = 4
    result = colour_graph(graph)
    assert result.method == "fallback min-conflict"
    assert result.conflicts == [(1, 2, 3), (6, 9, 4)]
    assert sorted((a, b) for a, b, _ in result.conflicts) == sorted(verify_colouring(graph, result.ids))


def test_the_search_keeps_to_its_budget(monkeypatch):
    # a large dense graph: with a budget of a few steps the result is still a full assignment,
    # no worse than the start
    rng = np.random.default_rng(8)
    graph = random_graph(rng, 40, 0.5)
    start = _min_conflict(graph)
    calls = []
    original = colouring._branch_and_bound

    def counted(adj, best, best_cost, budget):
        found = original(adj, best, best_cost, budget)
        calls.append(found[2])
        return found

    monkeypatch.setattr(colouring, "_branch_and_bound", counted)
    colours, complete = _least_cost(graph, start, 50)
    assert not complete
    assert sorted(colours) == sorted(graph.nodes)
    assert total_cost(graph, colours) <= total_cost(graph, start)
    assert calls and sum(min(c, 50) for c in calls) <= 50
