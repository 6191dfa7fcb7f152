"""K-means with K = 2 on edge strengths (seed 000, Split → Paint; Merge)."""

from __future__ import annotations

import numpy as np


def two_means(values: np.ndarray, max_iter: int = 100) -> np.ndarray:
    """Split 1-D ``values`` (n,) into a low and a high cluster; returns (n,) bool "high".

    Deterministic initialisation: the centroids start at the minimum and the maximum. Lloyd
    iterations in one dimension reduce to moving a threshold to the centroids' midpoint. When
    every value is the same there is one cluster: all are "high" and all are "low" (callers
    take every candidate).
    """
    v = np.asarray(values, dtype=np.float64)
    if v.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:
        return np.ones(v.shape[0], dtype=bool)
    high = v > 0.5 * (lo + hi)
    for _ in range(max_iter):
        c_lo = float(v[~high].mean())
        c_hi = float(v[high].mean())
        nxt = v > 0.5 * (c_lo + c_hi)
        if np.array_equal(nxt, high) or nxt.all() or not nxt.any():
            break
        high = nxt
    return high


def low_cluster(values: np.ndarray) -> np.ndarray:
    """(n,) bool: members of the low cluster (everything when all values are equal)."""
    high = two_means(values)
    if high.all():
        return np.ones_like(high)
    return ~high
