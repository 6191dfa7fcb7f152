"""Which colours of one image meet: pointwise mutual information of nearby colour clusters.

A boundary is where two colours meet that rarely meet elsewhere in the picture (Isola, Zoran,
Krishnan, Adelson, "Crisp boundary detection using pointwise mutual information", ECCV 2014).
Inside a textured or shaded region the same few colours sit side by side everywhere, so their
pairs are common; across an object's edge the pair is rare. With the image's pixels sorted
into k colour clusters, PMI(a, b) = log P(a, b) − log P(a) − log P(b), where P(a, b) is the
probability that a pixel of cluster a has one of cluster b at a Gaussian-distributed offset
(σ = ``pair_sigma`` px) and P(a) the share of cluster a.

:func:`pmi_matrix` turns a cluster image into that (k, k) matrix, centred so that it acts
as a distance on histogram differences: for two half-discs' cluster histograms L and R,
½ (L − R)ᵀ PMI (L − R) is the mean PMI of the pairs within each half minus that of the pairs
across, so a pair across the boundary that is rare scores high. Only the
component of M orthogonal to the all-ones vector matters (L − R sums to zero): centring
removes the rest. :mod:`engine.edges` turns it into an oriented gradient.

The sums are float64 in numpy's own loops (no BLAS, whose kernels differ between machines).
"""

from __future__ import annotations

import cv2
import numpy as np

CELL = 4  # px: the grid the pairs are counted on (see pair_probabilities)
EPS = 1e-6  # floor of P(a, b): two clusters that never meet are log(1e-6) apart, not −∞


def pair_probabilities(labels: np.ndarray, k: int, pair_sigma: float) -> np.ndarray:
    """(k, k) float64 joint probability P(a, b) of the clusters of a pixel and of a pixel at a
    Gaussian offset (σ ``pair_sigma`` px), symmetric, summing to 1.

    ``labels``: (H, W) int cluster of each pixel, in [0, k). The pairs are counted on a grid
    of f × f px cells (f = :data:`CELL`, at most σ/4): per-cell counts of each cluster,
    blurred at σ/f — the offsets are much longer than a cell, and it is f⁴ times cheaper.
    """
    labels = np.asarray(labels)
    h, w = labels.shape
    f = max(1, min(CELL, int(pair_sigma // 4)))
    hh, ww = -(-h // f), -(-w // f)
    padded = np.full((hh * f, ww * f), -1, np.int64)  # −1: no pixel, counts nowhere
    padded[:h, :w] = labels
    cells = (np.arange(hh * f)[:, None] // f) * ww + np.arange(ww * f)[None, :] // f
    keep = padded >= 0
    counts = np.bincount(cells[keep] * k + padded[keep], minlength=hh * ww * k).reshape(hh, ww, k)
    sigma = pair_sigma / f
    r = int(np.ceil(3.0 * sigma))
    x = np.arange(-r, r + 1, dtype=np.float64)
    g = np.exp(-0.5 * (x / sigma) ** 2)
    g /= g.sum()
    g32 = g.astype(np.float32)
    counts = counts.astype(np.float32)
    near = cv2.sepFilter2D(counts, cv2.CV_32F, g32, g32, borderType=cv2.BORDER_CONSTANT)
    near = near.reshape(counts.shape).astype(np.float64)
    joint = np.einsum("ija,ijb->ab", counts.astype(np.float64), near)
    joint = 0.5 * (joint + joint.T)
    return joint / max(float(joint.sum()), 1e-300)


def pmi_matrix(labels: np.ndarray, k: int, pair_sigma: float) -> np.ndarray:
    """(k, k) float32 centred PMI of the clusters in ``labels`` (see the module docstring):
    J PMI J with J = I − 11ᵀ/k, so that Δhᵀ M Δh, for a difference Δh of two cluster
    histograms, grows with how rarely the two sides' colours meet."""
    joint = pair_probabilities(labels, k, pair_sigma)
    logp = np.log(joint.sum(axis=1) + EPS)
    pmi = np.log(joint + EPS) - logp[:, None] - logp[None, :]
    # J PMI J written out (no BLAS: its kernels differ between machines)
    pmi = pmi - pmi.mean(axis=1, keepdims=True)
    pmi = pmi - pmi.mean(axis=0, keepdims=True)
    return pmi.astype(np.float32)
