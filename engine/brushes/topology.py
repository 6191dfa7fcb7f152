"""The planar map after Freehand insertions: leaf labels, contour graph and their recipe.

A Freehand stroke becomes a 4-connected path on the pixel-corner grid. Inserting it splits
every leaf region it crosses: the leaf's pixels are relabelled by connected components with
adjacency across the path's cracks cut (the first component in raster order keeps the old id,
the others get new ids appended). The contour graph is then re-traced only in the window of
the crossed leaves (:func:`engine.contour_graph.trace_contours` on a crop, exact because every
corner of a crossed pixel has its four pixels inside the crop). Edge ids stay stable:

- an edge whose crack set is unchanged keeps its id (its sides may be renamed);
- an edge that no longer exists is *retired*: regions (-1, -1), strength 0, never visible,
  absent from the spatial index, its old points kept;
- every new edge is appended, in trace order.

:func:`insert_path` is pure: it returns the new map's crack index with the insertion, and the
caller keeps it (:func:`remember_index`). A :class:`Topology` is a pure function of the Base
and its *recipe* (the inserted paths in
order), so a State stores the recipe and its digest; any machine rebuilds the same arrays.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from engine.brushes.index import (
    CrackIndex,
    build_index,
    cached_index,
    edges_wholly_on,
    patched_index,
    put_index,
)
from engine.brushes.leaf_cut import split_leaves
from engine.brushes.retrace import merged_graph, retrace_window
from engine.cache import cache_of
from engine.contour_graph import ContourGraph

_EMPTY_I32 = np.zeros(0, dtype=np.int32)


@dataclass(frozen=True, eq=False)
class Topology:
    """Leaf labels and contour graph after the Freehand paths of ``recipe``.

    Attributes
    ----------
    recipe : tuple of (n, 2) int32 corner paths, in insertion order.
    digest : sha256 hex chained over the recipe.
    labels : (H, W) int32 leaf region of every pixel, 0 .. n_leaves-1.
    n_leaves : number of leaf regions.
    graph : contour graph with stable edge ids (retired edges included).
    retired : (E,) bool, edges that no longer exist.
    leaf_sum, leaf_count : (L, 3) and (L,) float64 colour sums and pixel counts per leaf.
    leaf_bbox : (L, 4) int32 [y0, y1, x0, x1) pixel bounding box of every leaf.
    """

    recipe: tuple
    digest: str
    labels: np.ndarray
    n_leaves: int
    graph: ContourGraph
    retired: np.ndarray
    leaf_sum: np.ndarray
    leaf_count: np.ndarray
    leaf_bbox: np.ndarray


@dataclass(frozen=True)
class Insertion:
    """What one insertion changed: ids on the new edges and their ancestry.

    on_path : edge ids lying wholly on the inserted path (to force visible).
    retired : edge ids retired by this insertion.
    appended : first new edge id (new edges are ``appended .. n_edges - 1``).
    parent : (n_new,) int64 old edge a new edge was cut from, -1 for edges of new cracks.
    flipped : ids kept whose stored direction was reversed.
    restarted : ids kept whose points now start elsewhere (a loop opened at a new junction).
    crossed : leaves the path cut (old ids).
    """

    on_path: np.ndarray
    retired: np.ndarray
    appended: int
    parent: np.ndarray
    flipped: np.ndarray
    restarted: np.ndarray
    crossed: np.ndarray = field(default_factory=lambda: _EMPTY_I32)
    #: the crack index of the new map, for the caller to keep (see :func:`remember_index`)
    index: CrackIndex | None = None


def chain_digest(previous: str, path: np.ndarray) -> str:
    h = hashlib.sha256(b"brushgraph-topology/1/")
    h.update(previous.encode())
    h.update(np.ascontiguousarray(path, dtype="<i4").tobytes())
    return h.hexdigest()


# ----------------------------------------------------------------------------- base topology


def base_topology(base) -> Topology:
    """The Base's own map as a Topology with an empty recipe (kept in the Base's cache)."""
    return cache_of(base).get_or_make(("base-topology", base.base_id), lambda: _own_map(base))


def _own_map(base) -> Topology:
    labels = base.hierarchy.labels
    n = base.n_leaves
    objs = ndimage.find_objects(labels + 1, max_label=n)
    bbox = np.zeros((n, 4), dtype=np.int32)
    for i, s in enumerate(objs):
        if s is not None:
            bbox[i] = s[0].start, s[0].stop, s[1].start, s[1].stop
    return Topology(
        recipe=(),
        digest="",
        labels=labels,
        n_leaves=n,
        graph=base.graph,
        retired=np.zeros(base.graph.n_edges, dtype=bool),
        leaf_sum=base.leaf_sum,
        leaf_count=base.leaf_count,
        leaf_bbox=bbox,
    )


def topology_of(base, content) -> Topology:
    """The map a Content shows: its own Topology, or the Base's."""
    topo = getattr(content, "topology", None)
    return topo if topo is not None else base_topology(base)


def index_of(base, topo: Topology) -> CrackIndex:
    """The crack index of ``topo`` (cached; rebuilt from the graph after eviction)."""
    return cached_index(
        cache_of(base), (base.base_id, topo.digest), lambda: build_index(topo.graph, ~topo.retired)
    )


