"""What both searches share: the tolerance on gains, the kick tournament, the seeded random
generator numba compiles, the journal of moves a rejected kick is undone from, the queue of
items to search from, and the swap at the heart of every reversal."""

from __future__ import annotations

import numpy as np

EPS = 1e-9  # mm: a move must gain more than this (rounding never makes a cycle of moves)
KICK_TOURNEY = 3  # random hops drawn per kick; the kick goes to the longest


def seed_state(seed):
    """The xorshift64 state of :func:`_randint` for ``seed``: (1,) uint64."""
    return np.array([seed * 2654435761 + 88172645463325252], np.uint64)


def _randint(state, lo, hi):
    """A xorshift64 draw in [lo, hi): a generator numba compiles, seeded by the caller."""
    x = state[0]
    x ^= x << np.uint64(13)
    x ^= x >> np.uint64(7)
    x ^= x << np.uint64(17)
    state[0] = x
    return lo + np.int64(x % np.uint64(hi - lo))


def log_move(journal, jlen, kind, a, b, c, f):
    """Note a move for undoing; ``jlen[0] < 0``: not noting; past the end: overflowed."""
    k = jlen[0]
    if k < 0:
        return
    if k >= len(journal):
        jlen[0] = len(journal) + 1
        return
    journal[k, 0] = kind
    journal[k, 1] = a
    journal[k, 2] = b
    journal[k, 3] = c
    journal[k, 4] = f
    jlen[0] = k + 1


def _push(queue, qlen, queued, p):
    """Queue item p unless it is queued already; returns the new queue length."""
    if not queued[p]:
        queued[p] = True
        queue[qlen] = p
        qlen += 1
    return qlen


def _pop(queue, qlen, queued):
    """Take the last queued item off the queue; returns (item, new queue length)."""
    qlen -= 1
    p = queue[qlen]
    queued[p] = False
    return p, qlen


def _clear(queue, qlen, queued):
    """Empty the queue of its ``qlen`` items; returns 0, the new length."""
    while qlen > 0:
        qlen -= 1
        queued[queue[qlen]] = False
    return qlen


def _swap_flipped(t, pos, i, j):
    """Swap the items at positions i and j, flipping both (one step of a reversal)."""
    a = t[i]
    b = t[j]
    t[i] = b ^ 1
    t[j] = a ^ 1
    pos[b >> 1] = i
    pos[a >> 1] = j
