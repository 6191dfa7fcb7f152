"""Ordering elements linked head to tail (cracks into edges, edges into visible chains)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _order(succ):  # pragma: no cover - compiled
    n = succ.shape[0]
    pred = np.full(n, -1, np.int64)
    for i in range(n):
        if succ[i] >= 0:
            pred[succ[i]] = i
    # every chain as (its first element, its tail): open lists from their heads, then each
    # cycle from its lowest element (the first not yet reached, in id order)
    first = np.empty(n, np.int64)
    tail = np.empty(n, np.int64)
    cycle = np.zeros(n, np.bool_)
    seen = np.zeros(n, np.bool_)
    k = 0
    for i in range(n):
        if pred[i] < 0:
            j = i
            seen[j] = True
            while succ[j] >= 0:
                j = succ[j]
                seen[j] = True
            first[k], tail[k] = i, j
            k += 1
    for i in range(n):
        if not seen[i]:
            j = i
            seen[j] = True
            while not seen[succ[j]]:
                j = succ[j]
                seen[j] = True
            first[k], tail[k], cycle[k] = i, j, True
            k += 1
    # chains in order of their tails' ids
    order = np.argsort(tail[:k])
    seq = np.empty(n, np.int64)
    is_start = np.zeros(n, np.bool_)
    is_cycle = np.empty(k, np.bool_)
    at = 0
    for c in range(k):
        ch = order[c]
        is_start[at] = True
        is_cycle[c] = cycle[ch]
        j = first[ch]
        end = tail[ch]
        while True:
            seq[at] = j
            at += 1
            if j == end:
                break
            j = succ[j]
    return seq, is_start, is_cycle


def order_chains(succ: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Order elements into chains following ``succ`` (n,) int64 (-1: no successor).

    Every element has at most one successor and one predecessor. Cycles are cut before their
    lowest element, so a cycle's chain starts at its lowest element. Chains come in order of
    their last element's id.

    Returns ``seq`` (n,) the elements chain after chain, each in order; ``is_start`` (n,) bool
    marking the first element of each chain in ``seq``; ``is_cycle`` (n_chains,) bool.
    """
    return _order(np.ascontiguousarray(succ, dtype=np.int64))
