"""Regions: the faces of the visible contour map, and their mean colours.

Visibility is derived, never stored: an edge is *raw visible* when forced visible, or when not
forced and its strength exceeds λ. Leaf regions joined across raw-hidden edges form the
regions (union-find as connected components). A raw-visible edge whose two sides fall in one
region is an *orphan* and is hidden (seed 000, Post Split And Merge Operations), so every
visible edge separates two different regions and no visible edge dangles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from engine.contour_graph import OUTSIDE, ContourGraph

FOLLOW, FORCED_VISIBLE, FORCED_HIDDEN = 0, 1, -1


@dataclass(frozen=True)
class Faces:
    """The region partition at one State.

    Attributes
    ----------
    visible : (E,) bool, edges drawn (after orphan cleanup).
    leaf_region : (L,) int32, region id of every leaf region, 0 .. n_regions-1.
    n_regions : number of regions.
    """

    visible: np.ndarray
    leaf_region: np.ndarray
    n_regions: int


def raw_visibility(strength: np.ndarray, forced: np.ndarray, lam: float) -> np.ndarray:
    """(E,) bool: forced visible, or following λ with strength above it."""
    return (forced == FORCED_VISIBLE) | ((forced == FOLLOW) & (strength > lam))


def faces(graph: ContourGraph, n_leaves: int, forced: np.ndarray, lam: float) -> Faces:
    """Regions of the map at threshold ``lam`` with per-edge ``forced`` marks (E,) int8."""
    raw = raw_visibility(graph.edge_strength, forced, lam)
    a = graph.edge_regions[:, 0]
    b = graph.edge_regions[:, 1]
    hidden = np.flatnonzero(~raw & (a != OUTSIDE))
    joins = coo_matrix(
        (np.ones(hidden.shape[0], np.int8), (a[hidden], b[hidden])), shape=(n_leaves, n_leaves)
    )
    n_regions, leaf_region = connected_components(joins, directed=False)
    leaf_region = leaf_region.astype(np.int32)
    region_a = np.where(a == OUTSIDE, -1, leaf_region[np.maximum(a, 0)])
    visible = raw & (region_a != leaf_region[b])
    return Faces(visible=visible, leaf_region=leaf_region, n_regions=int(n_regions))


def region_colours(leaf_sum: np.ndarray, leaf_count: np.ndarray, f: Faces) -> np.ndarray:
    """(n_regions, 3) uint8 mean RGB of every region, from per-leaf sums (L, 3) and counts (L,)."""
    counts = np.bincount(f.leaf_region, weights=leaf_count, minlength=f.n_regions)
    out = np.empty((f.n_regions, 3), dtype=np.float64)
    for c in range(3):
        out[:, c] = np.bincount(f.leaf_region, weights=leaf_sum[:, c], minlength=f.n_regions)
    out /= np.maximum(counts, 1)[:, None]
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def region_label_image(leaf_labels: np.ndarray, f: Faces) -> np.ndarray:
    """(H, W) int32 region id of every pixel."""
    return f.leaf_region[leaf_labels]


@njit(cache=True)
def _colour_sums(image, labels, n):  # pragma: no cover - compiled
    sums = np.zeros((n, 3))
    counts = np.zeros(n)
    h, w = labels.shape
    for i in range(h):
        for j in range(w):
            k = labels[i, j]
            counts[k] += 1.0
            for c in range(3):
                sums[k, c] += image[i, j, c]
    return sums, counts


def leaf_colour_sums(image: np.ndarray, leaf_labels: np.ndarray, n_leaves: int):
    """Per-leaf RGB sums (L, 3) float64 and pixel counts (L,) float64 of ``image`` (H, W, 3).

    (Sums of integers, exact in float64 in any order; one compiled pass instead of three
    bincounts over strided channel views.)
    """
    labels = np.ascontiguousarray(leaf_labels).reshape(image.shape[:2])
    if labels.size and (int(labels.min()) < 0 or int(labels.max()) >= n_leaves):
        raise ValueError(f"leaf labels must lie in 0..{n_leaves - 1}")
    return _colour_sums(np.ascontiguousarray(image, dtype=np.uint8), labels, int(n_leaves))
