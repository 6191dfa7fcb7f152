"""Shortest paths over a subset of contour-graph edges (scipy.sparse.csgraph.dijkstra).

Nodes are junctions; closed loops and edges from a node to itself are never on a path.
Between two nodes joined by several edges, only the cheapest one is kept.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra


@dataclass(frozen=True, eq=False)
class EdgeGraph:
    """A compact undirected graph over some edges.

    nodes : (n,) global node ids of the compact vertices, sorted.
    csr : (n, n) sparse matrix of the kept weights (upper triangle: u < v).
    keys : (k,) int64 ``u * n + v`` of the kept pairs (u < v, compact ids), sorted.
    pair_edges : (k,) the cheapest edge id joining each pair of ``keys``.
    """

    nodes: np.ndarray
    csr: object
    keys: np.ndarray
    pair_edges: np.ndarray

    def compact(self, global_nodes: np.ndarray) -> np.ndarray:
        """Compact ids of global node ids (-1 where absent)."""
        pos = np.searchsorted(self.nodes, global_nodes)
        pos = np.minimum(pos, max(self.nodes.shape[0] - 1, 0))
        ok = (self.nodes.shape[0] > 0) & (self.nodes[pos] == global_nodes)
        return np.where(ok, pos, -1)

    def edges_between(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The edge ids joining compact node pairs (a[i], b[i]) (each pair must be joined)."""
        n = self.nodes.shape[0]
        keys = np.minimum(a, b).astype(np.int64) * n + np.maximum(a, b)
        return self.pair_edges[np.searchsorted(self.keys, keys)]


def edge_graph(edge_nodes: np.ndarray, edges: np.ndarray, weights: np.ndarray) -> EdgeGraph:
    """Graph of ``edges`` (k,) with ``weights`` (k,) ≥ 0 and their (E, 2) end nodes."""
    en = edge_nodes[edges]
    ok = (en[:, 0] >= 0) & (en[:, 0] != en[:, 1]) & np.isfinite(weights)
    edges, en, wts = edges[ok], en[ok], weights[ok]
    nodes = np.unique(en)
    n = nodes.shape[0]
    u = np.searchsorted(nodes, np.minimum(en[:, 0], en[:, 1]))
    v = np.searchsorted(nodes, np.maximum(en[:, 0], en[:, 1]))
    order = np.lexsort((edges, wts, v, u))  # cheapest first, ties by edge id
    u, v, wts, edges = u[order], v[order], wts[order], edges[order]
    first = np.r_[True, (u[1:] != u[:-1]) | (v[1:] != v[:-1])] if u.shape[0] else np.zeros(0, bool)
    u, v, wts, edges = u[first], v[first], wts[first], edges[first]
    # (u, v) is sorted and unique, so the CSR arrays are direct; dijkstra treats an explicit 0
    # as "no edge": keep weights strictly positive.
    indptr = np.zeros(n + 1, np.int32)
    np.cumsum(np.bincount(u, minlength=n), out=indptr[1:])
    csr = csr_matrix((np.maximum(wts, 1e-9), v.astype(np.int32), indptr), shape=(n, n))
    keys = u.astype(np.int64) * n + v
    return EdgeGraph(nodes=nodes, csr=csr, keys=keys, pair_edges=edges)


def shortest_from(g: EdgeGraph, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (s, n) and predecessors (s, n) from compact ``sources``."""
    if g.nodes.shape[0] == 0 or sources.shape[0] == 0:
        return np.zeros((0, g.nodes.shape[0])), np.zeros((0, g.nodes.shape[0]), np.int32)
    return dijkstra(g.csr, directed=False, indices=sources, return_predecessors=True)


def walk(g: EdgeGraph, pred_row: np.ndarray, src: int, dst: int) -> list[tuple[int, int, int]]:
    """The path src → dst as (edge id, from global node, to global node), in order."""
    seq = [dst]
    while seq[-1] != src:
        p = int(pred_row[seq[-1]])
        if p < 0:
            return []
        seq.append(p)
    seq.reverse()
    if len(seq) < 2:
        return []
    a, b = np.array(seq[:-1]), np.array(seq[1:])
    edges = g.edges_between(a, b)
    return [(int(e), int(g.nodes[x]), int(g.nodes[y])) for e, x, y in zip(edges, a, b, strict=True)]


def cheapest_path(
    edge_nodes: np.ndarray, edges: np.ndarray, weights: np.ndarray, src: int, dst: int
) -> list[tuple[int, int, int]] | None:
    """The cheapest path of ``edges`` (k,) with ``weights`` (k,) ≥ 0 from node ``src`` to node
    ``dst`` (global ids), as (edge id, from node, to node) in order; None when there is none.

    Dijkstra with a binary heap, stopped at ``dst``: for the few hundred edges of one brush
    window this beats building a sparse matrix for ``scipy.sparse.csgraph`` by a wide margin.
    Ties go to the smaller node id, then the smaller edge id (deterministic)."""
    en = edge_nodes[edges]
    adj: dict[int, list[tuple[float, int, int]]] = {}
    for e, (a, b), w in zip(edges.tolist(), en.tolist(), weights.tolist(), strict=True):
        if a < 0 or a == b or not np.isfinite(w):
            continue
        adj.setdefault(a, []).append((w, b, e))
        adj.setdefault(b, []).append((w, a, e))
    if src not in adj or dst not in adj:
        return None
    best = {src: 0.0}
    came: dict[int, tuple[int, int]] = {}
    heap = [(0.0, src)]
    done: set[int] = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        if u == dst:
            break
        done.add(u)
        for w, v, e in adj[u]:
            if v in done or v == src:
                continue
            nd = d + w
            old = best.get(v)
            if old is None or nd < old or (nd == old and e < came[v][1]):
                best[v] = nd
                came[v] = (u, e)
                heapq.heappush(heap, (nd, v))
    if dst not in came:
        return None if src != dst else []
    out = []
    v = dst
    while v != src:
        u, e = came[v]
        out.append((e, u, v))
        v = u
    out.reverse()
    return out
