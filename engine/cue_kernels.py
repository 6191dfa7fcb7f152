"""Compiled kernels of the built-in detector's cues (:mod:`engine.textons`,
:mod:`engine.cue_forms`), compiled by numba.

Each computes the same floats, to the last bit, as the numpy expression it replaces, in one
pass without the whole-image temporaries:

- :func:`nearest_centres`: the cluster labels of every pixel. numpy's float32
  ``einsum("ij,kj->ik")`` sums each dot product in four lanes (its x86-64 baseline, SSE, is
  four floats wide): term t goes to lane t mod 4, in the order :func:`einsum_term_order`
  gives, and the lanes are added as (l0 + l1) + (l2 + l3). The kernel sums in that order, so
  a pixel whose two nearest centres are almost tied gets the same one
  (``tests/test_cue_kernels.py`` checks the dot products against einsum bit for bit).
- :func:`block_means`: the block-averaged pyramid level, numpy's ``mean(axis=(1, 3))`` of
  the blocks: the block's values summed in raster order, then divided by f².

``nogil``: the cues run on two threads (:func:`engine.cue_forms.pb_tensor`).
"""

from __future__ import annotations

import numpy as np
from numba import njit


def einsum_term_order(d: int) -> np.ndarray:
    """(d,) int64: the order in which numpy's float32 einsum adds a length-d dot product's
    terms to its four lanes (term t goes to lane t mod 4): within each unrolled block of 16
    the last four first, then the rest in order."""
    order: list[int] = []
    for block in range(d // 16):
        for quarter in (3, 2, 1, 0):
            start = 16 * block + 4 * quarter
            order += range(start, start + 4)
    order += range(16 * (d // 16), d)
    return np.asarray(order, dtype=np.int64)


@njit(cache=True, nogil=True)
def _lane_sums(x, i, centres_t, order, lanes):  # pragma: no cover - compiled
    """Fill ``lanes`` (4, K) with einsum's four partial sums of x[i] · c_k for every centre
    (``centres_t`` (D, K), the centres' transpose), in einsum's order ``order``."""
    lanes[:] = 0.0
    for s in range(order.shape[0]):
        t = order[s]
        lane = t & 3
        value = x[i, t]
        for k in range(centres_t.shape[1]):  # across centres: vectorisable, order kept
            lanes[lane, k] = value * centres_t[t, k] + lanes[lane, k]


@njit(cache=True, nogil=True, inline="always")
def _lanes_total(lanes, k):  # pragma: no cover - compiled
    return (lanes[0, k] + lanes[1, k]) + (lanes[2, k] + lanes[3, k])


@njit(cache=True, nogil=True)
def dot_products(x, centres_t, order):  # pragma: no cover - compiled
    """(N, K) float32 x · c_k, as ``np.einsum("ij,kj->ik", x, centres)`` computes them
    (``centres_t`` (D, K), ``order`` :func:`einsum_term_order` (D))."""
    out = np.empty((x.shape[0], centres_t.shape[1]), np.float32)
    lanes = np.empty((4, centres_t.shape[1]), np.float32)
    for i in range(x.shape[0]):
        _lane_sums(x, i, centres_t, order, lanes)
        for k in range(centres_t.shape[1]):
            out[i, k] = _lanes_total(lanes, k)
    return out


@njit(cache=True, nogil=True)
def nearest_centres(x, centres_t, norms, order):  # pragma: no cover - compiled
    """Index of the nearest centre of each row: argmin over k of |c_k|² − 2 x·c_k.

    ``x`` (N, D) float32, ``centres_t`` (D, K) float32 the centres' transpose, ``norms`` (K,)
    float32 their squared norms (numpy's ``(c * c).sum(axis=1)``), ``order``
    :func:`einsum_term_order` (D); returns (N,) int64, the first of tied minima."""
    k = centres_t.shape[1]
    out = np.empty(x.shape[0], np.int64)
    lanes = np.empty((4, k), np.float32)
    two = np.float32(2.0)
    for i in range(x.shape[0]):
        _lane_sums(x, i, centres_t, order, lanes)
        best = 0
        best_value = norms[0] - two * _lanes_total(lanes, 0)
        for j in range(1, k):
            value = norms[j] - two * _lanes_total(lanes, j)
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
