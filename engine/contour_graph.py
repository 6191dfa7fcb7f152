"""The contour graph G = {N, E} of a leaf-region label image (seed 000, Contour Generation).

Boundaries run on the inter-pixel (crack) grid, so they are one element wide and every region
is closed. Geometry uses *area coordinates*: pixel (i, j) covers x ∈ [j, j+1], y ∈ [i, i+1], so
boundary points are the integer pixel corners (x, y), 0 ≤ x ≤ W, 0 ≤ y ≤ H.

- Nodes are junctions: corners where three or more boundary cracks meet.
- Edges are maximal chains of cracks between junctions, or closed loops. The image frame is
  part of the graph (edges between a leaf region and the outside, region id -1), so the faces
  of the map are exactly the regions.

Everything is a flat numpy array (struct of arrays): edge ``k``'s points are
``points[offsets[k]:offsets[k + 1]]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.chains import order_chains

OUTSIDE = -1  # region id of everything beyond the image frame


@dataclass(frozen=True)
class ContourGraph:
    """Struct-of-arrays contour graph.

    Attributes
    ----------
    shape : (H, W) of the image.
    node_xy : (N, 2) int32 corner coordinates (x, y) of the junctions.
    edge_regions : (E, 2) int32, the two leaf regions an edge separates, ascending
        (a frame edge has ``OUTSIDE`` first).
    edge_nodes : (E, 2) int32, node at the first and last point; -1 for closed loops.
    edge_strength : (E,) float32, ultrametric strength; +inf for the frame.
    offsets : (E + 1,) int64 into ``points``.
    points : (P, 2) int32 corner coordinates (x, y); a loop repeats its first point last.
    """

    shape: tuple[int, int]
    node_xy: np.ndarray
    edge_regions: np.ndarray
    edge_nodes: np.ndarray
    edge_strength: np.ndarray
    offsets: np.ndarray
    points: np.ndarray

    @property
    def n_edges(self) -> int:
        return int(self.edge_regions.shape[0])

    @property
    def n_nodes(self) -> int:
        return int(self.node_xy.shape[0])

    @property
    def is_frame(self) -> np.ndarray:
        """(E,) bool: edges on the image frame (always visible)."""
        return self.edge_regions[:, 0] == OUTSIDE

    @property
    def is_loop(self) -> np.ndarray:
        return self.edge_nodes[:, 0] < 0

    def edge_points(self, k: int) -> np.ndarray:
        """(n, 2) int32 corner coordinates of edge ``k`` in chain order."""
        return self.points[self.offsets[k] : self.offsets[k + 1]]

    @property
    def point_edge(self) -> np.ndarray:
        """(P,) int32: the edge each point belongs to."""
        return np.repeat(np.arange(self.n_edges, dtype=np.int32), np.diff(self.offsets))

    @property
    def edge_length(self) -> np.ndarray:
        """(E,) int64: number of cracks (unit segments) along each edge."""
        return np.diff(self.offsets) - 1


def _cracks(labels: np.ndarray):
    """Every boundary crack, oriented so the lower label lies on its normal side.

    Returns the start and end corner ids of each crack and its (lower, higher) side labels.
    With that orientation the cracks of one chain run head to tail.
    """
    h, w = labels.shape
    lp = np.full((h + 2, w + 2), OUTSIDE, dtype=np.int32)
    lp[1:-1, 1:-1] = labels
    cw = w + 1  # corners per row
    # Crack between padded pixels (r, c) above and (r+1, c) below: y = r, from x = c-1 to c;
    # travelling +x its normal side (dy, -dx) is the pixel above.
    hr, hc = np.nonzero(lp[:-1, :] != lp[1:, :])
    h_normal, h_other = lp[hr, hc], lp[hr + 1, hc]
    h_start, h_end = hr * cw + (hc - 1), hr * cw + hc
    # Crack between padded pixels (r, c) left and (r, c+1) right: x = c, from y = r-1 to r;
    # travelling +y its normal side is the pixel to the right.
    vr, vc = np.nonzero(lp[:, :-1] != lp[:, 1:])
    v_normal, v_other = lp[vr, vc + 1], lp[vr, vc]
    v_start, v_end = (vr - 1) * cw + vc, vr * cw + vc
    normal = np.concatenate([h_normal, v_normal])
    other = np.concatenate([h_other, v_other])
    start = np.concatenate([h_start, v_start]).astype(np.int64)
    end = np.concatenate([h_end, v_end]).astype(np.int64)
    flip = normal > other
    start, end = np.where(flip, end, start), np.where(flip, start, end)
    return start, end, np.minimum(normal, other), np.maximum(normal, other)


def trace_contours(
    labels: np.ndarray,
    pair_a: np.ndarray,
    pair_b: np.ndarray,
    pair_strength: np.ndarray,
) -> ContourGraph:
    """Build the contour graph of ``labels`` (H, W) int32 (ids 0 .. L-1).

    ``pair_a < pair_b`` (sorted lexicographically) with ``pair_strength`` give the strength of
    the boundary between every pair of adjacent leaf regions.
    """
    h, w = labels.shape
    cw = w + 1
    start, end, r1, r2 = _cracks(labels)
    n = start.shape[0]
    degree = np.bincount(np.concatenate([start, end]), minlength=(h + 1) * cw)
    junction = degree >= 3

    # At a degree-2 corner exactly one crack ends and one starts: that is the successor.
    crack_from = np.full(junction.shape[0], -1, dtype=np.int64)
    crack_from[start] = np.arange(n)  # unique where it matters: at degree-2 corners
    succ = np.where(junction[end], -1, crack_from[end])
    seq, is_start, _ = order_chains(succ)
    is_last = np.r_[is_start[1:], True]
    n_chains = int(is_start.sum())

    chain_index = np.cumsum(is_start) - 1
    out_pos = np.arange(n) + chain_index
    corner_seq = np.empty(n + n_chains, dtype=np.int64)
    corner_seq[out_pos] = start[seq]
    last_idx = np.flatnonzero(is_last)
    corner_seq[out_pos[last_idx] + 1] = end[seq[last_idx]]
    points = np.stack([corner_seq % cw, corner_seq // cw], axis=1).astype(np.int32)
    offsets = np.r_[out_pos[is_start], n + n_chains].astype(np.int64)

    first_crack = seq[is_start]
    regions = np.stack([r1[first_crack], r2[first_crack]], axis=1).astype(np.int32)
    first_corner = corner_seq[offsets[:-1]]
    last_corner = corner_seq[offsets[1:] - 1]
    loop = ~(junction[first_corner] | junction[last_corner])

    node_corners = np.flatnonzero(junction)
    node_of_corner = np.full(junction.shape[0], -1, dtype=np.int32)
    node_of_corner[node_corners] = np.arange(node_corners.shape[0], dtype=np.int32)
    edge_nodes = np.stack([node_of_corner[first_corner], node_of_corner[last_corner]], axis=1)
    edge_nodes[loop] = -1
    node_xy = np.stack([node_corners % cw, node_corners // cw], axis=1).astype(np.int32)

    strength = lookup_pair_strength(regions, pair_a, pair_b, pair_strength)
    return ContourGraph(
        shape=(h, w),
        node_xy=node_xy,
        edge_regions=regions,
        edge_nodes=edge_nodes.astype(np.int32),
        edge_strength=strength,
        offsets=offsets,
        points=points,
    )


def lookup_pair_strength(
    regions: np.ndarray, pair_a: np.ndarray, pair_b: np.ndarray, pair_strength: np.ndarray
) -> np.ndarray:
    """Strength of each (E, 2) region pair; +inf where one side is ``OUTSIDE``."""
    out = np.full(regions.shape[0], np.inf, dtype=np.float32)
    inner = regions[:, 0] != OUTSIDE
    if pair_a.shape[0] == 0 or not inner.any():
        return out
    scale = np.int64(max(int(pair_b.max()), int(regions.max())) + 1)
    keys = pair_a.astype(np.int64) * scale + pair_b
    q = regions[inner, 0].astype(np.int64) * scale + regions[inner, 1]
    pos = np.searchsorted(keys, q)
    pos = np.minimum(pos, keys.shape[0] - 1)
    if not np.array_equal(keys[pos], q):
        raise ValueError("contour graph: a boundary has no strength in the hierarchy")
    out[inner] = pair_strength[pos]
    return out
