"""Region colouring: valid IDs on crafted adjacency cases, reach, and the documented fallback."""

import networkx as nx
import numpy as np

import mcdf
from mcdf import testing
from mcdf.plugins.colouring import colour_graph, colour_regions, region_graph, verify_colouring


def pie(n_slices: int, size: int = 64) -> np.ndarray:
    """Labels of ``n_slices`` wedges meeting at the centre: all slices lie within reach of each other."""
    yy, xx = np.mgrid[0:size, 0:size] + 0.5
    angle = np.arctan2(yy - size / 2, xx - size / 2) % (2 * np.pi)
    return (angle / (2 * np.pi) * n_slices).astype(np.int32) % n_slices


def test_four_wedges_touching_at_a_point_are_coloured_validly():
    regions = pie(4)
    colours = np.arange(4)
    graph = region_graph(regions, colours, reach=4)
    assert graph.number_of_edges() == 6  # all pairs are within reach at the centre
    result = colour_graph(graph)
    assert sorted(result.ids.tolist()) == [1, 2, 3, 4]
    assert not result.conflicts and not verify_colouring(graph, result.ids)


def test_touching_only_pairs_form_the_map_graph():
    # stripes 0|1|2|3 side by side, 10 px wide: only neighbours touch, reach 2 px
    regions = np.repeat(np.arange(4), 10)[None, :].repeat(8, axis=0)
    graph = region_graph(regions, np.arange(4), reach=2)
    assert sorted(graph.edges) == [(0, 1), (1, 2), (2, 3)]
    # with a reach wider than a stripe, stripe 0 and 2 are near too
    graph = region_graph(regions, np.arange(4), reach=11)
    assert (0, 2) in graph.edges and (0, 3) not in graph.edges


def test_regions_of_one_colour_may_share_an_id():
    regions = np.repeat(np.arange(3), 4)[None, :].repeat(4, axis=0)  # thin middle stripe
    colours = np.array([5, 7, 5])  # outer stripes share a colour
    graph = region_graph(regions, colours, reach=6)
    assert (0, 2) not in graph.edges
    assert graph.number_of_edges() == 2


def test_edge_weight_counts_pixel_pairs():
    regions = np.zeros((5, 10), np.int32)
    regions[:, 5:] = 1
    graph = region_graph(regions, np.array([0, 1]), reach=1.5)
    # 5 horizontal pairs plus 2 * 4 diagonal pairs across the boundary
    assert graph[0][1]["weight"] == 13


def test_wheel_graphs_need_exact_search_or_greedy():
    # odd wheel W5 needs 4 colours; planar maps of this shape are common (a face with features)
    graph = nx.wheel_graph(6)
    result = colour_graph(graph)
    assert not result.conflicts and not verify_colouring(graph, result.ids)
    assert set(result.ids.tolist()) <= {1, 2, 3, 4}


def test_five_mutually_near_regions_use_the_fallback_and_say_so():
    regions = pie(5)
    result = colour_regions(regions, np.arange(5), reach=4)
    assert result.method.startswith("fallback")
    assert len(result.conflicts) >= 1
    graph = region_graph(regions, np.arange(5), reach=4)
    assert sorted((a, b) for a, b, _ in result.conflicts) == sorted(verify_colouring(graph, result.ids))
    # the minimum-conflict fallback leaves only one pair sharing an ID, the weakest
    assert len(result.conflicts) == 1


def test_fallback_reaches_the_encoder_as_a_warning():
    colours = [testing.RED, testing.GREEN, testing.BLUE, testing.YELLOW, testing.WHITE]
    shapes = []
    for i, colour in enumerate(colours):
        a0, a1 = 2 * np.pi * i / 5, 2 * np.pi * (i + 1) / 5
        arc = [(64 + 70 * np.cos(a), 64 + 70 * np.sin(a)) for a in np.linspace(a0, a1, 8)]
        shapes.append(testing.polygon([(64, 64), *arc], colour))
    image = mcdf.encode(testing.draw(128, shapes), size=64, outline_metric="none")
    assert image.info["colouring"]["method"].startswith("fallback")
    assert any("share a region ID" in w for w in image.info["warnings"])


