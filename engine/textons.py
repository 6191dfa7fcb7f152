"""Pixel clusters for the edge detector's texture and colour cues (:mod:`engine.cue_forms`):
a small fixed filter bank, and k-means with k-means++ seeding from a fixed-seed generator, fitted
on an evenly strided sample of pixels so that the same image gives the same clusters anywhere."""

from __future__ import annotations

import cv2
import numpy as np

from engine.cue_kernels import einsum_term_order, nearest_centres


def cluster_pixels(features: np.ndarray, k: int, max_samples: int = 20000) -> np.ndarray:
    """(H, W) int32 cluster of each pixel of a feature image (H, W, D): k-means on an evenly
    strided sample of its pixels (deterministic), then every pixel's nearest centre."""
    flat = features.reshape(-1, features.shape[2])
    step = max(1, len(flat) // max_samples)
    return _nearest(flat, kmeans(flat[::step], k)).reshape(features.shape[:2]).astype(np.int32)


def texton_filter_bank(lightness: np.ndarray) -> np.ndarray:
    """(H, W) lightness in [0, 1] → (H, W, 10) float32 responses.

    First and second Gaussian derivatives (x, y, xx, yy, xy) at σ = 1 and 2, scale-normalised:
    a small, fixed, oriented bank in the spirit of the Leung–Malik bank Pb's textons use.
    """
    out = []
    for sigma in (1.0, 2.0):
        r = int(np.ceil(3.0 * sigma))
        x = np.arange(-r, r + 1, dtype=np.float64)
        g = np.exp(-0.5 * (x / sigma) ** 2)
        g /= g.sum()
        d1 = (-x / sigma**2 * g * sigma).astype(np.float32)
        d2 = ((x**2 / sigma**4 - 1 / sigma**2) * g * sigma**2).astype(np.float32)
        g = g.astype(np.float32)
        f = lightness.astype(np.float32)
        gx = cv2.sepFilter2D(f, cv2.CV_32F, d1, g)
        out += [
            gx,
            cv2.sepFilter2D(f, cv2.CV_32F, g, d1),
            cv2.sepFilter2D(f, cv2.CV_32F, d2, g),
            cv2.sepFilter2D(f, cv2.CV_32F, g, d2),
            cv2.sepFilter2D(gx, cv2.CV_32F, g, d1) * np.float32(sigma),
        ]
    return np.stack(out, axis=2)


def kmeans(samples: np.ndarray, k: int, iterations: int = 10, seed: int = 0) -> np.ndarray:
    """Lloyd's k-means with k-means++ seeding from a fixed-seed generator: (k, D) centres."""
    rng = np.random.default_rng(seed)
    x = samples.astype(np.float64)
    centres = np.empty((k, x.shape[1]))
    centres[0] = x[rng.integers(len(x))]
    d2 = ((x - centres[0]) ** 2).sum(axis=1)
    for j in range(1, k):
        total = d2.sum()
        pick = rng.choice(len(x), p=d2 / total) if total > 0 else rng.integers(len(x))
        centres[j] = x[pick]
        d2 = np.minimum(d2, ((x - centres[j]) ** 2).sum(axis=1))
    for _ in range(iterations):
        assign = _nearest(x, centres)
        counts = np.bincount(assign, minlength=k)
        moved = counts > 0
        for dim in range(x.shape[1]):
            sums = np.bincount(assign, weights=x[:, dim], minlength=k)
            centres[moved, dim] = sums[moved] / counts[moved]
    return centres


def _nearest(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Index of the nearest centre of each row of ``x`` (N, D), (N,) int64.

    In float32, as numpy's ``einsum`` sums the dot products (:mod:`engine.cue_kernels`), one
    compiled pass; not a matrix product: BLAS's thread pool spins badly on a busy 2-core box.
    """
    c = np.ascontiguousarray(centres, dtype=np.float32)
    rows = np.ascontiguousarray(x, dtype=np.float32)
    order = einsum_term_order(c.shape[1])
    return nearest_centres(rows, np.ascontiguousarray(c.T), (c * c).sum(axis=1), order)


def texton_map(lightness: np.ndarray, k: int, max_samples: int = 20000) -> np.ndarray:
    """(H, W) int32 texton label of each pixel, from k-means on the filter-bank responses.

    Centres are fitted on an evenly strided sample of pixels (:func:`cluster_pixels`).
    """
    return cluster_pixels(texton_filter_bank(lightness), k, max_samples)
