"""The contour graph after a Freehand cut (see :mod:`engine.brushes.topology`): re-traced in the
window of the cut leaves and merged into the old graph with stable edge ids.

A re-traced edge with the same crack set as a live old edge keeps that edge's id (its points
rewritten when they now run the other way or start elsewhere); the old edges of the crossed
leaves left without a match are retired; the others are appended, each with the old edge it was
cut from (its ancestry) and that edge's strength, or the edge map's where it has none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.brushes.index import CrackIndex, crack_ids, edge_cracks
from engine.brushes.leaf_cut import Cut, crack_pixels
from engine.contour_graph import OUTSIDE, ContourGraph, trace_contours


def _mix(ids: np.ndarray) -> np.ndarray:
    """splitmix64 of int64 ids: a fixed, well-spread hash for order-free set keys."""
    z = ids.astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15)
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def crack_set_keys(points: np.ndarray, offsets: np.ndarray, width: int):
    """Per polyline: (hash of its crack set, crack count); the hash ignores direction/start."""
    edge, x, y, vertical = edge_cracks(points, offsets)
    n = offsets.shape[0] - 1
    h = np.zeros(n, dtype=np.uint64)
    with np.errstate(over="ignore"):
        np.add.at(h, edge, _mix(crack_ids(x, y, vertical, width)))
    return h, np.diff(offsets) - 1


@dataclass(frozen=True, eq=False)
class Retraced:
    """The edges re-traced in the window that have a side in a touched leaf, in image
    coordinates: their polylines (list and flat points / offsets), sides and local node ids,
    and the local trace's node corners."""

    polylines: list
    points: np.ndarray
    offsets: np.ndarray
    regions: np.ndarray
    nodes: np.ndarray
    node_corner: np.ndarray


def retrace_window(cut: Cut) -> Retraced:
    """Re-trace the contour graph in the window of the cut leaves."""
    y0, y1, x0, x1 = cut.window
    no_pairs = np.zeros(0, np.int32)  # no leaf-pair strengths: merged_graph sets the strengths
    local = trace_contours(cut.labels[y0:y1, x0:x1], no_pairs, no_pairs, np.zeros(0, np.float32))
    lreg = local.edge_regions
    # keep the edges with a side in a crossed or new leaf: exact, since every corner of those
    # pixels has its four pixels inside the window; a kept edge touching OUTSIDE lies on the
    # image border (crossed pixels are at least one pixel inside any other window side)
    lk = np.flatnonzero(np.isin(lreg, cut.touched).any(axis=1))
    shift = np.array([x0, y0], np.int32)
    polylines = [local.points[local.offsets[k] : local.offsets[k + 1]] for k in lk.tolist()]
    lengths = np.array([p.shape[0] for p in polylines], dtype=np.int64)
    return Retraced(
        polylines=[p + shift for p in polylines],
        points=(np.concatenate(polylines) + shift).astype(np.int32),
        offsets=np.r_[0, np.cumsum(lengths)].astype(np.int64),
        regions=lreg[lk],
        nodes=local.edge_nodes[lk],
        node_corner=local.node_xy + shift,
    )


def _matched_edges(topo, crossed: np.ndarray, local: Retraced):
    """The live old edges with a side in a crossed leaf, and for each re-traced edge the
    index among them of the old edge with the same crack set (-1: a new edge)."""
    g = topo.graph
    is_crossed = np.zeros(topo.n_leaves + 1, dtype=bool)  # last slot: OUTSIDE (-1)
    is_crossed[crossed] = True
    old_aff = np.flatnonzero(
        ~topo.retired & (is_crossed[g.edge_regions[:, 0]] | is_crossed[g.edge_regions[:, 1]])
    )
    opts_list = [g.points[g.offsets[k] : g.offsets[k + 1]] for k in old_aff.tolist()]
    olen = np.array([p.shape[0] for p in opts_list], dtype=np.int64)
    ooffsets = np.r_[0, np.cumsum(olen)].astype(np.int64)
    opoints = np.concatenate(opts_list) if opts_list else np.zeros((0, 2), np.int32)
    w = g.shape[1]
    okey, ocount = crack_set_keys(opoints, ooffsets, w)
    lkey, lcount = crack_set_keys(local.points, local.offsets, w)
    old_lookup = {(int(k), int(c)): i for i, (k, c) in enumerate(zip(okey, ocount, strict=True))}
    match = np.array(
        [old_lookup.get((int(k), int(c)), -1) for k, c in zip(lkey, lcount, strict=True)],
        dtype=np.int64,
    )
    return old_aff, match


def _global_nodes(g: ContourGraph, old_idx: CrackIndex, local: Retraced):
    """The node corners after the insertion (new junctions appended) and the re-traced
    edges' end nodes as global ids (-1: a closed loop)."""
    used_nodes = np.unique(local.nodes[local.nodes >= 0])
    gnode = np.full(local.node_corner.shape[0], -1, dtype=np.int64)
    node_xy = g.node_xy
    if used_nodes.shape[0]:
        cxy = local.node_corner[used_nodes]
        existing = old_idx.node_at.at(cxy[:, 1], cxy[:, 0]).astype(np.int64)
        fresh = existing < 0
        existing[fresh] = g.n_nodes + np.arange(int(fresh.sum()))
        gnode[used_nodes] = existing
        node_xy = np.concatenate([node_xy, cxy[fresh]]).astype(np.int32)
    lnodes = np.where(local.nodes >= 0, gnode[np.maximum(local.nodes, 0)], -1)
    return node_xy, lnodes


