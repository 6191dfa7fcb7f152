"""Compiled kernels of the built-in detector's cues (:mod:`engine.textons`,
:mod:`engine.cue_forms`), compiled by numba.

Each computes the same floats, to the last bit, as the numpy expression it replaces, in one
pass without the whole-image temporaries:

- :func:`nearest_centres`: the cluster labels of every pixel. numpy's ``einsum("ij,kj->ik")``
  (float32) sums each dot product in four lanes — lane l takes the terms l, l + 4, l + 8, …
  (the unrolled blocks of 16 last-first) — and adds the lanes as (l0 + l1) + (l2 + l3); the
  kernel sums in that order, so a pixel whose two nearest centres are almost tied gets the
  same one.
- :func:`block_means`: the block-averaged pyramid level, numpy's ``mean(axis=(1, 3))`` of
  the blocks: the block's values summed in raster order, then divided by f².

``nogil``: the cues run on two threads (:func:`engine.cue_forms.pb_tensor`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

LANES = 4  # numpy's x86-64 baseline vector width for float32 (SSE: 4 lanes)


@njit(cache=True, nogil=True)
def _dot_in_lanes(x, i, c, j, lanes):  # pragma: no cover - compiled
    """x[i] · c[j] in float32, summed in numpy einsum's lane order (module docstring);
    ``lanes`` is a (4,) float32 scratch."""
    d = x.shape[1]
    for lane in range(LANES):
        lanes[lane] = np.float32(0.0)
    t = 0
    while d - t >= 4 * LANES:  # einsum's unrolled loop: per lane, the block's last term first
        for block in range(3, -1, -1):
            for lane in range(LANES):
                k = t + block * LANES + lane
                lanes[lane] = x[i, k] * c[j, k] + lanes[lane]
        t += 4 * LANES
    while t < d:  # the rest, four at a time (the missing terms are zeros)
        for lane in range(LANES):
            k = t + lane
            if k < d:
                lanes[lane] = x[i, k] * c[j, k] + lanes[lane]
        t += LANES
    return (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])


@njit(cache=True, nogil=True)
def nearest_centres(x, centres, norms):  # pragma: no cover - compiled
    """Index of the nearest centre of each row: argmin over k of |c_k|² − 2 x·c_k.

    ``x`` (N, D) float32, ``centres`` (K, D) float32, ``norms`` (K,) float32 their squared
    norms (numpy's ``(c * c).sum(axis=1)``); returns (N,) int64, the first of tied minima."""
    n = x.shape[0]
    k = centres.shape[0]
    out = np.empty(n, np.int64)
    lanes = np.empty(LANES, np.float32)
    two = np.float32(2.0)
    for i in range(n):
        best = 0
        best_value = norms[0] - two * _dot_in_lanes(x, i, centres, 0, lanes)
        for j in range(1, k):
            value = norms[j] - two * _dot_in_lanes(x, i, centres, j, lanes)
            if value < best_value:
                best = j
                best_value = value
        out[i] = best
    return out


@njit(cache=True, nogil=True)
def block_means(x, f):  # pragma: no cover - compiled
    """(H, W, C) float32 → (⌈H/f⌉, ⌈W/f⌉, C) float32 means of its f × f blocks, the image
    extended by its last row and column where f does not divide its sides."""
    h, w, c = x.shape
    hh = -(-h // f)
    ww = -(-w // f)
    out = np.empty((hh, ww, c), np.float32)
    count = np.float32(f * f)
    for i in range(hh):
        for j in range(ww):
            for ch in range(c):
                total = x[min(i * f, h - 1), min(j * f, w - 1), ch]
                for a in range(f):
                    y = min(i * f + a, h - 1)
                    for b in range(f):
                        if a == 0 and b == 0:
                            continue
                        total += x[y, min(j * f + b, w - 1), ch]
                out[i, j, ch] = total / count
    return out
