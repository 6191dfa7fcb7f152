"""Ordering elements linked head to tail (cracks into edges, edges into visible chains)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def rank_lists(succ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """List ranking by pointer jumping over ``succ`` (-1 ends a list; no cycles).

    Returns, per element, the id of its list's last element and its distance to it.
    """
    n = succ.shape[0]
    nxt = succ.copy()
    tail = np.where(succ < 0, np.arange(n), succ)
    dist = (succ >= 0).astype(np.int64)
    active = np.flatnonzero(nxt >= 0)
    while active.size:
        step = nxt[active]
        dist[active] += dist[step]
        tail[active] = tail[step]
        nxt[active] = nxt[step]
        active = active[nxt[active] >= 0]
    return tail, dist


def order_chains(succ: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Order elements into chains following ``succ`` (n,) int64 (-1: no successor).

    Every element has at most one successor and one predecessor. Cycles are cut before their
    lowest element, so a cycle's chain starts at its lowest element.

    Returns ``seq`` (n,) the elements chain after chain, each in order; ``is_start`` (n,) bool
    marking the first element of each chain in ``seq``; ``is_cycle`` (n_chains,) bool.
    """
    n = succ.shape[0]
    if n == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
    succ = succ.astype(np.int64, copy=True)
    linked = np.flatnonzero(succ >= 0)
    links = coo_matrix(
        (np.ones(linked.shape[0], np.int8), (linked, succ[linked])), shape=(n, n)
    ).tocsr()
    _, comp = connected_components(links, directed=False)
    open_comp = np.zeros(int(comp.max()) + 1, dtype=bool)
    open_comp[comp[succ < 0]] = True
    cyclic = np.flatnonzero(~open_comp[comp])
    if cyclic.size:
        lowest = np.full(open_comp.shape[0], n, dtype=np.int64)
        np.minimum.at(lowest, comp[cyclic], cyclic)
        cut_at = lowest[lowest < n]
        pred = np.full(n, -1, dtype=np.int64)
        pred[succ[linked]] = linked
        succ[pred[cut_at]] = -1
    tail, dist = rank_lists(succ)
    seq = np.lexsort((-dist, tail))
    seq_tail = tail[seq]
    is_start = np.r_[True, seq_tail[1:] != seq_tail[:-1]]
    is_cycle = ~open_comp[comp[seq[is_start]]]
    return seq, is_start, is_cycle
