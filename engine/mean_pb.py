"""Merge trees of watershed regions by their mean boundary strength, with higra.

The mean-pb hierarchy (Arbelaez et al. 2011): watershed regions of a 4-adjacency edge weight
map merged by average linkage of their frontiers' mean weights, each frontier weighted by its
length. Here each frontier's mean can be raised by the normalised-cut boundary strength of
the region graph (gPb's "sPb", :func:`engine.spectral.region_spectral_boundaries`), in one
hierarchy (:func:`spectral_mean_pb_hierarchy`), across scales (MCG's multiscale alignment,
:func:`multiscale_spectral_hierarchy`), or on a finished tree (:func:`add_spectral`).
:func:`engine.hierarchy.build_hierarchy` chooses among them. Weights are in the edge map's own
units, never normalised per image.
"""

from __future__ import annotations

from collections.abc import Callable

import higra as hg
import numpy as np

from engine.spectral import region_spectral_boundaries
from engine.watershed import higra_rag, watershed_labels

# The spectral step's constants, chosen by 2-fold cross-validation on the BSDS500 sample (see
# BENCHMARKS.md): weight of sPb against the frontier mean, eigenvectors, affinity softness.
SPECTRAL_WEIGHT = 0.2  # = 0.25 added to the mean, then scaled by 1/1.25
SPECTRAL_VECTORS = 8
SPECTRAL_RHO = 0.3


def spectral_mean_pb_hierarchy(
    graph,
    weights: np.ndarray,
    spectral: float = 0.0,
    frontier: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None,
):
    """Watershed regions of ``weights`` (4-adjacency edge weights) merged by average linkage of
    their frontier means raised by the region graph's spectral boundary strength.

    Average linkage over the watershed regions' adjacency graph, each frontier weighted by its
    length, is what ``hg.mean_pb_hierarchy`` computes (without orientations); here a frontier's
    value is (1 − w) · mean + w · top · sPb, w = ``spectral``, top the largest frontier mean and
    sPb :func:`engine.spectral.region_spectral_boundaries` in [0, 1]. ``frontier``: other
    edge weights for the means (the watershed is always of ``weights``), or a function of the
    (H, W) watershed labels that returns them (the oriented watershed needs the lines).
    Returns (tree, altitudes).
    """
    # the grid versions of hg.labelisation_watershed / make_region_adjacency_graph_from_
    # labelisation: the same labels and numbering, a fifth of the CPU, the GIL released
    shape = tuple(hg.CptGridGraph.get_shape(graph))
    labels = watershed_labels(weights, shape)
    rag = higra_rag(graph, labels)
    if callable(frontier):
        frontier = frontier(labels.reshape(shape))
    mean, length, area = frontier_stats(rag, weights if frontier is None else frontier)
    values = mean
    if spectral and len(mean):
        values = blend(mean, spectral_strength(rag, mean, length, area), spectral)
    return hg.binary_partition_tree_average_linkage(rag, values, length)


def frontier_stats(rag, weights: np.ndarray):
    """Per region-graph edge: mean weight and length of the frontier; per region: its area."""
    mean = np.asarray(hg.rag_accumulate_on_edges(rag, hg.Accumulators.mean, weights))
    ones = np.ones_like(weights)
    length = np.asarray(hg.rag_accumulate_on_edges(rag, hg.Accumulators.sum, ones))
    vertex_map = np.asarray(hg.CptRegionAdjacencyGraph.get_vertex_map(rag))
    area = np.bincount(vertex_map, minlength=rag.num_vertices()).astype(np.float64)
    return mean, length, area


def spectral_strength(rag, mean, length, area) -> np.ndarray:
    src, dst = rag.edge_list()
    # affinities from the means relative to the image's strongest frontier, so the cut (and
    # ρ) does not depend on the map's overall contrast
    top = float(mean.max()) if len(mean) else 0.0
    rel = mean / top if top > 0 else mean
    return region_spectral_boundaries(src, dst, rel, length, area, SPECTRAL_VECTORS, SPECTRAL_RHO)


def multiscale_spectral_hierarchy(
    graph, weights: np.ndarray, others, spectral: float, frontiers=None
):
    """higra's multiscale mean-pb (MCG) with each scale's hierarchy the spectral one.

    Each scale's hierarchy (:func:`spectral_mean_pb_hierarchy`, with that scale's
    ``frontiers`` weights if given) is aligned to the fine
    scale's leaves (``hg.align_hierarchies``), the saliencies of the pixel graph's edges are
    averaged, and the result is merged once more by plain average linkage.
    """
    frontiers = frontiers or [None] * (1 + len(others))
    tree_f, alt_f = spectral_mean_pb_hierarchy(graph, weights, spectral, frontiers[0])
    saliency = np.asarray(hg.saliency(tree_f, alt_f), dtype=np.float64)
    supervertices = hg.labelisation_hierarchy_supervertices(tree_f, alt_f)
    coarse = [
        spectral_mean_pb_hierarchy(graph, w, spectral, f)
        for w, f in zip(others, frontiers[1:], strict=True)
    ]
    for aligned in hg.align_hierarchies(graph, supervertices, coarse):
        saliency = saliency + np.asarray(aligned, dtype=np.float64)
    return spectral_mean_pb_hierarchy(graph, saliency / (1 + len(others)))


def blend(values: np.ndarray, spb: np.ndarray, weight: float) -> np.ndarray:
    """(1 − w) · values + w · top · sPb, top the largest value: a convex blend, so the result
    stays in the values' units and range (one λ keeps meaning the same contrast)."""
    return (1.0 - weight) * values + weight * float(values.max()) * spb


def add_spectral(tree, altitudes, weights: np.ndarray, spectral: float):
    """Raise the leaf-boundary saliency of any hierarchy over watershed regions by their
    spectral strength and rebuild it (for the multiscale mode, whose merges are not a single
    average linkage)."""
    rag = hg.CptHierarchy.get_leaf_graph(tree)
    if rag.num_edges() == 0:
        return tree, altitudes
    src, dst = rag.edge_list()
    sal = np.asarray(altitudes, dtype=np.float64)[tree.lowest_common_ancestor(src, dst)]
    mean, length, area = frontier_stats(rag, weights)
    return hg.bpt_canonical(rag, blend(sal, spectral_strength(rag, mean, length, area), spectral))
