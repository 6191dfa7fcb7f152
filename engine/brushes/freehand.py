"""Freehand (seed 000, Split → Freehand Behavior): a new edge drawn by the user.

The stroke's two ends are extended to the nearest corner of a visible edge (or the frame)
within the brush radius; otherwise the stroke is refused with the reason. In ``snap`` mode
the path between them follows image features: stroke waypoints are moved to the strongest
edge-map pixel within the brush, and consecutive waypoints are joined by OpenCV's live wire
(``cv2.segmentation.IntelligentScissorsMB``) on a crop around them. In ``manual`` mode the
stroke is used as drawn. The result is put on the pixel-corner grid (a simple 4-connected
path), its ends trimmed where they run along visible edges, and inserted into the planar map
(:func:`engine.brushes.topology.insert_path`); its edges are forced visible. A stroke that
does not cut any region in two is refused (its edges could only be orphans).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from engine.brushes import bounds
from engine.brushes.brush_stroke import BrushStroke, parse_stroke, resample
from engine.brushes.context import Context, context, remember_faces, update_faces
from engine.brushes.freehand_fix import (
    SLIVER_ROUNDS,
    inherited_geometry,
    refuse_empty,
    without_slivers,
)
from engine.brushes.topology import insert_path, remember_index
from engine.deadline import check
from engine.regions import FORCED_HIDDEN, FORCED_VISIBLE
from engine.versions import bounded_brushes


def _visible_corners(ctx: Context, at: np.ndarray, radius: float):
    """Corners (k, 2) of visible cracks within ``radius`` of ``at``, nearest first."""
    h, w = ctx.graph.shape
    r = radius
    x0, x1 = max(int(np.floor(at[0] - r)), 0), min(int(np.ceil(at[0] + r)) + 1, w + 1)
    y0, y1 = max(int(np.floor(at[1] - r)), 0), min(int(np.ceil(at[1] + r)) + 1, h + 1)
    vis = ctx.faces.visible
    hc = ctx.index.hc.window(y0, y1, x0, min(x1, w))
    vc = ctx.index.vc.window(y0, min(y1, h), x0, x1)
    ys, xs = np.nonzero((hc >= 0) & vis[np.maximum(hc, 0)])
    c_h = np.concatenate([np.stack([xs, ys], 1), np.stack([xs + 1, ys], 1)])
    ys, xs = np.nonzero((vc >= 0) & vis[np.maximum(vc, 0)])
    c_v = np.concatenate([np.stack([xs, ys], 1), np.stack([xs, ys + 1], 1)])
    corners = np.unique(np.concatenate([c_h, c_v]) + np.array([x0, y0]), axis=0)
    if corners.shape[0] == 0:
        return corners
    d2 = ((corners - at) ** 2).sum(axis=1)
    ok = d2 <= r * r
    corners, d2 = corners[ok], d2[ok]
    return corners[np.lexsort((corners[:, 0], corners[:, 1], d2))]


def anchor(ctx: Context, at: np.ndarray, radius: float) -> np.ndarray | None:
    """The nearest corner of a visible crack within ``radius`` of ``at`` (ties: lower y, then
    x), or None. Searched in growing discs: a corner found within one is the nearest of all."""
    r = min(8.0, radius)
    while True:
        c = _visible_corners(ctx, at, r)
        if c.shape[0] or r >= radius:
            return c[0].astype(np.int64) if c.shape[0] else None
        r = min(4 * r, radius)


def _snap_waypoint(edge_map: np.ndarray, p: np.ndarray, radius: float) -> np.ndarray:
    """The pixel centre of the strongest edge-map pixel within ``radius`` of ``p``."""
    h, w = edge_map.shape
    r = max(radius, 1.0)
    x0, x1 = max(int(np.floor(p[0] - r)), 0), min(int(np.ceil(p[0] + r)) + 1, w)
    y0, y1 = max(int(np.floor(p[1] - r)), 0), min(int(np.ceil(p[1] + r)) + 1, h)
    if x1 <= x0 or y1 <= y0:
        return p
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d2 = (xx + 0.5 - p[0]) ** 2 + (yy + 0.5 - p[1]) ** 2
    win = np.where(d2 <= r * r, edge_map[y0:y1, x0:x1], -1.0)
    if win.max() < 0:
        return p
    best = np.flatnonzero(win.reshape(-1) == win.max())
    k = best[np.argmin(d2.reshape(-1)[best])]
    return np.array([xx.reshape(-1)[k] + 0.5, yy.reshape(-1)[k] + 0.5])


def _live_wire(image: np.ndarray, a: np.ndarray, b: np.ndarray, margin: float) -> np.ndarray:
    """Pixel-centre polyline from ``a`` to ``b`` (area coordinates) by intelligent scissors."""
    h, w = image.shape[:2]
    pa = np.clip(np.floor(a).astype(int), 0, [w - 1, h - 1])
    pb = np.clip(np.floor(b).astype(int), 0, [w - 1, h - 1])
    m = max(int(np.ceil(margin)), 1)  # the live wire stays inside the brush
    x0, x1 = max(min(pa[0], pb[0]) - m, 0), min(max(pa[0], pb[0]) + m + 1, w)
    y0, y1 = max(min(pa[1], pb[1]) - m, 0), min(max(pa[1], pb[1]) + m + 1, h)
    crop = np.ascontiguousarray(image[y0:y1, x0:x1])
    tool = cv2.segmentation.IntelligentScissorsMB()
    tool.setEdgeFeatureCannyParameters(32, 100)
    tool.setGradientMagnitudeMaxLimit(200)
    tool.applyImage(crop)
    src = (int(pa[0] - x0), int(pa[1] - y0))
    dst = (int(pb[0] - x0), int(pb[1] - y0))
    tool.buildMap(src)
    c = tool.getContour(dst).reshape(-1, 2).astype(np.float64)
    if c.shape[0] == 0:
        return np.stack([a, b])
    if tuple(c[0].astype(int)) != src:
        c = c[::-1]
    return c + np.array([x0 + 0.5, y0 + 0.5])


def corner_path(poly: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A simple 4-connected corner path (n, 2) int32 following a float polyline (area coords).

    The polyline is sampled every 0.25 px and each sample taken to its nearest corner;
    diagonal steps get the intermediate corner on the x side; a revisited corner cuts the
    loop out, so the path never crosses itself.
    """
    h, w = shape
    dense = resample(poly, 0.25) if poly.shape[0] > 1 else poly
    c = np.floor(dense + 0.5).astype(np.int64)
    c[:, 0] = np.clip(c[:, 0], 0, w)
    c[:, 1] = np.clip(c[:, 1], 0, h)
    keep = np.r_[True, np.any(c[1:] != c[:-1], axis=1)]
    c = c[keep]
    out: list[tuple[int, int]] = []
    seen: dict[tuple[int, int], int] = {}

    def visit(p: tuple[int, int]) -> None:
        at = seen.get(p)
        if at is not None:
            for q in out[at + 1 :]:
                del seen[q]
            del out[at + 1 :]
            return
        seen[p] = len(out)
        out.append(p)

    prev = None
    for i, (x, y) in enumerate(c.tolist()):
        if i % 65536 == 0:
            check("freehand path")
        if prev is not None:
            px, py = prev
            while abs(x - px) + abs(y - py) > 1:
                if x != px:
                    px += 1 if x > px else -1
                else:
                    py += 1 if y > py else -1
                visit((px, py))
        visit((x, y))
        prev = (x, y)
    return np.array(out, dtype=np.int32).reshape(-1, 2)


