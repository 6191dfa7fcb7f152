"""The compact encodings of engine values that the hub's messages carry (pure functions).

:func:`encode_base`: a Base's edge geometry, sent once per base id and cached by clients;
:func:`encode_state`: a State (λ, visibility bits, forced marks, geometry overrides);
:func:`encode_diff`: the broadcast diff of one event; :func:`region_summary`: the regions a
user may have left by mistake. Binary arrays go as base64 of little-endian bytes.
"""

from __future__ import annotations

import base64

import numpy as np
from scipy import ndimage

from engine.contour_graph import OUTSIDE
from engine.core import (
    Base,
    Content,
    State,
    content_graph,
    region_labels,
    state_faces,
    state_hash,
)


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


def encode_base(base: Base) -> dict:
    """The Base's edge geometry, compact, for clients to cache by ``base_id``.

    ``points`` are little-endian uint16 pairs (x, y) of pixel corners in area coordinates
    (0..W, 0..H); edge k is ``points[offsets[k]:offsets[k+1]]``. ``offsets`` little-endian
    int32 (E+1); ``strength`` little-endian float32 (E) (+inf on the image frame), so a client
    can preview a threshold locally.
    """
    g = base.graph
    h, w = g.shape
    return {
        "base_id": base.base_id,
        "width": int(w),
        "height": int(h),
        "n_edges": g.n_edges,
        "points": _b64(g.points.astype("<u2")),
        "offsets": _b64(g.offsets.astype("<i4")),
        "strength": _b64(g.edge_strength.astype("<f4")),
    }


def encode_added(base: Base, content: Content) -> dict | None:
    """The edges a Freehand insertion appended (ids ``first`` .. ``first + n - 1``), in the
    same encoding as :func:`encode_base` with ``offsets`` relative to the first added edge;
    None while the map is the Base's. Retired edges need nothing: they are never visible."""
    g = content_graph(base, content)
    first = base.graph.n_edges
    if g.n_edges == first:
        return None
    offs = g.offsets[first:]
    return {
        "first": first,
        "n": g.n_edges - first,
        "points": _b64(g.points[offs[0] : offs[-1]].astype("<u2")),
        "offsets": _b64((offs - offs[0]).astype("<i4")),
        "strength": _b64(g.edge_strength[first:].astype("<f4")),
    }


def _geometry_json(poly: np.ndarray) -> list[float]:
    return [round(float(v), 3) for v in np.asarray(poly, dtype=np.float64).reshape(-1)]


def encode_state(base: Base, state: State, seq: int) -> dict:
    """A State after ``seq``: λ, visibility (bit-packed, little bit order, one bit per edge of
    the State's map: ``n_edges`` ≥ the Base's after Freehand insertions, whose appended edges
    are in ``added``), the forced marks that are not 0 as ``[edge, mark]``, the geometry
    overrides as flat ``[x0, y0, ...]``.
    """
    f = state_faces(base, state)
    c = state.content
    forced = np.flatnonzero(c.forced)
    return {
        "seq": seq,
        "n_edges": int(f.visible.shape[0]),
        "added": encode_added(base, c),
        "state_hash": state_hash(state),
        "lambda": c.lam,
        "visible": _b64(np.packbits(f.visible, bitorder="little")),
        "n_visible": int(f.visible.sum()),
        "forced": [[int(k), int(c.forced[k])] for k in forced],
        "geometry": {str(k): _geometry_json(c.geometry[k]) for k in sorted(c.geometry)},
        "regions": f.n_regions,
        "undo": len(state.undo_stack),
        "redo": len(state.redo_stack),
    }


def encode_diff(
    base: Base, old: State, new: State, diff: dict | None, new_hash: str | None = None
) -> dict:
    """The broadcast diff: the engine's diff plus the changed forced marks and the new geometry
    of changed edges (``null`` where an override was removed). ``new_hash``: the new State's
    hash when the caller has it (the stored event's)."""
    out = dict(diff or {})
    oc, nc = old.content, new.content
    n = max(oc.forced.shape[0], nc.forced.shape[0])
    fo, fn = np.zeros(n, np.int8), np.zeros(n, np.int8)
    fo[: oc.forced.shape[0]], fn[: nc.forced.shape[0]] = oc.forced, nc.forced
    changed = np.flatnonzero(fo != fn)
    out["forced"] = [[int(k), int(fn[k])] for k in changed]
    geom = {}
    for k in out.get("geometry", []):
        geom[str(k)] = _geometry_json(nc.geometry[k]) if k in nc.geometry else None
    out["geometry"] = geom
    if "n_edges" not in out:  # the engine's diff has it
        out["n_edges"] = int(state_faces(base, new).visible.shape[0])
    if out.get("topology_changed"):
        out["added"] = encode_added(base, nc)
    out["state_hash"] = new_hash or state_hash(new)
    out["undo"], out["redo"] = len(new.undo_stack), len(new.redo_stack)
    return out


def region_summary(base: Base, state: State, *, limit: int = 50) -> list[dict]:
    """Regions a user may have left by mistake, smallest first (at most ``limit``).

    ``tiny``: area below 0.2 % of the image (at least 16 px). ``isolated``: the region touches
    exactly one other region and not the frame (an island: often a stray closed outline).
    Each entry: region id, area (px), bbox [x0, y0, x1, y1] in pixels, tiny, isolated.
    """
    labels = region_labels(base, state)
    f = state_faces(base, state)
    n = f.n_regions
    area = np.bincount(labels.reshape(-1), minlength=n)
    g = content_graph(base, state.content)
    vis = np.flatnonzero(f.visible)
    a = g.edge_regions[vis, 0]
    b = g.edge_regions[vis, 1]
    ra = np.where(a == OUTSIDE, -1, f.leaf_region[np.maximum(a, 0)])
    rb = f.leaf_region[b]
    pairs = np.unique(np.stack([np.minimum(ra, rb), np.maximum(ra, rb)], axis=1), axis=0)
    touches_frame = np.zeros(n, dtype=bool)
    touches_frame[pairs[pairs[:, 0] < 0, 1]] = True
    inner = pairs[pairs[:, 0] >= 0]
    degree = np.bincount(inner.reshape(-1), minlength=n)
    isolated = (degree == 1) & ~touches_frame
    tiny = area < max(16, int(0.002 * labels.size))
    pick = np.flatnonzero(tiny | isolated)
    pick = pick[np.lexsort((pick, area[pick]))][:limit]
    boxes = ndimage.find_objects(labels + 1, max_label=n)
    out = []
    for r in pick:
        sl = boxes[r]
        out.append(
            {
                "region": int(r),
                "area": int(area[r]),
                "bbox": [int(sl[1].start), int(sl[0].start), int(sl[1].stop), int(sl[0].stop)],
                "tiny": bool(tiny[r]),
                "isolated": bool(isolated[r]),
            }
        )
    return out
