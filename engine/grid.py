"""The 4-adjacency pixel grid as higra orders it: its graph and per-edge values.

Edges are in ``hg.get_4_adjacency_graph`` order: raster order of the first pixel, the right
neighbour before the down neighbour. The boundary hierarchy (:mod:`engine.hierarchy`) and the
colour levels (:mod:`engine.colour_levels`) both build on it.
"""

from __future__ import annotations

import higra as hg
import numpy as np
from numba import njit

from engine.cache import EngineCache


def grid_edge_weights(pixel_weights: np.ndarray) -> np.ndarray:
    """Edge weights of higra's 4-adjacency graph: the mean of the two pixels' weights.

    ``pixel_weights`` is (H, W); the result is ordered as ``hg.get_4_adjacency_graph`` orders
    its edges (raster order of the first pixel; right neighbour before down neighbour).
    """
    h, w = pixel_weights.shape
    out = np.full((h, w, 2), np.nan, dtype=np.float64)
    p = pixel_weights.astype(np.float64)
    out[:, :-1, 0] = 0.5 * (p[:, :-1] + p[:, 1:])
    out[:-1, :, 1] = 0.5 * (p[:-1, :] + p[1:, :])
    flat = out.reshape(-1)
    return flat[~np.isnan(flat)]


def grid_edge_orientations(theta: np.ndarray) -> np.ndarray:
    """Per-edge orientation in [0, π) from per-pixel ones (the mean of the doubled angles)."""
    c = grid_edge_weights(np.cos(2.0 * theta))
    s = grid_edge_weights(np.sin(2.0 * theta))
    return np.mod(0.5 * np.arctan2(s, c), np.pi)


def grid_edge_ends(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(u, v), each (E,) int64: the flat pixel indices of every grid edge's two ends, u < v,
    in ``hg.get_4_adjacency_graph(shape).edge_list()``'s order, without building the graph."""
    return _edge_ends(int(shape[0]), int(shape[1]))


@njit(cache=True)
def _edge_ends(h, w):  # pragma: no cover - compiled
    n = h * (w - 1) + (h - 1) * w
    u = np.empty(n, np.int64)
    v = np.empty(n, np.int64)
    e = 0
    for p in range(h * w):
        if p % w < w - 1:  # the right neighbour, then the one below
            u[e] = p
            v[e] = p + 1
            e += 1
        if p < (h - 1) * w:
            u[e] = p
            v[e] = p + w
            e += 1
    return u, v


def implicit_grid_graph(shape: tuple[int, int]):
    """higra's implicit 4-adjacency graph of an (H, W) grid, its shape attached: enough to
    build region graphs of a labelling on it (:func:`engine.watershed.higra_rag`, whose
    accumulations read the grid edges by index), at no cost; it has no edge list
    (:func:`grid_edge_ends` gives one)."""
    return hg.get_4_adjacency_implicit_graph((int(shape[0]), int(shape[1])))


def grid_graph(shape: tuple[int, int], cache: EngineCache | None = None):
    """The 4-adjacency graph of an (H, W) grid, kept in ``cache`` when one is given: building
    it costs a noticeable share of a large image's hierarchy, and it is never mutated (about
    40 bytes per grid edge, two edges per pixel)."""
    if cache is None:
        return hg.get_4_adjacency_graph(shape)
    nbytes = 80 * shape[0] * shape[1]
    return cache.get_or_make(("grid-graph", shape), lambda: hg.get_4_adjacency_graph(shape), nbytes)
