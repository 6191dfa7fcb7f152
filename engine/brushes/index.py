"""Spatial indexes of a contour graph on the crack grid, built once and cached.

Every crack (unit segment between two pixel corners) belongs to at most one edge, so two
rasters answer "which edge runs here" in O(1): ``hc[y, x]`` for the horizontal crack from
corner (x, y) to (x + 1, y) and ``vc[y, x]`` for the vertical crack from (x, y) to (x, y + 1).
``node_at[y, x]`` is the junction at corner (x, y). Retired edges (replaced by a Freehand
insertion) are absent. Indexes are kept per (base_id, topology digest) in the Base's
:class:`engine.cache.EngineCache`, never rebuilt per brush call.

A Freehand insertion changes a few thousand cells at most, so the index of the new map shares
its parent's arrays and carries the changed cells as a sorted *patch* (copying three full
rasters would cost more than the insertion itself); a patch grown past ``CONSOLIDATE`` cells is
folded into fresh arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from engine.contour_graph import ContourGraph

CONSOLIDATE = 262_144


@dataclass(frozen=True, eq=False)
class Raster:
    """An int32 raster: a shared ``base`` array overridden at sorted flat ``keys`` by ``vals``."""

    base: np.ndarray
    keys: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    vals: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))

    @property
    def shape(self) -> tuple[int, int]:
        return self.base.shape

    def window(self, y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
        """Values in rows y0..y1-1, columns x0..x1-1 (clipped to the raster); do not modify."""
        h, w = self.base.shape
        y0, y1, x0, x1 = max(y0, 0), min(y1, h), max(x0, 0), min(x1, w)
        win = self.base[y0:y1, x0:x1]
        if self.keys.shape[0] == 0 or y1 <= y0 or x1 <= x0:
            return win
        lo = np.searchsorted(self.keys, y0 * w + x0)
        hi = np.searchsorted(self.keys, (y1 - 1) * w + x1)
        if hi <= lo:
            return win
        r, c = np.divmod(self.keys[lo:hi], w)
        sel = (c >= x0) & (c < x1)
        if not sel.any():
            return win
        win = win.copy()
        win[r[sel] - y0, c[sel] - x0] = self.vals[lo:hi][sel]
        return win

    def at(self, ys: np.ndarray, xs: np.ndarray) -> np.ndarray:
        """Values at integer cells (ys, xs) (k,)."""
        ys, xs = np.asarray(ys), np.asarray(xs)
        out = self.base[ys, xs]
        if self.keys.shape[0]:
            flat = ys.astype(np.int64) * self.base.shape[1] + xs
            pos = np.minimum(np.searchsorted(self.keys, flat), self.keys.shape[0] - 1)
            hit = self.keys[pos] == flat
            if np.ndim(out) == 0:
                return self.vals[pos] if hit else out
            out = out.copy()
            out[hit] = self.vals[pos[hit]]
        return out

    def patched(self, ys: np.ndarray, xs: np.ndarray, vals: np.ndarray) -> Raster:
        """A new Raster with cells (ys, xs) set to ``vals`` (later duplicates win)."""
        flat = ys.astype(np.int64) * self.base.shape[1] + xs
        keys = np.concatenate([self.keys, flat])
        v = np.concatenate([self.vals, vals.astype(np.int32)])
        order = np.argsort(keys, kind="stable")
        keys, v = keys[order], v[order]
        last = np.r_[keys[1:] != keys[:-1], True] if keys.shape[0] else np.zeros(0, bool)
        keys, v = keys[last], v[last]
        if keys.shape[0] > CONSOLIDATE:
            base = self.base.copy()
            base.reshape(-1)[keys] = v
            return Raster(base)
        return Raster(self.base, keys, v)


@dataclass(frozen=True, eq=False)
class CrackIndex:
    """Edge-id rasters of the crack grid of an (H, W) image.

    Attributes
    ----------
    hc : (H + 1, W) edge of each horizontal crack, -1 where none.
    vc : (H, W + 1) edge of each vertical crack, -1 where none.
    node_at : (H + 1, W + 1) node id at each corner, -1 where none.
    """

    hc: Raster
    vc: Raster
    node_at: Raster


def edge_cracks(points: np.ndarray, offsets: np.ndarray):
    """The cracks of every edge of a polyline set on the corner grid.

    Returns ``edge`` (C,) int64 (the polyline each crack belongs to), ``x, y`` (C,) int64 the
    crack's minimal corner (smallest x and y of its two ends), and ``vertical`` (C,) bool.
    """
    p = points.astype(np.int64)
    n_edges = offsets.shape[0] - 1
    if p.shape[0] < 2:
        z = np.zeros(0, np.int64)
        return z, z, z, np.zeros(0, bool)
    per_point = np.repeat(np.arange(n_edges, dtype=np.int64), np.diff(offsets))
    valid = np.ones(p.shape[0] - 1, dtype=bool)
    valid[offsets[1:-1] - 1] = False  # the step from one edge's last point to the next's first
    a, b = p[:-1][valid], p[1:][valid]
    edge = per_point[:-1][valid]
    vertical = a[:, 0] == b[:, 0]
    x = np.minimum(a[:, 0], b[:, 0])
    y = np.minimum(a[:, 1], b[:, 1])
    return edge, x, y, vertical


def crack_ids(x: np.ndarray, y: np.ndarray, vertical: np.ndarray, width: int) -> np.ndarray:
    """Canonical int64 id of each crack given by its minimal corner and direction."""
    return (y.astype(np.int64) * (width + 1) + x) * 2 + vertical


def build_index(graph: ContourGraph, live: np.ndarray | None = None) -> CrackIndex:
    """Index every edge of ``graph`` (only those with ``live`` True when given)."""
    h, w = graph.shape
    hc = np.full((h + 1, w), -1, dtype=np.int32)
    vc = np.full((h, w + 1), -1, dtype=np.int32)
    edge, x, y, vertical = edge_cracks(graph.points, graph.offsets)
    if live is not None:
        keep = live[edge]
        edge, x, y, vertical = edge[keep], x[keep], y[keep], vertical[keep]
    hc[y[~vertical], x[~vertical]] = edge[~vertical]
    vc[y[vertical], x[vertical]] = edge[vertical]
    node_at = np.full((h + 1, w + 1), -1, dtype=np.int32)
    node_at[graph.node_xy[:, 1], graph.node_xy[:, 0]] = np.arange(graph.n_nodes, dtype=np.int32)
    return CrackIndex(hc=Raster(hc), vc=Raster(vc), node_at=Raster(node_at))


def cached_index(cache, key: tuple[str, str], make) -> CrackIndex:
    """The index under ``key`` (base_id, topology digest) in ``cache`` (an
    :class:`engine.cache.EngineCache`), built by ``make()`` on a miss."""
    return cache.get_or_make(("index", *key), make)


def put_index(cache, key: tuple[str, str], idx: CrackIndex) -> None:
    cache.put(("index", *key), idx, index_nbytes(idx))


def index_nbytes(idx: CrackIndex) -> int:
    """Bytes an index adds: a patched raster shares its parent's array, so only its patch."""
    total = 0
    for r in (idx.hc, idx.vc, idx.node_at):
        total += r.keys.nbytes + r.vals.nbytes + (r.base.nbytes if r.keys.shape[0] == 0 else 0)
    return total


