"""The region hierarchy of an edge map and its ultrametric contour map (UCM), with higra.

An oriented-watershed, mean-boundary-probability hierarchy (Arbelaez et al. 2011, as
``higra.mean_pb_hierarchy``) over the 4-adjacency pixel graph. Its leaves are the watershed
super-pixels of the edge map (the *leaf regions*); the ultrametric strength of the boundary
between two adjacent leaf regions is the altitude at which they merge. Thresholding that
strength at any λ yields a partition into closed regions. Regions smaller than ``min_area``
pixels (slivers on the flanks of strong edges) are absorbed into their most similar neighbour.

By default the merge order is globalised as gPb does (its "sPb"): each frontier's mean
strength is raised by the normalised-cut boundary strength of the watershed regions
(:mod:`engine.spectral`), so boundaries that split the image into large parts outrank locally
strong but enclosed ones. The merge trees themselves are built in :mod:`engine.mean_pb`.

The watershed runs on the unthinned map, but the frontier means that order the merges are taken
on :func:`frontier_map` (half the map, half its crests suppressed across the detector's normal):
a watershed line along an edge's flank ranks low, one on its crest keeps its strength. Given
the detector's oriented response, the map's share is replaced by the oriented watershed's
(:mod:`engine.owt`: the response across each line's own direction, lines that hug the frame
at zero). Given the image, the levels below λ 0.5 are rebuilt by colour
(:mod:`engine.colour_levels`). What each of these steps scores on BSDS500: BENCHMARKS.md,
Boundary quality.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import higra as hg
import numpy as np

from engine.cache import EngineCache
from engine.colour_levels import colour_levels
from engine.edges import OrientedEdges
from engine.errors import InputError
from engine.grid import (
    grid_edge_orientations,
    grid_edge_weights,
    grid_graph,
    implicit_grid_graph,
)
from engine.mean_pb import (
    SPECTRAL_WEIGHT,
    add_spectral,
    multiscale_spectral_hierarchy,
    spectral_mean_pb_hierarchy,
)
from engine.owt import oriented_frontier
from engine.region_tree import absorb_small_regions


@dataclass(frozen=True)
class Hierarchy:
    """Leaf regions and the ultrametric strength of every boundary between two of them.

    Attributes
    ----------
    labels : (H, W) int32, leaf-region id of every pixel, 0 .. n_leaves-1.
    n_leaves : number of leaf regions.
    pair_a, pair_b : (P,) int32, adjacent leaf-region pairs with pair_a < pair_b, sorted.
    pair_strength : (P,) float32 in (0, 1], ultrametric strength of each pair's boundary in
        the strength map's own units (not normalised per image, so one λ means the same
        contrast on every image), clipped to 1.
    parents, altitudes : the hierarchy itself (higra parent array over leaves then merge
        nodes; merge altitudes in the same units), for horizontal cuts and benchmarks.
    """

    labels: np.ndarray
    n_leaves: int
    pair_a: np.ndarray
    pair_b: np.ndarray
    pair_strength: np.ndarray
    parents: np.ndarray
    altitudes: np.ndarray


def _check(strength: np.ndarray, orientation: np.ndarray | None) -> None:
    if not isinstance(strength, np.ndarray) or strength.ndim != 2 or min(strength.shape) < 2:
        shape = getattr(strength, "shape", None)
        raise InputError(f"build_hierarchy needs an (H, W) strength map, H, W ≥ 2; got {shape}")
    if not np.issubdtype(strength.dtype, np.floating) or not np.isfinite(strength).all():
        raise InputError(f"build_hierarchy needs a finite float strength map, got {strength.dtype}")
    if orientation is not None and np.shape(orientation) != strength.shape:
        raise InputError(
            f"orientation shape {np.shape(orientation)} does not match strength {strength.shape}"
        )


AUTO_MIN_AREA = 2e-4  # default smallest region, as a fraction of the image's pixels
# default smallest colour-level leaf (21 px at 1024²), ten times finer than AUTO_MIN_AREA:
# small patches of their own colour are what the mean-colour fills need
COLOUR_MIN_AREA = 2e-5


CREST_MIX = 0.5  # share of the crest map in the frontier means; 2-fold CV (BENCHMARKS.md)
# the crest's share beside the oriented watershed's response (engine.owt), chosen on BSDS500
OWT_CREST_MIX = 0.65


def frontier_map(
    strength: np.ndarray, mix: float = CREST_MIX, normal: np.ndarray | None = None
) -> np.ndarray:
    """The map whose means along the watershed lines rank the boundaries, float32 (H, W).

    (1 − mix) · strength + mix · its crests (non-maximum suppressed
    across ``normal``, the boundary normal per pixel — the detector's, or else the map's
    ridge normal — then widened to 3×3). A watershed line that runs along the flank of a
    strong edge, not on its crest, sees the flank's high strength but none of the crest: so
    the crest share does part of what the oriented watershed (OWT) is for; beside it,
    :mod:`engine.owt` evaluates the detector's own response across each line (higra's OWT,
    which scales each line element by its agreement with the normal, scores lower:
    BENCHMARKS.md).
    """
    from engine.edges import non_maximum_suppression, ridge_orientation

    s = strength.astype(np.float32)
    crest = non_maximum_suppression(s, ridge_orientation(s) if normal is None else normal)
    crest = cv2.dilate(crest, np.ones((3, 3), np.uint8))
    return ((1.0 - mix) * s + mix * crest).astype(np.float32)


def _fine_frontier(strength, crest: float, normal, oriented: OrientedEdges | None):
    """The frontier weights of the full-scale map: the crest blend of :func:`frontier_map`,
    or, given the detector's oriented response, the oriented watershed's
    (:func:`engine.owt.oriented_frontier`, a function of the watershed labels)."""
    if oriented is None:
        return grid_edge_weights(frontier_map(strength, crest, normal))
    crest_w = grid_edge_weights(frontier_map(strength, 1.0, normal))
    return lambda labels: oriented_frontier(labels, oriented, crest_w, crest)


STRENGTH_GAIN = 1.4  # mean-strength units → λ; see :func:`calibrate`
_KNEE = 0.9


def calibrate(x: np.ndarray) -> np.ndarray:
    """Merge altitudes (mean edge-strength units) → boundary strengths λ in [0, 1), float64.

    ×:data:`STRENGTH_GAIN` (chosen so λ 0.3 / 0.5 / 0.7 cut the skimage coffee, chelsea and
    astronaut pictures into about as many regions as stretching each image's strengths to
    reach 1 would), rolling off smoothly above 0.9 so the strongest boundaries
    stay distinct below 1. Fixed and strictly increasing: it changes which λ gives a cut,
    never which cuts exist or their order across images.
    """
    y = STRENGTH_GAIN * np.maximum(np.asarray(x, dtype=np.float64), 0.0)
    top = 1.0 - _KNEE
    t = np.maximum(y - _KNEE, 0.0) / top
    return np.where(y <= _KNEE, y, _KNEE + top * t / (1.0 + t))


def build_hierarchy(
    strength: np.ndarray,
    orientation: np.ndarray | None = None,
    min_area: int | None = None,
    coarser: Sequence[np.ndarray] = (),
    spectral: float = SPECTRAL_WEIGHT,
    image: np.ndarray | None = None,
    crest: float | None = None,
    normal: np.ndarray | None = None,
    oriented: OrientedEdges | None = None,
    cache: EngineCache | None = None,
) -> Hierarchy:
    """Build the hierarchy of an unthinned edge strength map (H, W) float32 in [0, 1].

    ``orientation`` (H, W), optional: the boundary normal's angle in [0, π) per pixel (x axis
    towards the column index, y towards the row index). Given, the oriented watershed
    re-weights each watershed arc fragment by how well its direction agrees with it.
    ``min_area``: regions smaller than this many pixels are merged away (0: keep every
    watershed basin; None: :data:`AUTO_MIN_AREA` of the image, 31 px on a 481×321 benchmark
    image, 210 px at 1024², which removes the slivers; the colour levels' leaves then default
    to :data:`COLOUR_MIN_AREA`, an explicit value sets both).
    ``coarser``: strength maps of the same image computed at coarser scales, each (H, W) like
    ``strength`` (see :func:`engine.edges.coarser_strengths`). Given, the hierarchy is the
    multiscale mean-pb one (Pont-Tuset et al., MCG): each scale's hierarchy is aligned to the
    fine leaves and their saliencies averaged — better boundaries, about 3× the cost.
    ``spectral``: weight in [0, 1] of the spectral (normalised-cut) boundary strength of the
    watershed regions, blended into each frontier's mean strength before merging (0: plain
    mean-pb; see :func:`spectral_mean_pb_hierarchy`); with ``orientation`` or ``coarser`` it
    is blended into the finished hierarchy's leaf-boundary saliencies instead, tree rebuilt.
    ``crest``: share in [0, 1] of the map's crests in the frontier means that rank the
    boundaries (:func:`frontier_map`; 0: the plain map; None: ``oriented.crest`` if it names
    one, else :data:`CREST_MIX`, or :data:`OWT_CREST_MIX` beside the oriented watershed);
    ``normal`` (H, W), optional: the
    detector's boundary normal per pixel for it (see
    :func:`engine.edges.edge_strength_and_normal`), else the map's ridge normal.
    ``oriented``: the detector's oriented response (:func:`engine.edges.oriented_edges`, its
    ``strength`` the map given); with it (and no ``orientation``; with ``coarser``, at the
    full scale) the other share of the means is the oriented watershed's (:mod:`engine.owt`:
    the response across each line's own direction, lines hugging the frame at zero) instead
    of the plain map. Its normal is the crest's.
    Strengths are in the map's own units, never normalised per image.
    ``image``: the (H, W, 3) uint8 RGB picture the map is of. Given, the levels below
    λ = :data:`engine.colour_levels.COLOUR_BELOW` are rebuilt from finer leaves by colour
    (Ward; :mod:`engine.colour_levels`): the cuts above are unchanged, those below split each
    region where its colour says so (finer leaves, far better mean-colour fidelity).
    ``cache``: the owner's :class:`engine.cache.EngineCache`, where the grid graph of this
    shape is kept (None: it is built for this call only).
    """
    normal, crest, use_owt = _checked_options(
        strength, orientation, spectral, crest, normal, oriented, coarser, image
    )
    colour_min_area = min_area
    if min_area is None:
        min_area = int(AUTO_MIN_AREA * strength.size)
        colour_min_area = int(COLOUR_MIN_AREA * strength.size)
    shape = (int(strength.shape[0]), int(strength.shape[1]))
    # the plain (spectral) mean-pb hierarchy only builds region graphs on the grid, which
    # higra's implicit grid graph carries; the others walk the explicit one's edges
    explicit = bool(coarser) or orientation is not None
    graph = grid_graph(shape, cache) if explicit else implicit_grid_graph(shape)
    weights = grid_edge_weights(strength)
    ori = None if orientation is None else grid_edge_orientations(orientation)
    fine = None  # the full-scale frontier weights, for the mean-pb hierarchies below
    if ori is None and (crest or use_owt):
        fine = _fine_frontier(strength, crest, normal, oriented if use_owt else None)
    tree, altitudes = _merge_tree(graph, shape, weights, ori, coarser, spectral, fine, crest)
    labels, n_leaves, a, b, sal, parents, altitudes = _leaves(tree, altitudes, min_area, shape)
    # No per-image normalisation: with it a common λ (the benchmark's ODS, a user's default)
    # would cut a low-contrast image as deep as a high-contrast one. One fixed, strictly
    # increasing calibration instead (it changes no cut).
    altitudes = calibrate(altitudes)
    a = a.astype(np.int32)
    b = b.astype(np.int32)
    order = np.lexsort((b, a))
    a, b = a[order], b[order]
    strength_pairs = calibrate(np.asarray(sal, dtype=np.float64)).astype(np.float32)[order]
    if image is not None and n_leaves > 1:
        labels, n_leaves, a, b, sal = colour_levels(
            image, labels, (a, b, strength_pairs), parents, altitudes, colour_min_area
        )
        strength_pairs = sal.astype(np.float32)
        parents, altitudes = _canonical_tree(n_leaves, a, b, sal)
    # A watershed line never has zero mean boundary strength, but the lowest leaves of a flat
    # image can; keep every boundary strictly above λ = 0 so λ = 0 shows all leaf regions.
    strength_pairs = np.maximum(strength_pairs, np.float32(1e-6))
    return Hierarchy(
        labels=labels,
        n_leaves=n_leaves,
        pair_a=a,
        pair_b=b,
        pair_strength=strength_pairs,
        parents=parents,
        altitudes=altitudes,
    )


def _checked_options(strength, orientation, spectral, crest, normal, oriented, coarser, image):
    """Validate :func:`build_hierarchy`'s inputs; returns (normal, crest share, whether the
    oriented watershed ranks the frontiers)."""
    _check(strength, orientation)
    if normal is not None and np.shape(normal) != strength.shape:
        raise InputError(f"normal shape {np.shape(normal)} does not match {strength.shape}")
    if not 0.0 <= spectral <= 1.0:
        raise InputError(f"spectral weight must lie in [0, 1], got {spectral}")
    use_owt = oriented is not None and oriented.minor is not None and orientation is None
    if oriented is not None:
        for name in ("strength", "normal", "minor"):
            field = getattr(oriented, name)
            if field is not None and np.shape(field) != strength.shape:
                raise InputError(
                    f"oriented edges' {name} shape {np.shape(field)} does not match "
                    f"{strength.shape}"
                )
        normal = oriented.normal if normal is None else normal
    if crest is None and oriented is not None:
        crest = oriented.crest
    if crest is None:
        crest = OWT_CREST_MIX if use_owt else CREST_MIX
    if not 0.0 <= crest <= 1.0:
        raise InputError(f"crest share must lie in [0, 1], got {crest}")
    for c in coarser:
        _check(c, None)
        if c.shape != strength.shape:
            raise InputError(f"coarser map shape {c.shape} does not match {strength.shape}")
    shape = strength.shape
    if image is not None and (
        np.shape(image) != shape + (3,) or np.asarray(image).dtype != np.uint8
    ):
        raise InputError(
            f"build_hierarchy: image must be (H, W, 3) uint8 like the map {shape}, "
            f"got {np.shape(image)} {np.asarray(image).dtype}"
        )
    return normal, crest, use_owt


def _merge_tree(graph, shape, weights, ori, coarser, spectral, fine, crest):
    """The merge tree of the watershed regions of the (H, W) ``shape`` grid and its altitudes
    (mean-pb, spectral, multiscale or oriented, as :func:`build_hierarchy`'s options say)."""
    if coarser:
        others = [grid_edge_weights(c) for c in coarser]
        if ori is None:
            fronts = None
            if fine is not None:
                fronts = [fine] + [grid_edge_weights(frontier_map(m, crest)) for m in coarser]
            return multiscale_spectral_hierarchy(graph, weights, others, spectral, fronts)
        tree, altitudes = hg.multiscale_mean_pb_hierarchy(
            graph, weights, others, shape, edge_orientations=ori
        )
    elif ori is None:
        return spectral_mean_pb_hierarchy(graph, weights, spectral, fine)
    else:
        tree, altitudes = hg.mean_pb_hierarchy(graph, weights, shape, edge_orientations=ori)
    if spectral:
        tree, altitudes = add_spectral(tree, altitudes, weights, spectral)
    return tree, altitudes


def _canonical_tree(n_leaves: int, a: np.ndarray, b: np.ndarray, strength: np.ndarray):
    """(parents int64, altitudes float64) of the canonical merge tree of leaf pairs (a, b)."""
    leaf_graph = hg.UndirectedGraph(n_leaves)
    leaf_graph.add_edges(a, b)
    tree, alt = hg.bpt_canonical(leaf_graph, strength)
    return np.asarray(tree.parents(), dtype=np.int64), np.asarray(alt, dtype=np.float64)


def _leaves(tree, altitudes, min_area: int, shape: tuple[int, int]):
    """The leaf regions of a merge tree once regions under ``min_area`` px are absorbed:
    (labels (H, W) int32, n_leaves, pairs a, b, their strengths, parents, altitudes)."""
    altitudes = np.asarray(altitudes, dtype=np.float64)
    rag = hg.CptHierarchy.get_leaf_graph(tree)
    vertex_map = np.asarray(hg.CptRegionAdjacencyGraph.get_vertex_map(rag))
    if min_area > 1 and tree.num_leaves() > 1:
        group, n_leaves, a, b, sal = absorb_small_regions(
            tree, altitudes, rag, vertex_map, min_area
        )
        labels = group[vertex_map].reshape(shape).astype(np.int32)
        if n_leaves > 1:
            parents, altitudes = _canonical_tree(n_leaves, a, b, sal)
        else:
            parents, altitudes = np.zeros(1, np.int64), np.zeros(1)
        return labels, n_leaves, a, b, sal, parents, altitudes
    labels = vertex_map.reshape(shape).astype(np.int32)
    src, dst = rag.edge_list()
    sal = altitudes[tree.lowest_common_ancestor(src, dst)]
    a, b = np.minimum(src, dst), np.maximum(src, dst)
    parents = np.asarray(tree.parents(), dtype=np.int64)
    return labels, int(tree.num_leaves()), a, b, sal, parents, altitudes