def _crack_visible(ctx: Context, a, b) -> bool:
    h, w = ctx.graph.shape
    if a[0] == b[0]:
        e = ctx.index.vc.at(min(a[1], b[1]), a[0])
    else:
        e = ctx.index.hc.at(a[1], min(a[0], b[0]))
    return bool(e >= 0 and ctx.faces.visible[e])


def trim_visible_ends(ctx: Context, path: np.ndarray) -> np.ndarray:
    """Drop leading and trailing cracks that already lie on visible edges."""
    i, j = 0, path.shape[0] - 1
    while i < j and _crack_visible(ctx, path[i], path[i + 1]):
        i += 1
    while j > i and _crack_visible(ctx, path[j - 1], path[j]):
        j -= 1
    return path[i : j + 1]


def _refuse(reason: str, why: str | None = None):
    rep = {
        "action": "freehand",
        "behaviour": "freehand",
        "applied": False,
        "edges_changed": [],
        "reason": reason,
    }
    if why:
        rep["because"] = why
    return rep


def _snapped(base, stroke: BrushStroke, a, b, inner, bounded: bool):
    """The snapped polyline from anchor ``a`` to ``b`` and the mode it was made in: the live
    wire between waypoints; under the bounded rules its crops stay within
    ``bounds.LIVE_WIRE_MARGIN`` of the stroke, and a stroke whose crops would exceed
    ``bounds.LIVE_WIRE_PIXELS`` is used as drawn ("manual")."""
    spacing = float(np.clip(3 * stroke.radius, 12.0, 48.0))
    reach = stroke.radius
    if bounded:
        reach = min(stroke.radius, bounds.LIVE_WIRE_MARGIN)
        length = bounds.arc_length(stroke.points)
        spacing = max(spacing, length / bounds.LIVE_WIRE_SEGMENTS)
    way = resample(stroke.points, spacing)[1:-1] if stroke.points.shape[0] > 1 else inner
    if bounded:
        nodes = [a.astype(float), *way, b.astype(float)]
        if bounds.live_wire_area(nodes, reach, base.shape) > bounds.LIVE_WIRE_PIXELS:
            return np.concatenate([a[None].astype(float), inner, b[None].astype(float)]), "manual"
    snapped = []
    for i, p in enumerate(way):
        if i % 64 == 0:
            check("freehand waypoints")
        snapped.append(_snap_waypoint(base.strength, p, reach))
    way = snapped
    nodes = [a.astype(float)] + way + [b.astype(float)]
    parts = []
    for p, q in zip(nodes[:-1], nodes[1:], strict=True):
        check("freehand live wire")
        seg = _live_wire(base.image, p, q, reach)
        seg[0], seg[-1] = p, q
        parts.append(seg if not parts else seg[1:])
    return np.concatenate(parts), "snap"