def merged_graph(topo, old_idx: CrackIndex, cut: Cut, local: Retraced, edge_map):
    """The contour graph after the insertion into ``topo`` (the
    :class:`engine.brushes.topology.Topology` cut): the old arrays, kept edges rewritten,
    retired ones blanked, new ones appended; ``edge_map`` (H, W) float32 gives the strength of
    the edges made only of new cracks. Returns (graph, the edge id of every re-traced edge, the
    retired ids, each new edge's parent, the kept ids flipped and restarted)."""
    g = topo.graph
    h, w = g.shape
    e_old = g.n_edges
    old_aff, match = _matched_edges(topo, cut.crossed, local)
    matched_old = np.zeros(old_aff.shape[0], dtype=bool)
    matched_old[match[match >= 0]] = True
    retired_ids = old_aff[~matched_old]

    # ancestry of new edges: the old edge owning their first crack, if any
    _, lx, ly, lv = edge_cracks(local.points, local.offsets)
    first_crack = local.offsets[:-1] - np.arange(local.offsets.shape[0] - 1)
    fx, fy, fv = lx[first_crack], ly[first_crack], lv[first_crack]
    owner = np.where(
        fv, old_idx.vc.at(np.minimum(fy, h - 1), fx), old_idx.hc.at(fy, np.minimum(fx, w - 1))
    )
    new_local = np.flatnonzero(match < 0)
    n_app = new_local.shape[0]
    edge_id = np.empty(match.shape[0], dtype=np.int64)
    edge_id[match >= 0] = old_aff[match[match >= 0]]
    edge_id[new_local] = e_old + np.arange(n_app)
    node_xy, lnodes = _global_nodes(g, old_idx, local)

    regions = np.concatenate([g.edge_regions, np.zeros((n_app, 2), np.int32)])
    nodes = np.concatenate([g.edge_nodes, np.zeros((n_app, 2), np.int32)])
    strength = np.concatenate([g.edge_strength, np.zeros(n_app, np.float32)])
    regions[retired_ids] = OUTSIDE
    nodes[retired_ids] = -1
    strength[retired_ids] = 0.0
    regions[edge_id] = local.regions
    nodes[edge_id] = lnodes
    parent = owner[new_local].astype(np.int64)
    parent = np.where(parent >= 0, parent, -1)
    strength_new = np.empty(n_app, np.float32)
    inherit = parent >= 0
    strength_new[inherit] = g.edge_strength[parent[inherit]]
    if (~inherit).any():
        strength_new[~inherit] = _map_strength(
            edge_map, [local.polylines[i] for i in new_local[~inherit].tolist()]
        )
    strength[e_old:] = strength_new
    points, offsets, flipped, restarted = _merged_points(g, local, match, edge_id, new_local)
    graph = ContourGraph(
        shape=(h, w),
        node_xy=node_xy,
        edge_regions=regions.astype(np.int32, copy=False),
        edge_nodes=nodes.astype(np.int32, copy=False),
        edge_strength=strength.astype(np.float32, copy=False),
        offsets=offsets,
        points=points,
    )
    return graph, edge_id, retired_ids, parent, flipped, restarted


def _merged_points(g: ContourGraph, local: Retraced, match, edge_id, new_local):
    """(points, offsets, flipped ids, restarted ids): kept edges whose traced points differ
    rewritten in place (same cracks, so as many points), new edges appended."""
    flipped, restarted, rewrite = [], [], {}
    for j in np.flatnonzero(match >= 0).tolist():
        k = int(edge_id[j])
        new_p = local.points[local.offsets[j] : local.offsets[j + 1]]
        old_p = g.points[g.offsets[k] : g.offsets[k + 1]]
        if np.array_equal(new_p, old_p):
            continue
        rewrite[k] = new_p
        if np.array_equal(new_p, old_p[::-1]):
            flipped.append(k)
        else:
            restarted.append(k)
    new_pts = [local.points[local.offsets[j] : local.offsets[j + 1]] for j in new_local.tolist()]
    new_counts = np.array([p.shape[0] for p in new_pts], np.int64)
    points = np.concatenate([g.points] + new_pts) if new_pts else g.points.copy()
    if rewrite:
        ks = np.fromiter(rewrite, dtype=np.int64, count=len(rewrite))
        starts = g.offsets[ks]
        idx = np.concatenate(
            [np.arange(a0, a0 + rewrite[k].shape[0]) for a0, k in zip(starts, ks, strict=True)]
        )
        points[idx] = np.concatenate([rewrite[k] for k in ks.tolist()])
    offsets = np.r_[g.offsets, g.offsets[-1] + np.cumsum(new_counts)].astype(np.int64)
    return points, offsets, flipped, restarted


def _map_strength(edge_map: np.ndarray, polylines: list) -> np.ndarray:
    """Mean edge-map value of the pixels beside each crack, per polyline (≥ 1e-6)."""
    h, w = edge_map.shape
    counts = np.array([p.shape[0] for p in polylines], np.int64)
    edge, x, y, v = edge_cracks(np.concatenate(polylines), np.r_[0, np.cumsum(counts)])
    r1, c1, r2, c2 = crack_pixels(x, y, v, (h, w))
    total = np.zeros(len(polylines))
    n = np.zeros(len(polylines))
    for r, c in ((r1, c1), (r2, c2)):
        ok = (r >= 0) & (c >= 0) & (r < h) & (c < w)
        total += np.bincount(edge[ok], weights=edge_map[r[ok], c[ok]], minlength=len(polylines))
        n += np.bincount(edge[ok], minlength=len(polylines))
    return np.maximum(total / np.maximum(n, 1), 1e-6).astype(np.float32)
