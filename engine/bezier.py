"""Piecewise cubic Bézier fitting of many polylines at once, within a distance tolerance.

A vectorised form of Schneider's algorithm (Graphics Gems, 1990): each span is fitted with
one cubic by least squares with end tangents estimated from the data, so neighbouring cubics
share their tangent and join smoothly; a span whose points stray more than ``tolerance`` from
the curve is split at its worst point. All spans of all polylines are fitted in the same
numpy pass, round after round. Spans of two points are straight lines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TANGENT_REACH = 3  # points on each side used to estimate a tangent


@dataclass(frozen=True)
class Fit:
    """Fitted segments of C polylines.

    Attributes
    ----------
    seg_offsets : (C + 1,) int64; polyline c's segments are rows seg_offsets[c]:seg_offsets[c+1].
    ctrl : (S, 4, 2) float64 control points P0..P3 (a line has P1 = P0 and P2 = P3).
    is_line : (S,) bool.
    """

    seg_offsets: np.ndarray
    ctrl: np.ndarray
    is_line: np.ndarray


class _Polylines:
    """Per-point lookups shared by every round of fitting."""

    def __init__(self, pts: np.ndarray, offsets: np.ndarray, closed: np.ndarray):
        self.pts = pts
        lengths = np.diff(offsets)
        self.chain_of_point = np.repeat(np.arange(lengths.shape[0]), lengths)
        self.chain_start = offsets[:-1][self.chain_of_point]
        self.chain_len = lengths[self.chain_of_point]
        self.closed = np.asarray(closed, dtype=bool)[self.chain_of_point]
        step = np.r_[0.0, np.hypot(*(pts[1:] - pts[:-1]).T)]
        step[offsets[:-1]] = 0.0
        self.cum = np.cumsum(step)

    def tangents(self, idx: np.ndarray) -> np.ndarray:
        """Unit forward tangent at flat point indices ``idx``, from nearby points."""
        c0 = self.chain_start[idx]
        m = self.chain_len[idx]
        j = idx - c0
        k = TANGENT_REACH
        ring = np.maximum(m - 1, 1)
        closed = self.closed[idx]
        fwd = np.where(closed, (j + k) % ring, np.minimum(j + k, m - 1))
        back = np.where(closed, (j - k) % ring, np.maximum(j - k, 0))
        t = self.pts[c0 + fwd] - self.pts[c0 + back]
        norm = np.hypot(t[:, 0], t[:, 1])
        return t / np.maximum(norm, 1e-12)[:, None]


def _fit_spans(p: _Polylines, s: np.ndarray, e: np.ndarray, tolerance: float):
    """Fit one cubic to each span [s, e] (inclusive point indices).

    Returns control points (n, 4, 2), whether each fit is within tolerance, and the index of
    each span's worst point.
    """
    n = s.shape[0]
    counts = e - s + 1
    span_of = np.repeat(np.arange(n), counts)
    first_row = np.r_[0, np.cumsum(counts)[:-1]]
    idx = s[span_of] + (np.arange(span_of.shape[0]) - first_row[span_of])
    d = p.pts[idx]
    total = np.maximum(p.cum[e] - p.cum[s], 1e-12)
    u = (p.cum[idx] - p.cum[s][span_of]) / total[span_of]
    p0, p3 = p.pts[s], p.pts[e]
    t1 = p.tangents(s)
    t2 = -p.tangents(e)
    mu = 1.0 - u
    b0, b1, b2, b3 = mu**3, 3 * u * mu**2, 3 * u**2 * mu, u**3
    a1 = t1[span_of] * b1[:, None]
    a2 = t2[span_of] * b2[:, None]
    tmp = d - (p0[span_of] * (b0 + b1)[:, None] + p3[span_of] * (b2 + b3)[:, None])

    def total_of(x):
        return np.add.reduceat(x, first_row)

    c00 = total_of((a1 * a1).sum(1))
    c01 = total_of((a1 * a2).sum(1))
    c11 = total_of((a2 * a2).sum(1))
    x0 = total_of((a1 * tmp).sum(1))
    x1 = total_of((a2 * tmp).sum(1))
    det = c00 * c11 - c01 * c01
    safe = np.abs(det) > 1e-12
    alpha1 = np.where(safe, (x0 * c11 - x1 * c01) / np.where(safe, det, 1.0), 0.0)
    alpha2 = np.where(safe, (c00 * x1 - c01 * x0) / np.where(safe, det, 1.0), 0.0)
    chord = np.hypot(*(p3 - p0).T)
    # Schneider's fallback when the solve degenerates or points the handles backwards.
    bad = (alpha1 < 1e-6 * chord) | (alpha2 < 1e-6 * chord) | ~safe
    alpha1 = np.where(bad, chord / 3.0, alpha1)
    alpha2 = np.where(bad, chord / 3.0, alpha2)
    p1 = p0 + t1 * alpha1[:, None]
    p2 = p3 + t2 * alpha2[:, None]
    curve = (
        p0[span_of] * b0[:, None]
        + p1[span_of] * b1[:, None]
        + p2[span_of] * b2[:, None]
        + p3[span_of] * b3[:, None]
    )
    err = ((curve - d) ** 2).sum(1)
    worst = np.maximum.reduceat(err, first_row)
    # First row of each span reaching its maximum error: the split point.
    is_worst = err == worst[span_of]
    is_worst &= (idx != s[span_of]) & (idx != e[span_of])
    split = np.full(n, -1, dtype=np.int64)
    rows = np.flatnonzero(is_worst)
    split[span_of[rows[::-1]]] = idx[rows[::-1]]
    ctrl = np.stack([p0, p1, p2, p3], axis=1)
    return ctrl, worst <= tolerance * tolerance, split


def fit_polylines(
    pts: np.ndarray,
    offsets: np.ndarray,
    closed: np.ndarray,
    tolerance: float = 0.75,
    straight: np.ndarray | None = None,
) -> Fit:
    """Fit cubic Béziers to the polylines ``pts[offsets[c]:offsets[c+1]]``.

    ``pts`` is (P, 2) float64; a closed polyline repeats its first point last (``closed[c]``).
    Every point lies within ``tolerance`` (units of ``pts``) of its segment at its
    chord-length parameter, so the curve never strays further from the data than that.
    Polylines flagged in ``straight`` (C,) bool are kept as they are: one line per step.
    """
    pts = np.asarray(pts, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.int64)
    closed = np.asarray(closed, dtype=bool)
    n_chains = offsets.shape[0] - 1
    poly = _Polylines(pts, offsets, closed)
    lengths = np.diff(offsets)
    straight = np.zeros(n_chains, bool) if straight is None else np.asarray(straight, bool)
    first, last = offsets[:-1], offsets[1:] - 1
    split_loop = closed & (lengths >= 4) & ~straight
    mid = first + lengths // 2
    fit = ~split_loop & ~straight
    step_start = np.flatnonzero(straight[poly.chain_of_point])
    step_start = step_start[~np.isin(step_start, last)]
    s = np.concatenate([first[fit], first[split_loop], mid[split_loop], step_start])
    e = np.concatenate([last[fit], mid[split_loop], last[split_loop], step_start + 1])
    keep = e > s
    s, e = s[keep], e[keep]

    out_s, out_ctrl, out_line = [], [], []
    while s.size:
        is_line = e - s <= 1
        ctrl, ok, split = _fit_spans(poly, s, e, tolerance)
        line_ctrl = np.stack([pts[s], pts[s], pts[e], pts[e]], axis=1)
        ctrl = np.where(is_line[:, None, None], line_ctrl, ctrl)
        accept = ok | is_line | (split < 0)
        out_s.append(s[accept])
        out_ctrl.append(ctrl[accept])
        out_line.append(is_line[accept])
        rs, re, rm = s[~accept], e[~accept], split[~accept]
        s = np.concatenate([rs, rm])
        e = np.concatenate([rm, re])

    if out_s:
        s_all = np.concatenate(out_s)
        ctrl_all = np.concatenate(out_ctrl)
        line_all = np.concatenate(out_line)
    else:
        s_all = np.zeros(0, np.int64)
        ctrl_all = np.zeros((0, 4, 2))
        line_all = np.zeros(0, bool)
    order = np.argsort(s_all, kind="stable")
    s_all, ctrl_all, line_all = s_all[order], ctrl_all[order], line_all[order]
    seg_chain = poly.chain_of_point[s_all] if s_all.size else s_all
    seg_offsets = np.searchsorted(seg_chain, np.arange(n_chains + 1)).astype(np.int64)
    return Fit(seg_offsets=seg_offsets, ctrl=ctrl_all, is_line=line_all)