def freehand_from_stroke(base, content, stroke: BrushStroke, mode: str, why: str | None = None):
    """Insert a stroke as a new edge; returns (new Content, report)."""
    bounded = bounded_brushes(base)
    requested = mode
    if bounded:
        stroke = bounds.bounded_stroke(stroke, base.shape, "freehand")
    ctx = context(base, content)
    a = anchor(ctx, stroke.points[0], stroke.radius)
    if a is None:
        return content, _refuse(
            f"the stroke starts farther than its brush radius ({stroke.radius:g} px) from any "
            "visible edge; start it on the outline of the region to split",
            why,
        )
    b = anchor(ctx, stroke.points[-1], stroke.radius)
    if b is None:
        return content, _refuse(
            f"the stroke ends farther than its brush radius ({stroke.radius:g} px) from any "
            "visible edge; end it on the outline of the region to split",
            why,
        )
    if np.array_equal(a, b):
        return content, _refuse(
            "the stroke starts and ends at the same point of the outline; draw it across the "
            "region to split",
            why,
        )
    inner = stroke.points[1:-1]
    if mode == "manual":
        poly = np.concatenate([a[None].astype(float), inner, b[None].astype(float)])
    else:
        poly, mode = _snapped(base, stroke, a, b, inner, bounded)
    path = trim_visible_ends(ctx, corner_path(poly, base.shape))
    if path.shape[0] < 2:
        return content, _refuse("the stroke runs only along edges that are already visible", why)
    check("freehand insertion")
    topo, ins = insert_path(base, ctx.topo, path, base.strength)
    n_new = topo.graph.n_edges
    forced = np.zeros(n_new, dtype=np.int8)
    forced[: content.forced.shape[0]] = content.forced
    if ins.parent.shape[0]:
        inherit = ins.parent >= 0
        ids = ins.appended + np.arange(ins.parent.shape[0])
        forced[ids[inherit]] = content.forced[ins.parent[inherit]]
    forced[ins.retired] = FORCED_HIDDEN
    forced[ins.on_path] = FORCED_VISIBLE
    old_g = ctx.graph
    on_old = ins.on_path[ins.on_path < old_g.n_edges]
    touched = np.concatenate(
        [
            ins.crossed,
            old_g.edge_regions[ins.retired].reshape(-1),
            old_g.edge_regions[on_old].reshape(-1),
            topo.graph.edge_regions[ins.on_path].reshape(-1),
        ]
    )
    f_new = update_faces(ctx.faces, topo.graph, topo.n_leaves, forced, content.lam, touched)
    if bounded:
        thin = 0
        for _ in range(SLIVER_ROUNDS):  # a sliver folded into a small neighbour may be one
            forced, f_new, k, touched = without_slivers(
                ctx, topo, ins, forced, content.lam, f_new, touched
            )
            thin += k
            if k == 0:
                break
        empty = refuse_empty(ctx, topo, ins, f_new, thin)
        if empty:
            return content, _refuse(empty, why)
    if f_new.n_regions <= ctx.faces.n_regions:
        return content, _refuse(
            "the stroke does not cut a region in two: run it across a region from one visible "
            "edge to another",
            why,
        )
    geometry = {k: v for k, v in content.geometry.items() if not topo.retired[k]}
    for k in ins.flipped.tolist():
        if k in geometry:
            geometry[k] = geometry[k][::-1].copy()
    for k in ins.restarted.tolist():
        geometry.pop(k, None)
    if bounded:
        geometry.update(inherited_geometry(ctx.graph, topo.graph, ins, content.geometry))
    remember_index(base, topo, ins)
    new = replace(
        content,
        forced=forced,
        geometry=geometry,
        topology=topo if topo.recipe else None,
    )
    remember_faces(base, new, f_new)
    changed = np.flatnonzero(forced[: content.forced.shape[0]] != content.forced)
    report = {
        "action": "freehand",
        "behaviour": "freehand",
        "mode": mode,
        "applied": True,
        "path": path.tolist(),
        "edges_changed": sorted(set(changed.tolist()) | set(range(content.forced.shape[0], n_new))),
        "edges_added": list(range(content.forced.shape[0], n_new)),
        # clients cached the Base's geometry; these are the edges they have not seen
        "edges_added_points": {
            str(k): topo.graph.edge_points(k).reshape(-1).tolist()
            for k in range(content.forced.shape[0], n_new)
        },
        "edges_retired": ins.retired.tolist(),
        "regions_before": ctx.faces.n_regions,
        "regions_after": f_new.n_regions,
    }
    if why:
        report["because"] = why
    if requested == "snap" and mode == "manual":
        report["note"] = "the stroke is too long to snap to the image; it was used as drawn"
    return new, report


def freehand_stroke(base, content, payload: dict, event_id: str = ""):
    """The ``freehand.stroke`` handler."""
    stroke = parse_stroke(payload, "freehand.stroke", base.shape)
    if "mode" not in payload:
        from engine.errors import InputError

        raise InputError("freehand.stroke: 'mode' is required ('snap' or 'manual')")
    return freehand_from_stroke(base, content, stroke, stroke.mode)
