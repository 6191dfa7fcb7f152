"""The region hierarchy of an edge map and its ultrametric contour map (UCM), with higra.

An oriented-watershed, mean-boundary-probability hierarchy (Arbelaez et al. 2011, as
``higra.mean_pb_hierarchy``) over the 4-adjacency pixel graph. Its leaves are the watershed
super-pixels of the edge map (the *leaf regions*); the ultrametric strength of the boundary
between two adjacent leaf regions is the altitude at which they merge. Thresholding that
strength at any λ yields a partition into closed regions.
"""

from __future__ import annotations

from dataclasses import dataclass

import higra as hg
import numpy as np


@dataclass(frozen=True)
class Hierarchy:
    """Leaf regions and the ultrametric strength of every boundary between two of them.

    Attributes
    ----------
    labels : (H, W) int32, leaf-region id of every pixel, 0 .. n_leaves-1.
    n_leaves : number of leaf regions.
    pair_a, pair_b : (P,) int32, adjacent leaf-region pairs with pair_a < pair_b, sorted.
    pair_strength : (P,) float32 in (0, 1], ultrametric strength of each pair's boundary,
        normalised by the largest one.
    parents, altitudes : the hierarchy itself (higra parent array over leaves then merge
        nodes; normalised merge altitudes), for horizontal cuts and benchmarks.
    """

    labels: np.ndarray
    n_leaves: int
    pair_a: np.ndarray
    pair_b: np.ndarray
    pair_strength: np.ndarray
    parents: np.ndarray
    altitudes: np.ndarray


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


def build_hierarchy(strength: np.ndarray, orientation: np.ndarray | None = None) -> Hierarchy:
    """Build the hierarchy of an unthinned edge strength map (H, W) float32 in [0, 1]."""
    shape = strength.shape
    graph = hg.get_4_adjacency_graph(shape)
    weights = grid_edge_weights(strength)
    ori = None if orientation is None else grid_edge_orientations(orientation)
    tree, altitudes = hg.mean_pb_hierarchy(graph, weights, shape, edge_orientations=ori)
    rag = hg.CptHierarchy.get_leaf_graph(tree)
    labels = hg.CptRegionAdjacencyGraph.get_vertex_map(rag).reshape(shape).astype(np.int32)
    n_leaves = int(tree.num_leaves())
    altitudes = np.asarray(altitudes, dtype=np.float64)
    top = float(altitudes.max())
    if top <= 0:
        top = 1.0
    altitudes = altitudes / top
    src, dst = rag.edge_list()
    saliency = altitudes[tree.lowest_common_ancestor(src, dst)]
    a = np.minimum(src, dst).astype(np.int32)
    b = np.maximum(src, dst).astype(np.int32)
    order = np.lexsort((b, a))
    strength_pairs = np.asarray(saliency, dtype=np.float32)[order]
    # A watershed line never has zero mean boundary strength, but the lowest leaves of a flat
    # image can; keep every boundary strictly above λ = 0 so λ = 0 shows all leaf regions.
    strength_pairs = np.maximum(strength_pairs, np.float32(1e-6))
    return Hierarchy(
        labels=labels,
        n_leaves=n_leaves,
        pair_a=a[order],
        pair_b=b[order],
        pair_strength=strength_pairs,
        parents=np.asarray(tree.parents(), dtype=np.int64),
        altitudes=altitudes,
    )
