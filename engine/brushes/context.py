"""What every brush needs about a Content: its map, faces and index; and the post-edit cleanup.

Post Split and Merge (seed 000): edges a brush changes are *marked* (forced visible or hidden),
so a later change of λ does not overwrite them; and orphan edges are hidden by adjusting their
local mark. Visibility in :mod:`engine.regions` already never draws an orphan; here an edge the
action itself turned into an orphan (a remnant after Merge) gets an explicit hidden mark, and
a Split candidate that would only dangle keeps its previous mark.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from engine.brushes.index import CrackIndex
from engine.brushes.topology import Topology, index_of, topology_of
from engine.cache import cache_of
from engine.contour_graph import OUTSIDE, ContourGraph
from engine.regions import FORCED_HIDDEN, Faces, faces, raw_visibility


@dataclass(frozen=True, eq=False)
class Context:
    """A Content seen by a brush.

    editable : (E,) bool, edges a brush may change (not the frame, not retired).
    """

    base: object
    topo: Topology
    graph: ContourGraph
    index: CrackIndex
    faces: Faces
    editable: np.ndarray


def faces_key(base, content) -> tuple:
    """The cache key of a Content's faces: what they depend on (map, marks, λ)."""
    topo = getattr(content, "topology", None)
    digest = "" if topo is None else topo.digest
    marks = hashlib.blake2b(np.ascontiguousarray(content.forced).tobytes(), digest_size=16)
    return ("faces", base.base_id, digest, float(content.lam), marks.digest())


def content_faces(base, content) -> Faces:
    """The faces of a Content, kept in the Base's cache (Contents are immutable)."""
    key = faces_key(base, content)
    cache = cache_of(base)
    f = cache.get(key)
    if f is None:
        topo = topology_of(base, content)
        f = cache.put(key, faces(topo.graph, topo.n_leaves, content.forced, content.lam))
    return f


def update_faces(
    old: Faces,
    graph: ContourGraph,
    n_leaves: int,
    forced: np.ndarray,
    lam: float,
    touched_leaves: np.ndarray,
) -> Faces:
    """:func:`engine.regions.faces` after a local change, recomputing only the regions hit.

    ``old`` are the faces before the change; every edge whose visibility mark, existence or
    sides changed must have its (old) sides among ``touched_leaves``, and leaves numbered from
    ``old.leaf_region.shape[0]`` on are new (cut from touched leaves). The result is identical
    to ``faces(graph, n_leaves, forced, lam)``: regions are numbered by their lowest leaf, as
    scipy's connected components numbers them.
    """
    n_old_leaves = old.leaf_region.shape[0]
    raw = raw_visibility(graph.edge_strength, forced, lam)
    a = graph.edge_regions[:, 0]
    b = graph.edge_regions[:, 1]
    hit_regions = np.zeros(old.n_regions, dtype=bool)
    t = touched_leaves[(touched_leaves >= 0) & (touched_leaves < n_old_leaves)]
    hit_regions[old.leaf_region[t]] = True
    in_scope = np.ones(n_leaves, dtype=bool)
    in_scope[:n_old_leaves] = hit_regions[old.leaf_region]
    scope = np.flatnonzero(in_scope)
    compact = np.full(n_leaves, -1, dtype=np.int64)
    compact[scope] = np.arange(scope.shape[0])
    inner = a != OUTSIDE
    join = np.flatnonzero(~raw & inner & in_scope[np.maximum(a, 0)] & in_scope[b])
    m = coo_matrix(
        (np.ones(join.shape[0], np.int8), (compact[a[join]], compact[b[join]])),
        shape=(scope.shape[0], scope.shape[0]),
    )
    n_comp, comp = connected_components(m, directed=False)
    label = np.empty(n_leaves, dtype=np.int64)
    label[:n_old_leaves] = old.leaf_region
    label[scope] = old.n_regions + comp
    n_labels = old.n_regions + int(n_comp)
    present, lowest = np.unique(label, return_index=True)  # lowest leaf of every region
    rank = np.full(n_labels, -1, dtype=np.int64)
    rank[present[np.argsort(lowest, kind="stable")]] = np.arange(present.shape[0])
    leaf_region = rank[label].astype(np.int32)
    region_a = np.where(inner, leaf_region[np.maximum(a, 0)], -1)
    visible = raw & (region_a != leaf_region[b])
    return Faces(visible=visible, leaf_region=leaf_region, n_regions=int(present.shape[0]))


def remember_faces(base, content, f: Faces) -> None:
    """Record the faces a brush already computed for the Content it returns."""
    cache_of(base).put(faces_key(base, content), f)


def context(base, content) -> Context:
    topo = topology_of(base, content)
    g = topo.graph
    f = content_faces(base, content)
    editable = ~g.is_frame & ~topo.retired
    idx = index_of(base, topo)
    return Context(base=base, topo=topo, graph=g, index=idx, faces=f, editable=editable)


def commit_marks(ctx: Context, content, edges: np.ndarray, mark: int):
    """Set ``mark`` on ``edges``, then clean up; returns (new Content, changed ids, faces).

    Changed edges that end up orphans revert to their previous mark; edges that were visible
    and became orphans through this action are marked hidden.
    """
    forced = content.forced.copy()
    forced[edges] = mark
    g = ctx.graph
    touched = g.edge_regions[edges].reshape(-1)
    f_new = update_faces(ctx.faces, g, ctx.topo.n_leaves, forced, content.lam, touched)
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
    # the cleanup only re-marks orphans, whose sides are already one region: faces unchanged
    f_final = f_new
    new = replace(content, forced=forced)
    remember_faces(ctx.base, new, f_final)
    return new, changed, f_final
