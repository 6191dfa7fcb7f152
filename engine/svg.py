"""SVG export of a contour map: each visible chain fitted once, shared by its two regions.

Visible edges meeting at a junction whose other edges are hidden are joined into one chain
first, so curves are not cut where nothing meets. Every chain is fitted with cubic Béziers
once; a region's path walks its chains (reversed where the region lies on the other side),
so neighbouring fills share exactly the same curve: no gaps, no overlaps. Holes are separate
subpaths under the even-odd rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.bezier import Fit, fit_polylines
from engine.chains import order_chains
from engine.contour_graph import OUTSIDE, ContourGraph
from engine.regions import Faces

DEFAULT_TOLERANCE = 0.5  # px: how far a fitted curve may stray from the crack midpoints


@dataclass(frozen=True)
class VisibleChains:
    """Visible edges joined into chains, oriented with the lower region on the normal side.

    Attributes
    ----------
    edges : list of (k,) int arrays of edge ids per chain, in order.
    flipped : list of (k,) bool arrays: edge traversed against its stored direction.
    regions : (C, 2) int32 (normal-side region, other region); normal < other, -1 outside.
    nodes : (C, 2) int32 first and last node, -1 for closed chains.
    pts, offsets, closed : fit input polylines (P, 2) float64, (C + 1,), (C,).
    """

    edges: list
    flipped: list
    regions: np.ndarray
    nodes: np.ndarray
    pts: np.ndarray
    offsets: np.ndarray
    closed: np.ndarray


def visible_chains(
    graph: ContourGraph, f: Faces, geometry: dict[int, np.ndarray] | None = None
) -> VisibleChains:
    """Join the visible edges of ``f`` into chains and build their fitting polylines.

    ``geometry`` maps an edge id to an override polyline (n, 2) float (smoothing) that runs
    in the edge's stored direction between the same end points.
    """
    geometry = geometry or {}
    vis = np.flatnonzero(f.visible)
    ra = graph.edge_regions[vis, 0]
    rb = graph.edge_regions[vis, 1]
    reg_n = np.where(ra == OUTSIDE, -1, f.leaf_region[np.maximum(ra, 0)])
    reg_o = f.leaf_region[rb]
    flip = reg_n > reg_o
    lo, hi = np.where(flip, reg_o, reg_n), np.where(flip, reg_n, reg_o)
    n0, n1 = graph.edge_nodes[vis, 0], graph.edge_nodes[vis, 1]
    start = np.where(flip, n1, n0)
    end = np.where(flip, n0, n1)
    n_vis = vis.shape[0]
    has_nodes = start >= 0
    degree = np.bincount(
        np.concatenate([start[has_nodes], end[has_nodes]]), minlength=max(graph.n_nodes, 1)
    )
    starting_here = np.full(max(graph.n_nodes, 1), -1, dtype=np.int64)
    starting_here[start[has_nodes]] = np.flatnonzero(has_nodes)
    succ = np.full(n_vis, -1, dtype=np.int64)
    joinable = has_nodes & (degree[np.maximum(end, 0)] == 2)
    succ[joinable] = starting_here[end[joinable]]
    seq, is_start, is_cycle = order_chains(succ)
    bounds = np.r_[np.flatnonzero(is_start), n_vis]

    edges, flipped, pts_list, lengths = [], [], [], []
    regions = np.zeros((bounds.shape[0] - 1, 2), dtype=np.int32)
    nodes = np.full((bounds.shape[0] - 1, 2), -1, dtype=np.int32)
    closed = np.zeros(bounds.shape[0] - 1, dtype=bool)
    for c in range(bounds.shape[0] - 1):
        local = seq[bounds[c] : bounds[c + 1]]
        ids = vis[local]
        fl = flip[local]
        edges.append(ids)
        flipped.append(fl)
        regions[c] = lo[local[0]], hi[local[0]]
        corner_parts = []
        for i, (k, rev) in enumerate(zip(ids.tolist(), fl.tolist(), strict=True)):
            g = geometry.get(k)
            p = graph.points[graph.offsets[k] : graph.offsets[k + 1]] if g is None else g
            if rev:
                p = p[::-1]
            corner_parts.append(p if i == 0 else p[1:])
        corners = np.concatenate(corner_parts).astype(np.float64)
        is_closed = bool(is_cycle[c]) or start[local[0]] < 0
        closed[c] = is_closed
        if not is_closed:
            nodes[c] = start[local[0]], end[local[-1]]
        # The frame keeps its pixel corners: it is straight, and the image's corner pixels
        # would be cut off by midpoints.
        poly = _turns(corners) if regions[c, 0] < 0 else _crack_midpoints(corners, is_closed)
        pts_list.append(poly)
        lengths.append(poly.shape[0])
    pts = np.concatenate(pts_list) if pts_list else np.zeros((0, 2))
    offsets = np.r_[0, np.cumsum(lengths)].astype(np.int64)
    return VisibleChains(edges, flipped, regions, nodes, pts, offsets, closed)


def _crack_midpoints(corners: np.ndarray, closed: bool) -> np.ndarray:
    """Replace a pixel-corner staircase by the midpoints of its cracks.

    An open chain keeps its two end corners exactly (they are junctions other chains share);
    a closed one repeats its first midpoint last.
    """
    mids = 0.5 * (corners[1:] + corners[:-1])
    if closed:
        return np.concatenate([mids, mids[:1]])
    return np.concatenate([corners[:1], mids, corners[-1:]])


def _turns(corners: np.ndarray) -> np.ndarray:
    """The corners of a polyline where its direction changes (and its two ends)."""
    if corners.shape[0] <= 2:
        return corners
    d = np.diff(corners, axis=0)
    turn = np.any(d[1:] != d[:-1], axis=1)
    return np.concatenate([corners[:1], corners[1:-1][turn], corners[-1:]])


def _fmt(v: float) -> str:
    s = f"{v:.2f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _segments_d(ctrl: np.ndarray, is_line: np.ndarray, reverse: bool, move: bool) -> list[str]:
    """Path commands for a chain's segments, optionally walked backwards."""
    if reverse:
        ctrl = ctrl[::-1, ::-1]
        is_line = is_line[::-1]
    out = []
    if move:
        out.append(f"M{_fmt(ctrl[0, 0, 0])} {_fmt(ctrl[0, 0, 1])}")
    for seg, line in zip(ctrl, is_line, strict=True):
        if line:
            out.append(f"L{_fmt(seg[3, 0])} {_fmt(seg[3, 1])}")
        else:
            out.append(
                f"C{_fmt(seg[1, 0])} {_fmt(seg[1, 1])} {_fmt(seg[2, 0])} {_fmt(seg[2, 1])} "
                f"{_fmt(seg[3, 0])} {_fmt(seg[3, 1])}"
            )
    return out


