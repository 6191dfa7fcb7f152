"""What a Freehand insertion leaves, made to match what the user drew (engine version 9).

- :func:`without_slivers`: where the inserted path runs beside an existing visible edge it
  encloses pockets one or two pixels thick; the path's edges around such a pocket are hidden,
  so the pocket joins the region across the path and the line reads as meeting the edge.
- :func:`refuse_empty`: a line that, after that, splits no region separates nothing (the
  region it crosses joins around one of its ends); the stroke is refused and says so.
- :func:`inherited_geometry`: an edge the path cuts is retired and replaced by pieces; a piece
  of a smoothed edge takes its part of the smoothed curve, so the smoothing stays.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from engine.brushes.context import Context, update_faces
from engine.regions import FORCED_HIDDEN, Faces

#: A region the insertion made is a sliver when at most this many pixels, or (up to
#: ``THIN_AREA`` px) nowhere thicker than two pixels (nothing left after a 3 x 3 erosion).
SLIVER_AREA = 8
THIN_AREA = 256
#: Rounds of :func:`without_slivers` (each may leave a small region a sliver joined).
SLIVER_ROUNDS = 3


def _made_regions(ctx: Context, topo, ins, f: Faces, touched) -> np.ndarray:
    """Sorted ids of the regions this insertion changed: those holding a leaf it cut, created
    or touched, unless they are an old region exactly (the same leaves, none of them cut)."""
    n_old = ctx.topo.n_leaves
    leaves = np.r_[ins.crossed, np.arange(n_old, topo.n_leaves), touched].astype(np.int64)
    leaves = leaves[(leaves >= 0) & (leaves < topo.n_leaves)]
    if leaves.shape[0] == 0:
        return np.zeros(0, np.int64)
    out = []
    old_sizes = np.bincount(ctx.faces.leaf_region, minlength=ctx.faces.n_regions)
    for r in np.unique(f.leaf_region[leaves]).tolist():
        members = np.flatnonzero(f.leaf_region == r)
        old = ctx.faces.leaf_region[members[members < n_old]]
        same = (
            members.shape[0] == old.shape[0]
            and not np.isin(members, ins.crossed).any()
            and np.unique(old).shape[0] == 1
            and old_sizes[old[0]] == members.shape[0]
        )
        if not same:
            out.append(r)
    return np.array(out, dtype=np.int64)


def _is_thin(topo, f: Faces, region: int) -> bool:
    leaves = np.flatnonzero(f.leaf_region == region)
    bb = topo.leaf_bbox[leaves]
    y0, y1 = int(bb[:, 0].min()), int(bb[:, 1].max())
    x0, x1 = int(bb[:, 2].min()), int(bb[:, 3].max())
    mask = np.isin(topo.labels[y0:y1, x0:x1], leaves)
    return not ndimage.binary_erosion(mask, np.ones((3, 3), bool), border_value=0).any()


def slivers(ctx: Context, topo, ins, f: Faces, touched) -> np.ndarray:
    """Ids of the sliver regions the insertion made (see ``SLIVER_AREA``)."""
    made = _made_regions(ctx, topo, ins, f, touched)
    if made.shape[0] == 0:
        return made
    area = np.bincount(f.leaf_region, weights=topo.leaf_count, minlength=f.n_regions)
    out = [
        int(r)
        for r in made
        if area[r] <= SLIVER_AREA or (area[r] <= THIN_AREA and _is_thin(topo, f, int(r)))
    ]
    return np.array(out, dtype=np.int64)


def without_slivers(ctx: Context, topo, ins, forced, lam: float, f: Faces, touched):
    """Fold each sliver region into one neighbour: hide the longest of the path's visible
    edges around it, or, where none is, its weakest visible edge (ties: the lower id).
    Returns (forced, faces, the number of slivers folded back, the leaves touched so far)."""
    thin = slivers(ctx, topo, ins, f, touched)
    if thin.shape[0] == 0:
        return forced, f, 0, touched
    g = topo.graph
    sides = g.edge_regions
    region = np.where(sides >= 0, f.leaf_region[np.maximum(sides, 0)], -1)
    on_path = np.zeros(g.n_edges, dtype=bool)
    on_path[ins.on_path] = True
    editable = f.visible & ~g.is_frame & ~topo.retired
    hide = []
    for r in thin.tolist():
        around = editable & (region == r).any(axis=1)
        path_side = np.flatnonzero(around & on_path)
        if path_side.shape[0]:  # one edge: hiding all could join the line's two sides
            length = np.diff(g.offsets)[path_side]
            hide.append(path_side[np.lexsort((path_side, -length))][:1])
        elif around.any():
            ids = np.flatnonzero(around)
            hide.append(ids[np.lexsort((ids, g.edge_strength[ids]))][:1])
    if not hide:
        return forced, f, 0, touched
    ids = np.concatenate(hide)
    forced = forced.copy()
    forced[ids] = FORCED_HIDDEN
    # update_faces needs the sides of every edge whose mark changed, old and new
    old_ids = ids[ids < ctx.graph.n_edges]
    sides = [touched, g.edge_regions[ids].reshape(-1), ctx.graph.edge_regions[old_ids].reshape(-1)]
    touched = np.concatenate(sides).astype(np.int64)
    f = update_faces(ctx.faces, g, topo.n_leaves, forced, lam, touched)
    return forced, f, len(hide), touched


def refuse_empty(ctx: Context, topo, ins, f: Faces, thin: int = 0) -> str | None:
    """The reason to refuse an insertion that splits no region, else None (``thin``: how
    many sliver regions :func:`without_slivers` folded back)."""
    if f.n_regions > ctx.faces.n_regions:
        return None
    slivers_cut = ""
    if thin:
        s = "s" if thin > 1 else ""
        slivers_cut = f" (it would only cut off {thin} sliver{s} along edges already there)"
    return (
        f"the line separates nothing{slivers_cut}: the region on both sides of it is still "
        "one region, joined around the line; draw it from one visible edge to another so "
        "that it closes a region off"
    )


def _sub_curve(curve: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """The part of ``curve`` (m, 2) between arc-length fractions t0 < t1."""
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    total = s[-1]
    if total == 0:
        return curve[[0, -1]].copy()
    u = s / total
    inner = curve[(u > t0) & (u < t1)]
    ends = [np.array([np.interp(t, u, curve[:, c]) for c in range(2)]) for t in (t0, t1)]
    return np.concatenate([ends[0][None], inner, ends[1][None]])


def inherited_geometry(old_graph, new_graph, ins, geometry: dict) -> dict:
    """Smoothed polylines for the new edges cut from a smoothed edge (id -> (n, 2) float64,
    in the new edge's direction, its end corners exact)."""
    out: dict[int, np.ndarray] = {}
    for j, parent in enumerate(ins.parent.tolist()):
        if parent < 0 or parent not in geometry:
            continue
        k = ins.appended + j
        piece = new_graph.edge_points(k)
        chain = old_graph.edge_points(parent)
        span = _span(chain, piece)
        if span is None:
            continue
        i0, i1 = span
        arc = np.r_[0.0, np.cumsum(np.abs(np.diff(chain, axis=0)).sum(axis=1))]
        lo, hi = sorted((i0, i1))
        part = _sub_curve(geometry[parent], arc[lo] / arc[-1], arc[hi] / arc[-1])
        if i0 > i1:
            part = part[::-1]
        part = part.astype(np.float64)
        part[0], part[-1] = piece[0], piece[-1]
        out[k] = part
    return out


def _span(chain: np.ndarray, piece: np.ndarray) -> tuple[int, int] | None:
    """Indices (first, last) of ``piece`` as a contiguous run of ``chain`` (either way)."""
    n = piece.shape[0]
    hits = np.flatnonzero((chain == piece[0]).all(axis=1))
    for i0 in hits.tolist():
        for step in (1, -1):
            i1 = i0 + step * (n - 1)
            if not 0 <= i1 < chain.shape[0]:
                continue
            run = chain[i0 : i1 + step : step] if i1 + step >= 0 else chain[i0::step]
            if run.shape[0] == n and np.array_equal(run, piece):
                return i0, i1
    return None
