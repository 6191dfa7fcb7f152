"""Starting orders for :mod:`devices.ordering`: greedy matching of end points, and the best
direction of every path for a fixed order (an exact two-state dynamic programme).

Greedy matching ("greedy edge") joins the shortest pen-up hops first, over the candidate hops
of the neighbour lists, as long as every end point keeps at most one hop and no cycle closes;
the chains it leaves are then strung together nearest first. It starts local search from a
markedly shorter order than nearest-neighbour, which leaves long hops at the end of its walk.

End point ids as in :mod:`_open_moves`: ``2p`` is the start of path p, ``2p + 1`` its end.
The loops are plain Python over numpy arrays; :func:`compiled` compiles them with numba for
large inputs.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def _find(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


def _match(us, vs, n):
    """Accept candidate hops ``us[e] -> vs[e]`` in the given (shortest first) order while both
    end points are free and the two paths are in different chains. Returns ``mate`` ((2n,)
    int64): the end point each end point hops to, -1 where none."""
    mate = np.full(2 * n, -1, np.int64)
    parent = np.arange(n)
    for e in range(len(us)):
        u = us[e]
        v = vs[e]
        if mate[u] >= 0 or mate[v] >= 0:
            continue
        ru = _find(parent, u >> 1)
        rv = _find(parent, v >> 1)
        if ru == rv:
            continue
        parent[ru] = rv
        mate[u] = v
        mate[v] = u
    return mate


def _orient(order, S, E, origin):
    """Directions minimising pen-up travel for the fixed ``order`` (paths may be reversed).

    ``S``, ``E``: (N,) complex path starts and ends; returns (N,) bool, True = drawn reversed.
    State k, r: the k-th path drawn reversed (r = 1) or not; cost of the best prefix.
    """
    n = len(order)
    back = np.zeros((n, 2), np.bool_)  # back[k, r]: the best predecessor state was reversed
    p = order[0]
    c0 = abs(S[p] - origin)  # drawn forward: enter at the start
    c1 = abs(E[p] - origin)
    for k in range(1, n):
        q = order[k]
        x0 = E[p]  # exit of the previous path if it was drawn forward
        x1 = S[p]
        f0 = c0 + abs(S[q] - x0)
        f1 = c1 + abs(S[q] - x1)
        r0 = c0 + abs(E[q] - x0)
        r1 = c1 + abs(E[q] - x1)
        back[k, 0] = f1 < f0
        back[k, 1] = r1 < r0
        c0 = f1 if f1 < f0 else f0
        c1 = r1 if r1 < r0 else r0
        p = q
    rev = np.zeros(n, np.bool_)
    r = c1 < c0
    for k in range(n - 1, -1, -1):
        rev[k] = r
        r = back[k, 1] if r else back[k, 0]
    return rev


_FUNCS = ("_find", "_match", "_orient")
_compiled: dict | None = None


def compiled() -> dict:
    """The functions above compiled by numba (cached on disk), by name."""
    global _compiled
    if _compiled is None:
        from devices.ordering.jit import njit_namespace

        ns = njit_namespace(globals(), _FUNCS)
        _compiled = {name: ns[name] for name in _FUNCS}
    return _compiled


def _funcs(fast: bool) -> dict:
    return compiled() if fast else {name: globals()[name] for name in _FUNCS}


def greedy_matching(
    pts: np.ndarray, nb: np.ndarray, reversible: bool, origin: np.ndarray, fast: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """A starting order by greedy matching of end points.

    Parameters
    ----------
    pts : (2N, 2) float
        End point coordinates, mm (id ``2p``: start of path p, ``2p + 1``: its end).
    nb : (2N, K) int64
        Nearest end points of other paths for every end point (-1 padded), as candidate hops.
        Without reversal only hops from an end to a start count.
    reversible : bool
        Whether paths may be drawn end to start.
    origin : (2,) float
        Where the tool is before the first path.
    fast : bool
        Run the loops compiled.

    Returns
    -------
    order : (N,) intp, reverse : (N,) bool
    """
    n = len(pts) // 2
    fn = _funcs(fast)
    src = np.repeat(np.arange(2 * n, dtype=np.int64), nb.shape[1])
    dst = nb.reshape(-1)
    ok = dst >= 0
    if reversible:  # each hop once, whichever end's list it came from
        a, b = np.minimum(src, dst)[ok], np.maximum(src, dst)[ok]
    else:
        ok &= (src & 1 == 1) & (dst & 1 == 0)  # end -> start
        a, b = src[ok], dst[ok]
    key = np.sort(a * (2 * n) + b)  # each hop once: np.unique's result, but its hashing
    first = np.ones(len(key), bool)  # path took 10x a sort here (numpy 2.4)
    first[1:] = key[1:] != key[:-1]
    key = key[first]
    a, b = key // (2 * n), key % (2 * n)
    length = np.hypot(*(pts[a] - pts[b]).T)
    by = np.argsort(length, kind="stable")
    mate = fn["_match"](a[by], b[by], n)

    # string the chains together, nearest free chain end first
    free = np.flatnonzero(mate < 0) if reversible else np.flatnonzero((mate < 0)[0::2]) * 2
    order = np.empty(n, np.intp)
    reverse = np.zeros(n, bool)
    used = np.zeros(n, bool)
    tree = cKDTree(pts[free])
    alive = len(free)
    cur = np.asarray(origin, float)
    k = 0
    mate_l = mate.tolist()
    while k < n:
        if alive < len(free) // 4 and len(free) > 64:
            free = free[~used[free >> 1]]
            tree = cKDTree(pts[free])
        kq = 8
        u = -1
        while u < 0:
            kq = min(kq, len(free))
            _, idx = tree.query(cur, k=kq)
            for c in np.atleast_1d(free[idx]).tolist():
                if not used[c >> 1]:
                    u = c
                    break
            kq *= 4
        while u >= 0:  # walk the chain entered at u
            p = u >> 1
            used[p] = True
            order[k] = p
            reverse[k] = bool(u & 1)
            k += 1
            x = u ^ 1
            u = mate_l[x]
        alive -= 2 if reversible else 1
        cur = pts[x]
    return order, reverse


def best_directions(
    starts: np.ndarray, ends: np.ndarray, order: np.ndarray, origin: np.ndarray, fast: bool = False
) -> np.ndarray:
    """For the fixed ``order``, the direction of every path that minimises pen-up travel.

    ``starts``, ``ends``: (N, 2) float, mm; ``order``: (N,) ints; ``origin``: (2,) float.
    Returns (N,) bool, True where the k-th drawn path runs end to start.
    """
    S = starts[:, 0] + 1j * starts[:, 1]
    E = ends[:, 0] + 1j * ends[:, 1]
    o = complex(origin[0], origin[1])
    return np.asarray(_funcs(fast)["_orient"](np.asarray(order, np.int64), S, E, o), bool)