def edges_in_window(
    idx: CrackIndex, dist: np.ndarray, x0: int, y0: int, limit: float
) -> tuple[np.ndarray, np.ndarray]:
    """Edges with a crack whose nearer corner lies within ``limit`` in a distance window.

    ``dist`` (h, w) float32 gives a distance at corners (x0 .. x0 + w - 1, y0 .. y0 + h - 1).
    Returns the sorted unique edge ids and, per id, the smallest corner distance.
    """
    hh, ww = dist.shape
    hc = idx.hc.window(y0, y0 + hh, x0, x0 + ww - 1)
    vc = idx.vc.window(y0, y0 + hh - 1, x0, x0 + ww)
    dh = np.minimum(dist[:, :-1], dist[:, 1:])
    dv = np.minimum(dist[:-1, :], dist[1:, :])
    mh = (hc >= 0) & (dh <= limit)
    mv = (vc >= 0) & (dv <= limit)
    ids = np.concatenate([hc[mh], vc[mv]])
    dd = np.concatenate([dh[mh], dv[mv]])
    if ids.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.float32)
    order = np.lexsort((dd, ids))
    ids, dd = ids[order], dd[order]
    first = np.r_[True, ids[1:] != ids[:-1]]
    return ids[first].astype(np.int64), dd[first]


def patched_index(old: CrackIndex, graph, retired_ids, changed_ids, node_xy, n_old_nodes):
    """The index of the new graph from the old one: retired cracks cleared, window rewritten."""
    parts = {False: ([], [], []), True: ([], [], [])}  # vertical? -> ys, xs, values
    for ids, clear in ((retired_ids, True), (np.unique(changed_ids), False)):
        if ids.shape[0] == 0:
            continue
        starts, ends = graph.offsets[ids], graph.offsets[ids + 1]
        lengths = ends - starts
        idx = np.repeat(starts - np.r_[0, np.cumsum(lengths)[:-1]], lengths) + np.arange(
            lengths.sum()
        )
        sub_off = np.r_[0, np.cumsum(lengths)]
        edge, x, y, vertical = edge_cracks(graph.points[idx], sub_off)
        for vert, raster in ((False, old.hc), (True, old.vc)):
            m = vertical == vert
            ys, xs, e = y[m], x[m], ids[edge[m]]
            if clear:  # only where the retired edge still holds the crack
                keep = raster.at(ys, xs) == e
                ys, xs, e = ys[keep], xs[keep], np.full(int(keep.sum()), -1)
            parts[vert][0].append(ys)
            parts[vert][1].append(xs)
            parts[vert][2].append(e)
    rasters = []
    for vert, raster in ((False, old.hc), (True, old.vc)):
        ys, xs, vals = parts[vert]
        if ys:
            raster = raster.patched(np.concatenate(ys), np.concatenate(xs), np.concatenate(vals))
        rasters.append(raster)
    node_at = old.node_at
    if node_xy.shape[0] > n_old_nodes:
        nx = node_xy[n_old_nodes:]
        node_at = node_at.patched(nx[:, 1], nx[:, 0], np.arange(n_old_nodes, node_xy.shape[0]))
    return CrackIndex(hc=rasters[0], vc=rasters[1], node_at=node_at)


def edges_wholly_on(idx: CrackIndex, px, py, pv, graph, live) -> np.ndarray:
    """Live edges every crack of which lies on the path."""
    h, w = graph.shape
    ids = np.where(pv, idx.vc.at(np.minimum(py, h - 1), px), idx.hc.at(py, np.minimum(px, w - 1)))
    ids = ids[ids >= 0]
    if ids.shape[0] == 0:
        return np.zeros(0, np.int64)
    uniq, cnt = np.unique(ids, return_counts=True)
    length = np.diff(graph.offsets)[uniq] - 1
    full = uniq[(cnt >= length) & live[uniq]]
    return full.astype(np.int64)
