"""Compiled kernels of palette painting: colour choice along brush rows by dynamic programming.

Cached with ``njit(cache=True)`` like the engine's other kernels (see
``engine.jit_cache``): compiled on a machine's first run, loaded from the cache after.

Colours are sRGB 0-255 as float64. A cell of a row shows ``under + a * (paint - under)``: a
mark covering the fraction ``a`` of the row's band, the rest showing what is underneath, which
a viewer at a metre sees mixed (the row pitch is below the eye's blur).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _mix(t0, t1, t2, u0, u1, u2, c0, c1, c2, a_min, stripe):  # pragma: no cover - compiled
    """Best coverage in [a_min, 1] of paint c over u for wanted t, and its cost: the squared
    error of the mixed colour plus ``stripe`` * sin(pi a)^2 * |c - u|^2, the part of the
    row pattern that survives the viewer's blur (its fundamental's power). The least-squares
    coverage and the two ends of the range are tried."""
    d0, d1, d2 = c0 - u0, c1 - u1, c2 - u2
    dd = d0 * d0 + d1 * d1 + d2 * d2
    if dd < 1e-9:
        return 1.0, (u0 - t0) ** 2 + (u1 - t1) ** 2 + (u2 - t2) ** 2
    a_ls = ((t0 - u0) * d0 + (t1 - u1) * d1 + (t2 - u2) * d2) / dd
    a_ls = min(max(a_ls, a_min), 1.0)
    best_a, best = 1.0, 1e300
    for q in range(3):
        a = a_ls if q == 0 else (a_min if q == 1 else 1.0)
        sn = np.sin(np.pi * a)
        e = (u0 + a * d0 - t0) ** 2 + (u1 + a * d1 - t1) ** 2 + (u2 + a * d2 - t2) ** 2
        e += stripe * sn * sn * dd
        if e < best:
            best, best_a = e, a
    return best_a, best


@njit(cache=True)
def _viterbi(cost, switch_cost):  # pragma: no cover - compiled
    """Labels (n,) minimising sum cost[j, label_j] + switch_cost per start of a paint run.

    cost: (n, S) float64; state 0 is bare (starting it is free), states 1.. are paints.
    """
    n, S = cost.shape
    acc = np.empty((n, S))
    back = np.zeros((n, S), np.int64)
    for s in range(S):
        acc[0, s] = cost[0, s] + (switch_cost if s > 0 else 0.0)
    for j in range(1, n):
        bi = 0
        for s in range(1, S):
            if acc[j - 1, s] < acc[j - 1, bi]:
                bi = s
        for s in range(S):
            stay = acc[j - 1, s]
            enter = acc[j - 1, bi] + (switch_cost if s > 0 else 0.0)
            if stay <= enter:
                acc[j, s] = stay + cost[j, s]
                back[j, s] = s
            else:
                acc[j, s] = enter + cost[j, s]
                back[j, s] = bi
    out = np.empty(n, np.int64)
    s = 0
    for k in range(1, S):
        if acc[n - 1, k] < acc[n - 1, s]:
            s = k
    for j in range(n - 1, -1, -1):
        out[j] = s
        s = back[j, s]
    return out


@njit(cache=True)
def base_rows(
    target,
    rows_per_cell,
    cols_per_cell,
    paper,
    base,
    top,
    a_min_top,
    switch_cost,
    paint_cost,
    top_paint_cost,
    stripe,
    vertical_cost,
):  # pragma: no cover - compiled
    """Under-colours for a coarse layer of wide marks, one per block of the fine grid.

    target: (R, C, 3) wanted colour of the fine cells; a coarse cell covers rows_per_cell x
    cols_per_cell fine cells; paper: (3,); base: (KB, 3) colours a coarse cell may take (besides
    bare paper); top: (KT, 3) colours the fine layer will mix over it with coverage >= a_min_top.
    A coarse cell's cost for an under-colour is the sum over its fine cells of the best error
    the fine layer can reach over it (``top_paint_cost`` added per fine cell it paints), plus
    ``paint_cost`` if it is painted; each coarse row is labelled by :func:`_viterbi`.
    Returns (RB, CB) int64: -1 bare, else index into base.
    """
    R, C, _ = target.shape
    RB = (R + rows_per_cell - 1) // rows_per_cell
    CB = (C + cols_per_cell - 1) // cols_per_cell
    KB, KT = base.shape[0], top.shape[0]
    out = np.empty((RB, CB), np.int64)
    for I in range(RB):
        cost = np.zeros((CB, KB + 1))
        for J in range(CB):
            for i in range(I * rows_per_cell, min(R, (I + 1) * rows_per_cell)):
                for j in range(J * cols_per_cell, min(C, (J + 1) * cols_per_cell)):
                    t0, t1, t2 = target[i, j, 0], target[i, j, 1], target[i, j, 2]
                    for b in range(KB + 1):
                        if b == 0:
                            u0, u1, u2 = paper[0], paper[1], paper[2]
                        else:
                            u0, u1, u2 = base[b - 1, 0], base[b - 1, 1], base[b - 1, 2]
                        best = (u0 - t0) ** 2 + (u1 - t1) ** 2 + (u2 - t2) ** 2
                        for k in range(KT):
                            c0, c1, c2 = top[k, 0], top[k, 1], top[k, 2]
                            _, e = _mix(t0, t1, t2, u0, u1, u2, c0, c1, c2, a_min_top, stripe)
                            best = min(best, e + top_paint_cost)
                        cost[J, b] += best
            for b in range(1, KB + 1):
                cost[J, b] += paint_cost
                if I > 0 and out[I - 1, J] != b - 1:
                    cost[J, b] += vertical_cost
        out[I] = _viterbi(cost, switch_cost) - 1
    return out


@njit(cache=True)
def top_rows(
    target,
    under,
    colours,
    a_min,
    stripe,
    switch_cost,
    paint_cost,
    vertical_cost,
    diffusion,
    smooth_passes,
):  # pragma: no cover - compiled
    """Paint colour and coverage of each fine cell over ``under``, row by row.

    target, under: (R, C, 3); colours: (K, 3); a_min, stripe: as for :func:`_mix`. Each row is
    labelled by :func:`_viterbi` on its cells' best mixing costs, plus ``paint_cost`` for each
    painted cell and ``vertical_cost`` for a colour other than the cell's above (colours that
    agree from row to row read as one area and join into long strokes). Coverage is smoothed
    along each run (``smooth_passes`` of 1/4, 1/2, 1/4): the brush's width is its Z depth, and
    a Z that jitters cell to cell slows the machine down. The error a row leaves (wanted minus
    shown) is carried, times ``diffusion`` and spread 1/4, 1/2, 1/4, into the next row.
    Returns label (R, C) int64 (-1 bare, else index into colours) and coverage (R, C) float64.
    """
    R, C, _ = target.shape
    K = colours.shape[0]
    label = np.full((R, C), -1, np.int64)
    cover = np.zeros((R, C))
    carry = np.zeros((C, 3))
    cost = np.empty((C, K + 1))
    amix = np.empty((C, K + 1))
    t = np.empty((C, 3))
    for i in range(R):
        for j in range(C):
            for c in range(3):
                t[j, c] = min(max(target[i, j, c] + carry[j, c], -32.0), 287.0)
            u0, u1, u2 = under[i, j, 0], under[i, j, 1], under[i, j, 2]
            cost[j, 0] = (u0 - t[j, 0]) ** 2 + (u1 - t[j, 1]) ** 2 + (u2 - t[j, 2]) ** 2
            amix[j, 0] = 0.0
            for k in range(K):
                c0, c1, c2 = colours[k, 0], colours[k, 1], colours[k, 2]
                a, e = _mix(t[j, 0], t[j, 1], t[j, 2], u0, u1, u2, c0, c1, c2, a_min, stripe)
                cost[j, k + 1] = e + paint_cost
                amix[j, k + 1] = a
        if i > 0:
            for j in range(C):
                for k in range(K):
                    if label[i - 1, j] != k:
                        cost[j, k + 1] += vertical_cost
        lab = _viterbi(cost, switch_cost)
        a_row = np.empty(C)
        for j in range(C):
            a_row[j] = amix[j, lab[j]]
        _smooth_runs(lab, a_row, a_min, smooth_passes)
        err = np.empty((C, 3))
        for j in range(C):
            s = lab[j]
            a = a_row[j]
            label[i, j] = s - 1
            cover[i, j] = a
            for c in range(3):
                shown = under[i, j, c] + (
                    a * (colours[s - 1, c] - under[i, j, c]) if s > 0 else 0.0
                )
                err[j, c] = t[j, c] - shown
        for j in range(C):
            for c in range(3):
                left = err[j - 1, c] if j > 0 else err[j, c]
                right = err[j + 1, c] if j + 1 < C else err[j, c]
                carry[j, c] = diffusion * (0.25 * left + 0.5 * err[j, c] + 0.25 * right)
    return label, cover


@njit(cache=True)
def _smooth_runs(lab, a, a_min, passes):  # pragma: no cover - compiled
    """Smooth ``a`` (C,) in place within each run of equal ``lab``, 1/4-1/2-1/4 per pass."""
    C = len(a)
    tmp = np.empty(C)
    for _ in range(passes):
        for j in range(C):
            left = a[j - 1] if j > 0 and lab[j - 1] == lab[j] else a[j]
            right = a[j + 1] if j + 1 < C and lab[j + 1] == lab[j] else a[j]
            tmp[j] = 0.25 * left + 0.5 * a[j] + 0.25 * right
        for j in range(C):
            a[j] = min(max(tmp[j], a_min), 1.0) if lab[j] > 0 else 0.0
