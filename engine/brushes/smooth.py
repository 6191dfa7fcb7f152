"""The Smooth brush (seed 000, Smoothing): an online path match, eqs. 5–7, B-spline resampling.

For each new stroke point s_H: η(H) is the closest point of a visible edge (within the brush),
q(H) the junction closest to η(H) along its edge; the shortest path of visible edges from
q(H−1) to q(H) (weights of eq. 1 on the stroke so far) is appended to the matched path. A point
is ignored when η(H) = η(H−1) or q(H) is farther than ``max_junction_distance`` from η(H).

The path's points, every K-th with K = min(10, N/3) (N kept stroke points), are the d_i; each
is paired with its nearest point s_i of the kept stroke. Minimising E_guide + θ·E_var (eqs. 5–7;
eq. 6 pulls l_i towards s_i, as the text and Fig. 5 describe) with the junctions held fixed is a
tridiagonal linear system, solved directly. Each edge of the path is then replaced by an
interpolating B-spline through anchors spaced one brush radius apart along the optimised
points (a larger brush gives a smoother curve), sampled about once per pixel. The result is a
geometry override: topology, and the original pixel chain that every other brush uses, stay.
Smoothing an edge again starts from that original chain.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.linalg import solve_banded
from scipy.spatial import cKDTree

from engine.brushes import bounds
from engine.brushes.brush_stroke import parse_stroke, resample, stroke_map
from engine.brushes.context import context
from engine.brushes.index import edge_cracks, edges_in_window
from engine.brushes.paths import cheapest_path
from engine.brushes.split import edge_point_slices
from engine.deadline import check
from engine.versions import bounded_brushes


@dataclass(frozen=True)
class SmoothParams:
    sigma: float = 5.0  # eq. 1
    theta: float = 1.0  # eq. 5, weight of E_var
    max_junction_distance: float = 40.0  # "q too far from η": the seed's r
    reach: float = 40.0  # how far from the stroke a connecting path may run


DEFAULT = SmoothParams()


class SmoothSession:
    """The online matcher of one stroke; :meth:`add` per point, :meth:`geometry` any time."""

    def __init__(
        self,
        base,
        content,
        radius: float,
        params: SmoothParams = DEFAULT,
        whole_stroke: np.ndarray | None = None,
    ):
        self.ctx = context(base, content)
        self.radius = float(radius)
        self.p = params
        self.shape = base.shape
        g = self.ctx.graph
        self.usable = self.ctx.faces.visible & self.ctx.editable
        self.lengths = np.diff(g.offsets)
        self.kept: list[np.ndarray] = []
        self.path: list[tuple[int, int, int]] = []  # (edge, from node, to node)
        self.loop: int | None = None
        self.eta_prev: tuple[int, int] | None = None
        self.q_prev: int | None = None
        self.ignored = {"no_edge": 0, "same_point": 0, "junction_far": 0, "no_path": 0}
        # Bounded rules (engine version 9) with the whole stroke known: eq. 1's distance term
        # is M of the whole stroke, one distance transform, and paths run at most
        # bounds.SMOOTH_REACH px from it; otherwise M of the stroke so far, per connection.
        self.whole_map = None
        self.reach = max(float(radius), params.reach)
        if whole_stroke is not None and bounded_brushes(base):
            self.reach = min(self.reach, bounds.SMOOTH_REACH)
            self.whole_map = stroke_map(np.asarray(whole_stroke, float), base.shape, self.reach)
            self._edges = _WindowedEdges(self.ctx, self.usable, self.shape, scan=True)
            self._edges.preload(np.asarray(whole_stroke, float), self.radius)
            self._mean_m = np.full(g.n_edges, np.inf)
            self._mean_m_known = np.zeros(g.n_edges, dtype=bool)
        else:
            self._edges = _WindowedEdges(self.ctx, self.usable, self.shape)

    def _whole_mean_m(self, ids: np.ndarray) -> np.ndarray:
        """Mean M of the whole stroke along each of the usable edges ``ids`` (eq. 1's distance
        term). Computed on first use per edge and kept: only the edges near the stroke's
        junctions are ever asked for, and each edge's mean is the same whatever else is asked
        with it (bincount sums an edge's points in their order)."""
        todo = ids[~self._mean_m_known[ids]]
        if todo.shape[0]:
            pts, which = edge_point_slices(self.ctx.graph, todo)
            m = np.bincount(which, weights=self.whole_map.at(pts), minlength=todo.shape[0])
            self._mean_m[todo] = m / np.bincount(which, minlength=todo.shape[0])
            self._mean_m_known[todo] = True
        return self._mean_m[ids]

    # -- matching
    def _nearest(self, s: np.ndarray):
        """η: the closest point of a usable edge within the brush radius of ``s`` (edge, its
        index along the edge, the point), or None."""
        h, w = self.shape
        r = self.radius
        x0, x1 = max(int(np.floor(s[0] - r)), 0), min(int(np.ceil(s[0] + r)) + 1, w + 1)
        y0, y1 = max(int(np.floor(s[1] - r)), 0), min(int(np.ceil(s[1] + r)) + 1, h + 1)
        return self._edges.nearest_point(s, r, (x0, x1, y0, y1))

    def add(self, s) -> None:
        s = np.asarray(s, dtype=np.float64)
        hit = self._nearest(s)
        if hit is None:
            self.ignored["no_edge"] += 1
            return
        e, i, xy = hit
        if self.eta_prev == (e, i):
            self.ignored["same_point"] += 1
            return
        g = self.ctx.graph
        n0, n1 = g.edge_nodes[e]
        if n0 < 0:  # a closed loop: it is the whole path
            if self.loop is None and not self.path:
                self.loop = e
            if self.loop == e:
                self.kept.append(s)
                self.eta_prev = (e, i)
            else:
                self.ignored["no_path"] += 1
            return
        last = self.lengths[e] - 1
        q = int(n0) if i <= last - i else int(n1)
        if np.hypot(*(g.node_xy[q] - xy)) > self.p.max_junction_distance:
            self.ignored["junction_far"] += 1
            return
        if self.loop is not None:
            self.ignored["no_path"] += 1
            return
        if self.q_prev is not None and q != self.q_prev:
            seg = self._connect(self.q_prev, q, s)
            if seg is None:
                self.ignored["no_path"] += 1
                return
            for step in seg:
                if self.path and self.path[-1][0] == step[0] and self.path[-1][1] == step[2]:
                    self.path.pop()  # the stroke went back over its last edge
                else:
                    self.path.append(step)
        self.q_prev = q
        self.eta_prev = (e, i)
        self.kept.append(s)

    def _connect(self, qa: int, qb: int, s: np.ndarray):
        g = self.ctx.graph
        h, w = self.shape
        ends = np.stack([g.node_xy[qa], g.node_xy[qb]]).astype(np.float64)
        r = self.reach
        x0 = max(int(np.floor(ends[:, 0].min() - r)), 0)
        x1 = min(int(np.ceil(ends[:, 0].max() + r)) + 1, w + 1)
        y0 = max(int(np.floor(ends[:, 1].min() - r)), 0)
        y1 = min(int(np.ceil(ends[:, 1].max() + r)) + 1, h + 1)
        ids = self._edges.within(x0, x1, y0, y1)
        if ids.shape[0] == 0:
            return None
        # eq. 1's distance term: M of the stroke so far, from a distance transform around it
        if self.whole_map is not None:
            mean_m = self._whole_mean_m(ids)
        else:
            smap = stroke_map(np.array(self.kept + [s]), self.shape, r)
            pts, which = edge_point_slices(g, ids)
            mean_m = np.bincount(which, weights=smap.at(pts)) / np.bincount(which)
        wts = (
            1.0 - np.minimum(g.edge_strength[ids].astype(np.float64), 1.0)
        ) + self.p.sigma * mean_m
        return cheapest_path(g.edge_nodes, ids, wts, qa, qb)

    # -- optimisation
    def matched_edges(self) -> list[int]:
        if self.loop is not None:
            return [self.loop]
        return [e for e, _, _ in self.path]

    def geometry(self) -> dict[int, np.ndarray]:
        """Smoothed polylines of the matched edges, each in its stored direction."""
        g = self.ctx.graph
        if self.loop is not None:
            steps = [(self.loop, False)]
        else:
            steps = [(e, int(g.edge_nodes[e, 0]) != a) for e, a, _ in self.path]
        if not steps or not self.kept:
            return {}
        n_kept = len(self.kept)
        k = max(1, min(10, n_kept // 3))
        pieces, fixed = [], []
        for e, rev in steps:
            p = g.points[g.offsets[e] : g.offsets[e + 1]].astype(np.float64)
            if rev:
                p = p[::-1]
            sel = np.unique(np.r_[np.arange(0, p.shape[0], k), p.shape[0] - 1])
            pieces.append(p[sel])
        d_list, bounds = [], [0]
        for i, p in enumerate(pieces):
            d_list.append(p if i == 0 else p[1:])
            bounds.append(bounds[-1] + d_list[-1].shape[0])
        d = np.concatenate(d_list)
        fixed = np.zeros(d.shape[0], dtype=bool)
        fixed[0] = fixed[-1] = True
        fixed[np.array(bounds[1:-1], dtype=np.int64) - 1] = True
        stroke = resample(np.array(self.kept), 1.0)
        _, nn = cKDTree(stroke).query(d)
        l_pts = _solve(d, stroke[nn], fixed, self.p.theta)
        out = {}
        start = 0
        for (e, rev), p in zip(steps, pieces, strict=True):
            seg = l_pts[start : start + p.shape[0]]
            start += p.shape[0] - 1
            curve = _bspline(seg, self.radius)
            out[e] = curve[::-1].copy() if rev else curve
        return out


class _WindowedEdges:
    """The usable edges with a crack inside a corner window, for the many small windows of one
    stroke: the cracks of every usable edge around the stroke are listed once (with a margin,
    re-listed when a window leaves that region), so each window is a comparison over that
    list, not a fresh raster scan. Returns what ``edges_in_window`` with a zero distance
    window returns, filtered to ``usable``."""

    MARGIN = 48

    def __init__(self, ctx, usable: np.ndarray, shape: tuple[int, int], scan: bool = False):
        # scan: windows are read from the crack rasters (cost: the window), the point list
        # serves only nearest-point queries; for a whole stroke preloaded at once
        self.ctx, self.usable, self.shape, self.scan = ctx, usable, shape, scan
        self.box: tuple[int, int, int, int] | None = None

    def preload(self, points: np.ndarray, radius: float) -> None:
        """List the usable edges within ``radius`` of any of ``points`` (n, 2) at once."""
        h, w = self.shape
        x0 = max(int(np.floor(points[:, 0].min() - radius)), 0)
        x1 = min(int(np.ceil(points[:, 0].max() + radius)) + 1, w + 1)
        y0 = max(int(np.floor(points[:, 1].min() - radius)), 0)
        y1 = min(int(np.ceil(points[:, 1].max() + radius)) + 1, h + 1)
        self._load(x0, x1, y0, y1)

    def _load(self, x0: int, x1: int, y0: int, y1: int) -> None:
        h, w = self.shape
        m = self.MARGIN
        x0, x1 = max(x0 - m, 0), min(x1 + m, w + 1)
        y0, y1 = max(y0 - m, 0), min(y1 + m, h + 1)
        zero = np.zeros((y1 - y0, x1 - x0), np.float32)
        ids, _ = edges_in_window(self.ctx.index, zero, x0, y0, 0.0)
        ids = ids[self.usable[ids]]
        g = self.ctx.graph
        pts, which = edge_point_slices(g, ids)
        offsets = np.r_[0, np.cumsum(np.bincount(which, minlength=ids.shape[0]))]
        local, cx, cy, vertical = edge_cracks(pts, offsets)
        self.ids, self.box = ids, (x0, x1, y0, y1)
        self.pts, self.which, self.starts = pts, which, offsets[:-1]
        self._tree = None
        # a crack lies in a window when both of its corners do: keep its far corner
        self.crack_edge = local
        self.cx0, self.cy0 = cx, cy
        self.cx1, self.cy1 = cx + ~vertical, cy + vertical

    def _cover(self, x0: int, x1: int, y0: int, y1: int) -> None:
        b = self.box
        if b is None or x0 < b[0] or x1 > b[1] or y0 < b[2] or y1 > b[3]:
            self._load(x0, x1, y0, y1)

    def nearest_point(self, s: np.ndarray, r: float, window: tuple[int, int, int, int]):
        """The point of a usable edge closest to ``s`` if within ``r`` (``window``: the corner
        window ``s`` ± r): (edge id, index along the edge, (2,) point), or None."""
        self._cover(*window)
        if self.pts.shape[0] == 0:
            return None
        if self._tree is None:
            self._tree = cKDTree(self.pts)
        d, k = self._tree.query(s, distance_upper_bound=r + 1e-9)
        if not np.isfinite(d) or d > r:
            return None
        j = int(self.which[k])
        return int(self.ids[j]), int(k - self.starts[j]), self.pts[k]

    def within(self, x0: int, x1: int, y0: int, y1: int) -> np.ndarray:
        """Sorted ids of usable edges with a crack whose corners lie in columns x0..x1-1 and
        rows y0..y1-1 (the corner window ``edges_in_window`` scans)."""
        if self.scan:
            idx = self.ctx.index
            hit = np.zeros(self.usable.shape[0], dtype=bool)
            for win in (idx.hc.window(y0, y1, x0, x1 - 1), idx.vc.window(y0, y1 - 1, x0, x1)):
                hit[win[win >= 0]] = True
            return np.flatnonzero(hit & self.usable)
        self._cover(x0, x1, y0, y1)
        inside = (self.cx0 >= x0) & (self.cy0 >= y0) & (self.cx1 < x1) & (self.cy1 < y1)
        hit = np.zeros(self.ids.shape[0], dtype=bool)
        hit[self.crack_edge[inside]] = True
        return self.ids[hit]


def _solve(d: np.ndarray, s: np.ndarray, fixed: np.ndarray, theta: float) -> np.ndarray:
    """argmin Σ‖l_i − s_i‖² + θ Σ‖(l_i − l_{i−1}) − (d_i − d_{i−1})‖², l = d where fixed."""
    n = d.shape[0]
    if n <= 2:
        return d.copy()
    main = np.ones(n) + theta * np.r_[1.0, np.full(n - 2, 2.0), 1.0]
    off = np.full(n - 1, -theta)
    out = np.empty_like(d)
    for c in range(2):
        lap_d = np.zeros(n)
        diff = np.diff(d[:, c])
        lap_d[:-1] -= diff
        lap_d[1:] += diff
        rhs = s[:, c] + theta * lap_d
        ab = np.zeros((3, n))
        ab[0, 1:] = off  # ab[0, j] = A[j-1, j]
        ab[1] = main
        ab[2, :-1] = off  # ab[2, j] = A[j+1, j]
        fi = np.flatnonzero(fixed)
        # known values of fixed points move to the free neighbours' right-hand sides
        left = fi[(fi > 0)]
        left = left[~fixed[left - 1]]
        rhs[left - 1] += theta * d[left, c]
        right = fi[fi < n - 1]
        right = right[~fixed[right + 1]]
        rhs[right + 1] += theta * d[right, c]
        ab[0, fi] = 0.0
        ab[2, fi] = 0.0
        ab[0, fi[fi + 1 < n] + 1] = 0.0
        ab[2, fi[fi > 0] - 1] = 0.0
        ab[1, fi] = 1.0
        rhs[fi] = d[fi, c]
        out[:, c] = solve_banded((1, 1), ab, rhs)
    out[fixed] = d[fixed]
    return out


def _bspline(pts: np.ndarray, spacing: float) -> np.ndarray:
    """Interpolating B-spline through anchors ``spacing`` apart, sampled about once per px."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    arc = np.r_[0.0, np.cumsum(seg)]
    total = float(arc[-1])
    if total == 0:
        return pts[[0, -1]].copy()
    marks = np.arange(0.0, total, max(spacing, 1.0))
    take = np.unique(np.r_[np.searchsorted(arc, marks), pts.shape[0] - 1])
    anchors = pts[take]
    t = arc[take] / total
    keep = np.r_[True, np.diff(t) > 1e-9]
    anchors, t = anchors[keep], t[keep]
    if anchors.shape[0] < 2:
        return pts[[0, -1]].copy()
    k = min(3, anchors.shape[0] - 1)
    spline = make_interp_spline(t, anchors, k=k)
    n = max(int(np.ceil(total)), 2) + 1
    out = spline(np.linspace(0.0, 1.0, n))
    out[0], out[-1] = pts[0], pts[-1]
    return out


def smooth_stroke(base, content, payload: dict, event_id: str = "", params: SmoothParams = DEFAULT):
    """The ``smooth.stroke`` handler: the online match over the stroke's points, then smooth."""
    stroke = parse_stroke(payload, "smooth.stroke", base.shape)
    whole = None
    if bounded_brushes(base):
        stroke = bounds.bounded_stroke(stroke, base.shape, "smooth")
        whole = stroke.points
    session = SmoothSession(base, content, stroke.radius, params, whole_stroke=whole)
    for i, pt in enumerate(stroke.points):
        if i % 16 == 0:
            check("smooth matching")
        session.add(pt)
    geom = session.geometry()
    report = {
        "action": "smooth",
        "behaviour": "smooth",
        "scores": {},
        "kept_points": len(session.kept),
        "ignored_points": dict(session.ignored),
        "K": max(1, min(10, len(session.kept) // 3)),
    }
    if not geom:
        if session.ignored["no_edge"] == stroke.points.shape[0]:
            why = "no visible edge lies under the brush"
        elif session.q_prev is None:
            why = (
                "every brushed point is farther than "
                f"{params.max_junction_distance:g} px from a junction along its edge"
            )
        else:
            why = (
                "the stroke stayed near a single junction: Smooth works on whole edges between "
                "junctions, so brush along an edge past the junction at its other end"
            )
        report.update(applied=False, edges_changed=[], reason=why)
        return content, report
    geometry = dict(content.geometry)
    geometry.update(geom)
    report.update(applied=True, edges_changed=sorted(geom))
    return replace(content, geometry=geometry), report
