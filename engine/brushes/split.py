"""The Split brush (seed 000, Local Editing → Split): Paint or Cut, else Freehand.

- Paint candidates E^p: hidden edges with a point under the brush, high cluster of a K = 2
  K-means on strength.
- Cut candidates E^t: the shortest path between T-junctions within ``r`` of the stroke's first
  and last points that minimises eq. 2, over hidden edges weighted by eq. 1 (visible edges
  have infinite weight).
- The behaviour with the larger score (eqs. 3–4) is applied by marking its candidates forced
  visible; when both scores are below ``min_score`` (or shift is held) the stroke is a
  Freehand stroke.

From engine version 11 (``ALONG_STROKE``) an edge is a Paint candidate only if all of it lies
within the brush radius plus ``paint_slack`` of the stroke, or past one of its ends on its line
(an outline the stroke covered part of): an edge that merely crosses the brush would otherwise
be shown over its whole length, up to tens of pixels away from where the user drew. And when
the better behaviour closes no region, the other is tried, then a Freehand edge along the
stroke, so that Add edges adds the outline where it was drawn or says why not.

Eq. 1 as printed, w = −(s + σ ΣM), is negative and grows with the distance to the stroke, so no
shortest path could minimise it; we use the cost it describes — low for strong edges close to
the stroke — as ``w = (1 − s) + σ · mean_t M(t)``: the strength term is shifted to stay ≥ 0 and
the stroke-map sum is taken per point, so that with β = 0.02 the score of eq. 4 stays in a
usable range at pixel scale (a sum over a 100-point edge 1 px off would give exp(−10)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from engine.brushes.bounds import bounded_stroke
from engine.brushes.brush_stroke import BrushStroke, parse_stroke, resample, stroke_map
from engine.brushes.context import Context, commit_marks, context
from engine.brushes.index import edges_in_window
from engine.brushes.kmeans import two_means
from engine.brushes.paths import edge_graph, shortest_from, walk
from engine.regions import FORCED_VISIBLE
from engine.versions import bounded_brushes, version_number

#: The first engine version whose Paint keeps to the stroke and falls back as described above.
ALONG_STROKE = 11


@dataclass(frozen=True)
class SplitParams:
    sigma: float = 5.0  # eq. 1
    r: float = 40.0  # T-junction search radius around the stroke's ends
    gamma: float = 1.0  # eq. 2
    alpha: float = 1.0  # eq. 3
    beta: float = 0.02  # eq. 4
    min_score: float = 0.5  # below this for both behaviours: Freehand
    max_terminals: int = 12  # nearest T-junctions considered at each end
    paint_slack: float = 3.0  # px beyond the brush radius a painted edge may reach


DEFAULT = SplitParams()


def edge_point_slices(graph, edges: np.ndarray):
    """Concatenated points of ``edges`` and the edge index of each point."""
    starts = graph.offsets[edges]
    lengths = graph.offsets[edges + 1] - starts
    idx = np.repeat(starts - np.r_[0, np.cumsum(lengths)[:-1]], lengths) + np.arange(lengths.sum())
    return graph.points[idx], np.repeat(np.arange(edges.shape[0]), lengths)


def _beyond_ends(stroke: BrushStroke, pts: np.ndarray, reach: float) -> np.ndarray:
    """Whether each point (n, 2) lies past an end of the stroke on its line, within ``reach``
    of that line: an outline the stroke covered part of, continuing where it points."""
    out = np.zeros(pts.shape[0], dtype=bool)
    path = resample(stroke.points, 1.0)
    if path.shape[0] < 2:
        return out
    back = min(path.shape[0] - 1, max(2, int(round(2 * stroke.radius))))
    for end, inner in ((path[0], path[back]), (path[-1], path[-1 - back])):
        t = end - inner
        t = t / max(float(np.hypot(*t)), 1e-9)
        v = pts - end
        ahead = v @ t
        side = np.abs(v[:, 0] * t[1] - v[:, 1] * t[0])
        out |= (ahead > 0) & (side <= reach)
    return out


def along_stroke(ctx: Context, smap, stroke: BrushStroke, edges: np.ndarray, reach: float):
    """The ``edges`` every point of which lies within ``reach`` px of the stroke or past one
    of its ends on its line (within ``reach`` of that line)."""
    if edges.shape[0] == 0:
        return edges
    pts, which = edge_point_slices(ctx.graph, edges)
    off = (smap.at(pts) > reach) & ~_beyond_ends(stroke, pts.astype(np.float64), reach)
    return edges[np.bincount(which, weights=off, minlength=edges.shape[0]) == 0]


def keeps_to_stroke(base) -> bool:
    """Whether ``base`` takes the version-11 Split rules (see the module docstring)."""
    return version_number(getattr(base, "engine_version", ALONG_STROKE)) >= ALONG_STROKE


def paint_candidates(ctx: Context, hidden_under: np.ndarray) -> np.ndarray:
    g = ctx.graph
    if hidden_under.shape[0] == 0:
        return hidden_under
    return hidden_under[two_means(g.edge_strength[hidden_under])]


def paint_score(ctx: Context, smap, stroke: BrushStroke, ep: np.ndarray, alpha: float):
    """Eq. 3 and its O_BE (edge pixels inside the brush) and O_EB (stroke in edge disks)."""
    if ep.shape[0] == 0:
        return 0.0, 0.0, 0.0
    pts, _ = edge_point_slices(ctx.graph, ep)
    d = smap.at(pts)
    o_be = float(np.mean(d <= stroke.radius))
    samples = resample(stroke.points, 1.0)
    near, _ = cKDTree(pts).query(samples, distance_upper_bound=stroke.radius)
    o_eb = float(np.mean(np.isfinite(near)))
    f = 0.0 if o_be + o_eb == 0 else 2 * o_be * o_eb / (o_be + o_eb)
    return float(np.exp(-alpha * (1.0 - f))), o_be, o_eb


def _terminals(ctx: Context, at: np.ndarray, r: float, allowed: np.ndarray, k: int):
    """Nodes within r of ``at`` that lie on a visible edge and on a traversable edge."""
    h, w = ctx.graph.shape
    x0, x1 = max(int(np.floor(at[0] - r)), 0), min(int(np.ceil(at[0] + r)) + 1, w + 1)
    y0, y1 = max(int(np.floor(at[1] - r)), 0), min(int(np.ceil(at[1] + r)) + 1, h + 1)
    win = ctx.index.node_at.window(y0, y1, x0, x1)
    ys, xs = np.nonzero(win >= 0)
    ids = win[ys, xs].astype(np.int64)
    d2 = (xs + x0 - at[0]) ** 2 + (ys + y0 - at[1]) ** 2
    ok = (d2 <= r * r) & allowed[ids]
    ids, d2 = ids[ok], d2[ok]
    order = np.lexsort((ids, d2))[:k]
    return ids[order], d2[order]


def cut_candidates(
    ctx: Context, smap, stroke: BrushStroke, hidden_near: np.ndarray, p: SplitParams
):
    """E^t, d_MIN and the chosen terminals, or None when no path joins the two ends."""
    g = ctx.graph
    if hidden_near.shape[0] == 0 or stroke.points.shape[0] < 2:
        return None
    pts, which = edge_point_slices(g, hidden_near)
    m = smap.at(pts)
    mean_m = np.bincount(which, weights=m) / np.bincount(which)
    weights = (1.0 - g.edge_strength[hidden_near].astype(np.float64)) + p.sigma * mean_m
    eg = edge_graph(g.edge_nodes, hidden_near, weights)
    if eg.nodes.shape[0] < 2:
        return None
    on_visible = np.zeros(g.n_nodes, dtype=bool)
    vis = np.flatnonzero(ctx.faces.visible)
    vn = g.edge_nodes[vis].reshape(-1)
    on_visible[vn[vn >= 0]] = True
    on_graph = np.zeros(g.n_nodes, dtype=bool)
    on_graph[eg.nodes] = True
    allowed = on_visible & on_graph
    t1, d1 = _terminals(ctx, stroke.points[0], p.r, allowed, p.max_terminals)
    tn, dn = _terminals(ctx, stroke.points[-1], p.r, allowed, p.max_terminals)
    if t1.shape[0] == 0 or tn.shape[0] == 0:
        return None
    c1, cn = eg.compact(t1), eg.compact(tn)
    dist, pred = shortest_from(eg, c1)
    cost = p.gamma * (d1[:, None] + dn[None, :]) + dist[:, cn]
    cost[c1[:, None] == cn[None, :]] = np.inf  # an empty path cuts nothing
    if not np.isfinite(cost).any():
        return None
    i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
    path = walk(eg, pred[i], int(c1[i]), int(cn[j]))
    edges = np.array(sorted({e for e, _, _ in path}), dtype=np.int64)
    return {
        "edges": edges,
        "d_min": float(cost[i, j]),
        "start_node": int(t1[i]),
        "end_node": int(tn[j]),
    }


def split_stroke(base, content, payload: dict, event_id: str = "", params: SplitParams = DEFAULT):
    """The ``split.stroke`` handler: (new Content, report)."""
    from engine.brushes.freehand import freehand_from_stroke

    stroke = parse_stroke(payload, "split.stroke", base.shape)
    if bounded_brushes(base):
        stroke = bounded_stroke(stroke, base.shape, "split")
    if stroke.shift:
        return freehand_from_stroke(base, content, stroke, "snap", why="shift held")
    along = keeps_to_stroke(base)
    ctx = context(base, content)
    reach = max(stroke.radius, params.r)
    smap = stroke_map(stroke.points, base.shape, reach)
    near, dmin = edges_in_window(ctx.index, smap.dist, smap.x0, smap.y0, reach)
    hidden = ctx.editable[near] & ~ctx.faces.visible[near]
    hidden_near = near[hidden]
    hidden_under = hidden_near[dmin[hidden] <= stroke.radius]
    if along:
        hidden_under = along_stroke(
            ctx, smap, stroke, hidden_under, stroke.radius + params.paint_slack
        )
    ep = paint_candidates(ctx, hidden_under)
    s_paint, o_be, o_eb = paint_score(ctx, smap, stroke, ep, params.alpha)
    cut = cut_candidates(ctx, smap, stroke, hidden_near, params)
    s_cut = float(np.exp(-params.beta * cut["d_min"])) if cut else 0.0
    scores = {"paint": s_paint, "cut": s_cut, "o_be": o_be, "o_eb": o_eb}
    if cut:
        scores["d_min"] = cut["d_min"]
    if max(s_paint, s_cut) < params.min_score:
        why = (
            "no faint outline lies under the stroke"
            if hidden_under.shape[0] == 0 and cut is None
            else "no faint outline follows the stroke closely enough"
        )
        new, rep = freehand_from_stroke(base, content, stroke, "snap", why=why)
        rep["scores"] = scores
        return new, rep
    order = ["cut", "paint"] if s_cut > s_paint else ["paint", "cut"]
    if along:
        tries = [b for b in order if scores[b] >= params.min_score]
    else:
        tries = order[:1]
    for behaviour in tries:
        cands = cut["edges"] if behaviour == "cut" else ep
        new, changed, _ = commit_marks(ctx, content, cands, FORCED_VISIBLE)
        report = {
            "action": "split",
            "behaviour": behaviour,
            "scores": scores,
            "candidates": [int(e) for e in cands],
            "edges_changed": [int(e) for e in changed],
            "applied": new is not content,
        }
        if new is not content:
            return new, report
    closes = "the outlines under the stroke would not close a region off"
    if not along:
        report["reason"] = f"{closes}: run the stroke from one outline to another"
        return content, report
    new, rep = freehand_from_stroke(base, content, stroke, "snap", why=closes)
    rep["scores"] = scores
    return new, rep
