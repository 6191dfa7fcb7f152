"""The grid helpers give higra's 4-adjacency graph's edges and region graphs without it."""

from __future__ import annotations

import higra as hg
import numpy as np
import pytest
import skimage.data

from engine.grid import grid_edge_ends, implicit_grid_graph
from engine.mean_pb import frontier_stats
from engine.watershed import higra_rag


@pytest.mark.parametrize("shape", [(1, 1), (1, 5), (4, 1), (7, 9), (32, 17)])
def test_grid_edge_ends_are_higras_edge_list(shape):
    u, v = grid_edge_ends(shape)
    ref_u, ref_v = hg.get_4_adjacency_graph(shape).edge_list()
    assert np.array_equal(u, ref_u) and np.array_equal(v, ref_v)
    assert u.dtype == np.int64 and v.dtype == np.int64


def test_region_graph_on_the_implicit_grid_is_the_explicit_ones():
    """On camera's watershed-like labels (grey levels quantised), the region graph built on the
    implicit grid graph has the same edges, vertex map and frontier means as on the explicit
    one."""
    img = skimage.data.camera()[::8, ::8]
    labels = (img // 64).astype(np.int64)
    weights = np.random.default_rng(0).random(2 * img.size - img.shape[0] - img.shape[1])
    explicit = higra_rag(hg.get_4_adjacency_graph(img.shape), labels)
    implicit = higra_rag(implicit_grid_graph(img.shape), labels)
    for a, b in zip(explicit.edge_list(), implicit.edge_list(), strict=True):
        assert np.array_equal(a, b)
    for a, b in zip(
        frontier_stats(explicit, weights), frontier_stats(implicit, weights), strict=True
    ):
        assert np.array_equal(a, b)
    assert explicit.num_edges() > 10
