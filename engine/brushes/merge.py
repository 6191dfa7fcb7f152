"""The Merge brush (seed 000, Local Editing → Merge), the dual of Paint.

Candidates are the visible edges with a point under the brush; a K = 2 K-means on their
strength keeps the low cluster, which is marked forced hidden (the local threshold raised).
Remnants the removal leaves as orphans are hidden too (Post Split And Merge Operations).
"""

from __future__ import annotations

import numpy as np

from engine.brushes.bounds import bounded_stroke
from engine.brushes.brush_stroke import parse_stroke, stroke_map
from engine.brushes.context import commit_marks, context
from engine.brushes.index import edges_in_window
from engine.brushes.kmeans import low_cluster
from engine.regions import FORCED_HIDDEN
from engine.versions import bounded_brushes


def merge_stroke(base, content, payload: dict, event_id: str = ""):
    """The ``merge.stroke`` handler: (new Content, report)."""
    stroke = parse_stroke(payload, "merge.stroke", base.shape)
    if bounded_brushes(base):
        stroke = bounded_stroke(stroke, base.shape, "merge")
    ctx = context(base, content)
    smap = stroke_map(stroke.points, base.shape, stroke.radius)
    under, _ = edges_in_window(ctx.index, smap.dist, smap.x0, smap.y0, stroke.radius)
    vis = under[ctx.editable[under] & ctx.faces.visible[under]]
    report = {"action": "merge", "behaviour": "merge", "scores": {}}
    if vis.shape[0] == 0:
        report.update(
            applied=False,
            candidates=[],
            edges_changed=[],
            reason="no visible edge under the brush (the image frame cannot be removed)",
        )
        return content, report
    cands = vis[low_cluster(ctx.graph.edge_strength[vis])]
    new, changed, _ = commit_marks(ctx, content, cands, FORCED_HIDDEN)
    strengths = ctx.graph.edge_strength[vis].astype(np.float64)
    report.update(
        applied=new is not content,
        candidates=[int(e) for e in cands],
        edges_changed=[int(e) for e in changed],
        scores={"strength_low": float(strengths.min()), "strength_high": float(strengths.max())},
    )
    return new, report