def region_cycles(chains: VisibleChains, n_regions: int) -> list[list[list[tuple[int, bool]]]]:
    """For each region, its boundary as closed trails of (chain, reversed) pairs.

    Walking every chain with its region on the normal side turns each region's boundary into
    a balanced directed graph, so a greedy walk from any chain only gets stuck back where it
    started: each walk is one closed trail (a subpath under the even-odd rule).
    """
    per_region: list[list[tuple[int, bool]]] = [[] for _ in range(n_regions)]
    for c, (lo, hi) in enumerate(chains.regions.tolist()):
        if lo >= 0:
            per_region[lo].append((c, False))
        per_region[hi].append((c, True))
    nodes = chains.nodes.tolist()
    closed = chains.closed.tolist()
    result = []
    for items in per_region:
        trails = [[item] for item in items if closed[item[0]]]
        walks = [item for item in items if not closed[item[0]]]
        out_of: dict[int, list[tuple[int, bool]]] = {}
        for c, rev in walks:
            out_of.setdefault(nodes[c][1] if rev else nodes[c][0], []).append((c, rev))
        used: set[tuple[int, bool]] = set()
        for item in walks:
            if item in used:
                continue
            trail = []
            c, rev = item
            here = nodes[c][1] if rev else nodes[c][0]
            while True:
                bucket = out_of.get(here)
                while bucket and bucket[0] in used:
                    bucket.pop(0)
                if not bucket:
                    break
                nxt = item if item in bucket and not trail else bucket[0]
                bucket.remove(nxt)
                used.add(nxt)
                trail.append(nxt)
                here = nodes[nxt[0]][0] if nxt[1] else nodes[nxt[0]][1]
            trails.append(trail)
        result.append(trails)
    return result


def to_svg(
    graph: ContourGraph,
    f: Faces,
    colours: np.ndarray,
    geometry: dict[int, np.ndarray] | None = None,
    outline: bool = False,
    tolerance: float = DEFAULT_TOLERANCE,
) -> str:
    """The SVG document of the map: filled regions (mean colours) or outlines only."""
    h, w = graph.shape
    chains = visible_chains(graph, f, geometry)
    fit = fit_polylines(chains.pts, chains.offsets, chains.closed, tolerance)
    fit = _frame_as_lines(fit, chains)
    head = (
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{w}" height="{h}" '
        f'viewBox="0 0 {w} {h}">\n'
    )
    body: list[str] = []
    if outline:
        for c in range(len(chains.edges)):
            if chains.regions[c, 0] < 0:
                continue  # the frame
            ctrl, line = _chain_segments(fit, c)
            d = "".join(_segments_d(ctrl, line, False, True))
            body.append(f'<path d="{d}" fill="none" stroke="#000" stroke-width="1"/>\n')
    else:
        for region, trails in enumerate(region_cycles(chains, f.n_regions)):
            parts = []
            for trail in trails:
                for i, (c, rev) in enumerate(trail):
                    ctrl, line = _chain_segments(fit, c)
                    parts.extend(_segments_d(ctrl, line, rev, i == 0))
                parts.append("Z")
            r, g, b = (int(x) for x in colours[region])
            body.append(
                f'<path d="{"".join(parts)}" fill="#{r:02x}{g:02x}{b:02x}" fill-rule="evenodd"/>\n'
            )
    return head + "".join(body) + "</svg>\n"


def _frame_as_lines(fit: Fit, chains: VisibleChains) -> Fit:
    """Replace the fitted segments of frame chains by straight lines between their turns."""
    frame = chains.regions[:, 0] < 0
    if not frame.any():
        return fit
    ctrl_parts, line_parts, counts = [], [], []
    for c in range(len(chains.edges)):
        if frame[c]:
            p = chains.pts[chains.offsets[c] : chains.offsets[c + 1]]
            a, b = p[:-1], p[1:]
            ctrl_parts.append(np.stack([a, a, b, b], axis=1))
            line_parts.append(np.ones(a.shape[0], bool))
        else:
            lo, hi = fit.seg_offsets[c], fit.seg_offsets[c + 1]
            ctrl_parts.append(fit.ctrl[lo:hi])
            line_parts.append(fit.is_line[lo:hi])
        counts.append(ctrl_parts[-1].shape[0])
    return Fit(
        seg_offsets=np.r_[0, np.cumsum(counts)].astype(np.int64),
        ctrl=np.concatenate(ctrl_parts),
        is_line=np.concatenate(line_parts),
    )


def _chain_segments(fit: Fit, c: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = fit.seg_offsets[c], fit.seg_offsets[c + 1]
    return fit.ctrl[lo:hi], fit.is_line[lo:hi]