def topology_from_recipe(base, recipe: tuple, memo: dict | None = None) -> Topology | None:
    """Rebuild the Topology of a recipe, None for an empty recipe. Each prefix is memoised (in
    the Base's cache, and all of them in ``memo`` when given: rebuilding many recipes that
    share prefixes, as an undo history does, then inserts each path once)."""
    if not recipe:
        return None
    cache = cache_of(base)
    topo = base_topology(base)
    for path in recipe:
        digest = chain_digest(topo.digest, path)
        key = (base.base_id, digest)
        hit = memo.get(key) if memo is not None else None
        if hit is None:
            hit = cache.get(("topology", *key))
        if hit is None:
            hit, ins = insert_path(base, topo, np.asarray(path, dtype=np.int32), base.strength)
            remember_index(base, hit, ins)
            cache.put(("topology", *key), hit, topology_nbytes(hit, topo))
        if memo is not None:
            memo[key] = hit
        topo = hit
    return topo


# ----------------------------------------------------------------------------- insertion


def path_cracks(path: np.ndarray, shape: tuple[int, int]):
    """The cracks of a 4-connected corner path: (x, y, vertical) of each, minimal corner."""
    a, b = path[:-1].astype(np.int64), path[1:].astype(np.int64)
    step = np.abs(b - a).sum(axis=1)
    if np.any(step != 1):
        raise ValueError("a Freehand path must be 4-connected on the corner grid")
    vertical = a[:, 0] == b[:, 0]
    return np.minimum(a[:, 0], b[:, 0]), np.minimum(a[:, 1], b[:, 1]), vertical


def insert_path(
    base, topo: Topology, path: np.ndarray, edge_map: np.ndarray
) -> tuple[Topology, Insertion]:
    """Insert a corner path (n, 2) int32 into ``topo``; see the module docstring.

    ``edge_map`` (H, W) float32 gives the strength of edges made of new cracks (the mean of
    the two pixels on either side of each crack). Raises ValueError for a path that is not
    4-connected or leaves the image. Reads ``topo``'s crack index from the Base's cache when
    it is there (else builds it) and writes nothing there: the new map's index is returned in
    the :class:`Insertion`.
    """
    g = topo.graph
    path = _checked_path(path, g.shape)
    old_idx = _index_for_reading(base, topo)
    px, py, pv = path_cracks(path, g.shape)
    cut = split_leaves(base.image, topo, px, py, pv)
    if cut.touched.shape[0] == 0:
        # nothing was split: the path runs along existing boundaries (or dangles in a leaf)
        on_path = edges_wholly_on(old_idx, px, py, pv, g, ~topo.retired)
        empty = np.zeros(0, np.int64)
        ins = Insertion(on_path, empty, g.n_edges, empty, empty.copy(), empty.copy())
        return topo, ins
    local = retrace_window(cut)
    graph, edge_id, retired_ids, parent, flipped, restarted = merged_graph(
        topo, old_idx, cut, local, edge_map
    )
    retired = np.concatenate([topo.retired, np.zeros(graph.n_edges - g.n_edges, bool)])
    retired[retired_ids] = True
    new_topo = Topology(
        recipe=topo.recipe + (path.copy(),),
        digest=chain_digest(topo.digest, path),
        labels=cut.labels,
        n_leaves=cut.n_leaves,
        graph=graph,
        retired=retired,
        leaf_sum=cut.leaf_sum,
        leaf_count=cut.leaf_count,
        leaf_bbox=cut.leaf_bbox,
    )
    new_idx = patched_index(old_idx, graph, retired_ids, edge_id, graph.node_xy, g.n_nodes)
    on_path = edges_wholly_on(new_idx, px, py, pv, graph, ~retired)
    return new_topo, Insertion(
        on_path=on_path,
        retired=retired_ids.astype(np.int64),
        appended=g.n_edges,
        parent=parent,
        flipped=np.array(flipped, np.int64),
        restarted=np.array(restarted, np.int64),
        crossed=cut.crossed.astype(np.int64),
        index=new_idx,
    )


def _checked_path(path: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The corner path as (n, 2) int32, or ValueError when it is too short or leaves the
    (H, W) image."""
    h, w = shape
    path = np.asarray(path, dtype=np.int32)
    if path.ndim != 2 or path.shape[0] < 2 or path.shape[1] != 2:
        raise ValueError("a Freehand path needs at least two corners")
    if path[:, 0].min() < 0 or path[:, 1].min() < 0 or path[:, 0].max() > w or path[:, 1].max() > h:
        raise ValueError("a Freehand path must stay inside the image")
    return path


def _index_for_reading(base, topo: Topology) -> CrackIndex:
    """``topo``'s crack index from the Base's cache, else built (and not kept)."""
    idx = cache_of(base).get(("index", base.base_id, topo.digest))
    return idx if idx is not None else build_index(topo.graph, ~topo.retired)


def remember_index(base, topo: Topology, ins: Insertion) -> None:
    """Keep the index an insertion built for ``topo`` (rebuilding it costs a full scan)."""
    if ins.index is not None and topo.digest:
        put_index(cache_of(base), (base.base_id, topo.digest), ins.index)


def topology_nbytes(topo: Topology, parent: Topology) -> int:
    """Bytes a Topology holds beyond its parent (arrays it shares with it are not counted)."""
    shared = {id(a) for a in (parent.labels, parent.leaf_sum, parent.leaf_count, parent.leaf_bbox)}
    arrays = [topo.labels, topo.retired, topo.leaf_sum, topo.leaf_count, topo.leaf_bbox]
    g = topo.graph
    arrays += [g.node_xy, g.edge_regions, g.edge_nodes, g.edge_strength, g.offsets, g.points]
    return sum(a.nbytes for a in arrays if id(a) not in shared) + sum(p.nbytes for p in topo.recipe)
