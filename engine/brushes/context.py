"""What every brush needs about a Content: its map, faces and index; and the post-edit cleanup.

Post Split and Merge (seed 000): edges a brush changes are *marked* (forced visible or hidden),
so a later change of λ does not overwrite them; and orphan edges are hidden by adjusting their
local mark. Visibility in :mod:`engine.regions` already never draws an orphan; here an edge the
action itself turned into an orphan (a remnant after Merge) gets an explicit hidden mark, and
a Split candidate that would only dangle keeps its previous mark.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from engine.brushes.index import CrackIndex
from engine.brushes.topology import Topology, index_of, topology_of
from engine.contour_graph import ContourGraph
from engine.regions import FORCED_HIDDEN, Faces, faces


@dataclass(frozen=True, eq=False)
class Context:
    """A Content seen by a brush.

    editable : (E,) bool, edges a brush may change (not the frame, not retired).
    """

    topo: Topology
    graph: ContourGraph
    index: CrackIndex
    faces: Faces
    editable: np.ndarray


def context(base, content) -> Context:
    topo = topology_of(base, content)
    g = topo.graph
    f = faces(g, topo.n_leaves, content.forced, content.lam)
    editable = ~g.is_frame & ~topo.retired
    return Context(topo=topo, graph=g, index=index_of(base, topo), faces=f, editable=editable)


def commit_marks(ctx: Context, content, edges: np.ndarray, mark: int):
    """Set ``mark`` on ``edges``, then clean up; returns (new Content, changed ids, faces).

    Changed edges that end up orphans revert to their previous mark; edges that were visible
    and became orphans through this action are marked hidden.
    """
    forced = content.forced.copy()
    forced[edges] = mark
    f_new = faces(ctx.graph, ctx.topo.n_leaves, forced, content.lam)
    raw = (forced == 1) | ((forced == 0) & (ctx.graph.edge_strength > content.lam))
    orphan = raw & ~f_new.visible & ctx.editable
    dangling = np.zeros_like(orphan)
    dangling[edges] = True
    dangling &= orphan
    if mark == 1 and dangling.any():
        forced[dangling] = content.forced[dangling]
    remnants = orphan & ctx.faces.visible & ~dangling
    forced[remnants] = FORCED_HIDDEN
    if mark != 1 and dangling.any():
        forced[dangling] = FORCED_HIDDEN
    changed = np.flatnonzero(forced != content.forced)
    if changed.shape[0] == 0:
        return content, changed, ctx.faces
    f_final = faces(ctx.graph, ctx.topo.n_leaves, forced, content.lam)
    return replace(content, forced=forced), changed, f_final