def test_colouring_is_deterministic():
    regions = pie(7, size=96)
    first = colour_regions(regions, np.arange(7), reach=3)
    again = colour_regions(regions.copy(), np.arange(7), reach=3)
    assert first.ids.tolist() == again.ids.tolist()


def test_encoder_refuses_an_unreported_invalid_colouring():
    import pytest

    from mcdf import hookimpl
    from mcdf.errors import StageError
    from mcdf.pluginmanager import build_registry, make_plugin_manager
    from mcdf.stages import Colouring

    class Lazy:
        @hookimpl
        def mcdf_register_stages(self, register):
            register("colouring", "all-ones", lambda regions, colours, reach: Colouring(
                ids=np.ones(int(regions.max()) + 1, np.uint8), method="lazy"))

    pm = make_plugin_manager(autoload=False)
    pm.register(Lazy(), name="lazy")
    with pytest.raises(StageError, match="all-ones.*touching regions"):
        mcdf.encode(testing.smiley(64), size=32, colouring="all-ones", registry=build_registry(pm))


def test_pairs_without_weights_are_the_weighted_pairs_on_real_region_maps():
    # colour_regions searches the pairs from region boundary pixels only (near_pairs
    # weights=False): the same pairs as every pixel gives, on the bundled emoji's region maps
    # (with the outline taken out, as the encoder cuts them) at reaches from the 8-neighbours
    # to the sampled offsets' threshold
    from pathlib import Path

    from mcdf.api import connected_regions
    from mcdf.plugins.colouring import near_pairs

    examples = Path(__file__).resolve().parents[2] / "examples" / "openmoji"
    for name, size in (("1F409", 512), ("1F34D", 384), ("1F6D1", 256)):
        flat = mcdf.stage("flatten", "default")(mcdf.load_image(examples / f"{name}.svg", input_size=size))
        for layer in (flat, mcdf.stage("outline", "dark")(flat).regions):
            regions, region_colour = connected_regions(layer.labels)
            _, lut = np.unique(region_colour, return_inverse=True)
            for reach in (1.5, 2.5, 4.0, 7.0, 12.0):
                n, lo, hi, counts = near_pairs(regions, lut, reach=reach)
                n2, lo2, hi2, none = near_pairs(regions, lut, reach=reach, weights=False)
                assert none is None and n2 == n and len(lo) > 0, (name, reach)
                assert np.array_equal(lo2, lo) and np.array_equal(hi2, hi), (name, reach)


def test_pairs_without_weights_on_strips_one_pixel_thick():
    # 1 x N and N x 1 maps: the boundary search once read past its padding there (a 1 x 40 strip
    # of two colours failed to encode with an IndexError)
    from mcdf.api import connected_regions
    from mcdf.plugins.colouring import near_pairs

    rng = np.random.default_rng(5)
    for shape in ((1, 40), (40, 1), (1, 7), (2, 33)):
        labels = np.repeat(rng.integers(0, 3, shape[0] * shape[1] // 4 + 1), 4)[: shape[0] * shape[1]].reshape(shape)
        regions, region_colour = connected_regions(labels.astype(np.int32), min_area=1)
        for reach in (1.5, 4.0):
            n, lo, hi, _ = near_pairs(regions, region_colour, reach=reach)
            n2, lo2, hi2, _ = near_pairs(regions, region_colour, reach=reach, weights=False)
            assert n2 == n and np.array_equal(lo2, lo) and np.array_equal(hi2, hi), (shape, reach)
    strip = np.zeros((1, 40, 4), np.uint8)
    strip[0, :20], strip[0, 20:] = (255, 0, 0, 255), (0, 0, 255, 255)
    assert mcdf.encode(strip, size=40).info["regions"] == 2
