"""Curved gradient fills: a linear gradient's colours refitted as evenly spaced stops.

A shading that bends along its direction (light falling off across a petal) is not a line:
:func:`curve_fills` refits a gradient's colours as evenly spaced stops (what SVG interpolates
linearly between) by least squares to the region's pixels, and keeps them where that removes
at least :data:`CURVE_MIN_GAIN` squared levels per pixel more than the two-stop line. A curve
need not run along the line's direction (the light across a fan of fibres varies most across
the fibres, not along the mean slope), so it is fitted along :data:`CURVE_DIRECTIONS`
directions evenly spaced over half a turn from the line's, and the one that fits best is drawn;
its stops are at least :data:`STOP_SPACING` px apart along it, at most :data:`CURVE_STOPS`.
The straight gradients it starts from are :func:`engine.gradients.fit_linear_fills`'.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from engine.gradients import REACH, LinearFills

# a curved gradient's stops (evenly spaced, ends included) at most, and the gain over the
# straight one its extra stops must bring, squared RGB levels per pixel
CURVE_STOPS = 17
CURVE_MIN_GAIN = 1.0
# px along a curved gradient between its stops at least: closer stops would draw the pixels'
# noise as stripes and cost bytes for it
STOP_SPACING = 2.0
# directions a curve is fitted along, evenly spaced over half a turn from the line's
CURVE_DIRECTIONS = 12
# the stops' least-squares fit is pulled this little (a share of a stop's pixel weight) to a
# straight course, so a stop few pixels reach follows its neighbours instead of their noise
CURVE_SMOOTHING = 1e-3
# pixels of a region (about) its curve's directions are judged on: the best direction of a
# large region is as clear from a sample, and the stops are then fitted to all its pixels
CURVE_SAMPLE = 512


@njit(cache=True)
def _pixels_by_gradient(labels, paint, g):  # pragma: no cover - compiled
    # the pixels (flat ids, raster order) of each gradient's region together, their offsets,
    # and per gradient Σx, Σy, Σxx, Σxy, Σyy of the pixel centres
    h, w = labels.shape
    offsets = np.zeros(g + 1, np.int64)
    for i in range(h):
        for j in range(w):
            k = paint[labels[i, j]]
            if k >= 0:
                offsets[k + 1] += 1
    for k in range(g):
        offsets[k + 1] += offsets[k]
    order = np.empty(offsets[g], np.int64)
    at = offsets[:-1].copy()
    mom = np.zeros((g, 5))
    for i in range(h):
        y = i + 0.5
        for j in range(w):
            k = paint[labels[i, j]]
            if k < 0:
                continue
            order[at[k]] = i * w + j
            at[k] += 1
            x = j + 0.5
            mom[k, 0] += x
            mom[k, 1] += y
            mom[k, 2] += x * x
            mom[k, 3] += x * y
            mom[k, 4] += y * y
    return order, offsets, mom


@njit(cache=True)
def _accumulate(image, width, order, lo, hi, step, coef, n_stops, dirs, acc):
    # pragma: no cover - compiled
    # over every step-th pixel of order[lo:hi], for each direction d in dirs: the hat weights'
    # AᵀA (its diagonal, the one above) and Aᵀc per channel, acc[d, stop] = (diag, upper, c0..2)
    for p in range(lo, hi, step):
        q = order[p]
        i = q // width
        x = q - i * width + 0.5
        y = i + 0.5
        v0, v1, v2 = float(image[q, 0]), float(image[q, 1]), float(image[q, 2])
        for d in dirs:
            last = n_stops[d] - 1
            t = coef[d, 0] * x + coef[d, 1] * y + coef[d, 2]
            u = min(1.0, max(0.0, t)) * last
            a = min(int(u), last - 1)
            f = u - a
            e = 1.0 - f
            row, nxt = acc[d, a], acc[d, a + 1]
            row[0] += e * e
            row[1] += e * f
            row[2] += e * v0
            row[3] += e * v1
            row[4] += e * v2
            nxt[0] += f * f
            nxt[2] += f * v0
            nxt[3] += f * v1
            nxt[4] += f * v2


_SECOND = np.array([1.0, -2.0, 1.0])  # a second difference's weights


@njit(cache=True)
def _solve(acc, n, smoothing, a, x):  # pragma: no cover - compiled
    # the n stop colours x (n, 3) that fit the sums acc (n, 5) by least squares, pulled by
    # ``smoothing`` times a stop's mean pixel weight towards zero second differences and, a
    # thousandth of that, towards the mean colour (so stops no pixel reaches follow the others)
    weight = 0.0
    mean = np.zeros(3)
    for s in range(n):
        weight += acc[s, 0] + 2.0 * acc[s, 1]
        for c in range(3):
            mean[c] += acc[s, 2 + c]
    for c in range(3):
        mean[c] /= max(weight, 1e-12)
    mu = smoothing * max(weight, 1.0) / n
    a[:n, :n] = 0.0
    for r in range(n):
        a[r, r] = acc[r, 0] + 1e-3 * mu
        if r < n - 1:
            a[r, r + 1] = acc[r, 1]
            a[r + 1, r] = acc[r, 1]
        for c in range(3):
            x[r, c] = acc[r, 2 + c] + 1e-3 * mu * mean[c]
    for r in range(1, n - 1):  # μ · DᵀD, D the second differences
        for p in range(3):
            for q in range(3):
                a[r - 1 + p, r - 1 + q] += mu * _SECOND[p] * _SECOND[q]
    # Cholesky in place (lower triangle), then forward and back substitution
    for r in range(n):
        v = a[r, r]
        for q in range(r):
            v -= a[r, q] * a[r, q]
        a[r, r] = np.sqrt(max(v, 1e-300))
        for p in range(r + 1, n):
            v = a[p, r]
            for q in range(r):
                v -= a[p, q] * a[r, q]
            a[p, r] = v / a[r, r]
    for c in range(3):
        for r in range(n):
            v = x[r, c]
            for q in range(r):
                v -= a[r, q] * x[q, c]
            x[r, c] = v / a[r, r]
        for r in range(n - 1, -1, -1):
            v = x[r, c]
            for q in range(r + 1, n):
                v -= a[q, r] * x[q, c]
            x[r, c] = v / a[r, r]


@njit(cache=True)
def _sse(acc, x, n):  # pragma: no cover - compiled
    """Squared error (channels summed) of stop colours x (n, 3) on the pixels of the sums acc
    (n, 5), less their Σc² (the same for any stops)."""
    out = 0.0
    for s in range(n):
        for c in range(3):
            out += acc[s, 0] * x[s, c] * x[s, c] - 2.0 * x[s, c] * acc[s, 2 + c]
            if s < n - 1:
                out += 2.0 * acc[s, 1] * x[s, c] * x[s + 1, c]
    return out


@njit(cache=True)
def _fit_curves(image, width, order, offsets, coef, n_stops, line, sample, smoothing):
    # pragma: no cover - compiled
    # per gradient k: the direction d whose fitted stops have the least error on a sample of
    # at most about ``sample`` of its pixels, then on all of them its stops (rounded) and
    # squared error, and the error of the line's colours ``line[k]`` at candidate 0's stops
    g, n_dir = n_stops.shape
    s_max = line.shape[1]
    acc = np.zeros((n_dir, s_max, 5))
    x = np.zeros((s_max, 3))
    a = np.zeros((s_max, s_max))
    best = np.zeros(g, np.int64)
    stops = np.zeros((g, s_max, 3))
    sse_curve = np.zeros(g)
    sse_line = np.zeros(g)
    every = np.arange(n_dir)
    for k in range(g):
        lo, hi = offsets[k], offsets[k + 1]
        acc[:] = 0.0
        step = max(1, (hi - lo) // sample)
        _accumulate(image, width, order, lo, hi, step, coef[k], n_stops[k], every, acc)
        top = np.inf
        for d in range(n_dir):
            _solve(acc[d], n_stops[k, d], smoothing, a, x)
            e = _sse(acc[d], x, n_stops[k, d])
            if e < top:
                top, best[k] = e, d
        b = best[k]
        n = n_stops[k, b]
        acc[:] = 0.0
        dirs = np.array([0, b]) if b != 0 else np.array([0])
        _accumulate(image, width, order, lo, hi, 1, coef[k], n_stops[k], dirs, acc)
        _solve(acc[b], n, smoothing, a, x)
        for s in range(n):
            for c in range(3):
                stops[k, s, c] = min(255.0, max(0.0, np.rint(x[s, c])))
        sse_curve[k] = _sse(acc[b], stops[k], n)
        sse_line[k] = _sse(acc[0], line[k], n_stops[k, 0])
    return best, stops, sse_curve, sse_line


def _candidates(
    fills: LinearFills,
    centre: np.ndarray,
    cov: np.ndarray,
    n_dir: int,
    max_stops: int,
    spacing: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Every gradient's candidate curves: (G, D, 4) ends x1 y1 x2 y2 px, the line's own first,
    the others turned by k/D of half a turn about the region's centroid (``centre`` (G, 2),
    its pixels' position covariance ``cov`` (G, 2, 2)), each reaching
    :data:`engine.gradients.REACH` standard deviations of the pixels either way; (G, D) int64
    their stops, ``spacing`` px apart or more, 3 to ``max_stops``."""
    d = fills.end - fills.start
    base = np.arctan2(d[:, 1], d[:, 0])
    theta = base[:, None] + np.pi * np.arange(n_dir)[None, :] / n_dir
    u = np.stack([np.cos(theta), np.sin(theta)], -1)  # (G, D, 2)
    var = np.einsum("gdi,gij,gdj->gd", u, cov, u)
    half = REACH * np.sqrt(np.maximum(var, 0.0))
    c = centre[:, None, :]
    ends = np.concatenate([c - u * half[..., None], c + u * half[..., None]], -1)
    ends[:, 0] = np.c_[fills.start, fills.end]
    length = np.linalg.norm(ends[..., 2:] - ends[..., :2], axis=-1)
    n_stops = np.clip(1 + np.floor(length / spacing), 3, max(int(max_stops), 3))
    return ends, n_stops.astype(np.int64)


def _projection(ends: np.ndarray) -> np.ndarray:
    """(..., 3) the offset along each gradient as an affine map of the point: t(x, y) =
    c0 x + c1 y + c2, 0 at its start and 1 at its end (``ends`` (..., 4) x1 y1 x2 y2)."""
    dx, dy = ends[..., 2] - ends[..., 0], ends[..., 3] - ends[..., 1]
    norm = np.maximum(dx * dx + dy * dy, 1e-12)
    c0, c1 = dx / norm, dy / norm
    return np.ascontiguousarray(np.stack([c0, c1, -(c0 * ends[..., 0] + c1 * ends[..., 1])], -1))


def curve_fills(
    image: np.ndarray,
    labels: np.ndarray,
    fills: LinearFills,
    n_stops: int = CURVE_STOPS,
    min_gain: float = CURVE_MIN_GAIN,
    directions: int = CURVE_DIRECTIONS,
    spacing: float = STOP_SPACING,
) -> LinearFills:
    """``fills`` (of the regions of ``labels`` (H, W) over ``image`` (H, W, 3) uint8) curved
    where that pays: for each, the stop colours that fit the region's pixels best by least
    squares as SVG paints them (linear between evenly spaced stops, held beyond the ends),
    along the best of ``directions`` directions (the line's and others turned evenly over
    half a turn, judged on a sample of :data:`CURVE_SAMPLE` of its pixels; ends at the
    centroid ± :data:`engine.gradients.REACH` standard deviations along it; stops at least
    ``spacing`` px apart, 3 to ``n_stops`` of them), kept where it removes at least
    ``min_gain`` squared RGB levels per pixel more than the straight gradient; elsewhere the
    straight gradient."""
    g = fills.region.shape[0]
    if g == 0 or n_stops <= 2:
        return fills
    h, w = labels.shape
    n = max(int(labels.max()) + 1 if labels.size else 0, int(fills.region.max()) + 1)
    paint = fills.paint_index(n)
    order, offsets, mom = _pixels_by_gradient(
        np.ascontiguousarray(labels, dtype=np.int64), paint, g
    )
    count = np.maximum(np.diff(offsets), 1).astype(np.float64)
    centre = mom[:, :2] / count[:, None]
    sxx = mom[:, 2] / count - centre[:, 0] ** 2
    sxy = mom[:, 3] / count - centre[:, 0] * centre[:, 1]
    syy = mom[:, 4] / count - centre[:, 1] ** 2
    cov = np.stack([np.stack([sxx, sxy], -1), np.stack([sxy, syy], -1)], -2)
    ends, counts = _candidates(fills, centre, cov, max(int(directions), 1), n_stops, spacing)
    s_max = int(counts.max())
    # the line's own colours at its first candidate's stops (linear between stops: exact)
    c0 = fills.start_rgb.astype(np.float64)[:, None]
    at = np.arange(s_max)[None, :, None] / (counts[:, 0, None, None] - 1)
    line = np.clip(np.rint(c0 + (fills.end_rgb.astype(np.float64)[:, None] - c0) * at), 0, 255)
    best, stops, sse_curve, sse_line = _fit_curves(
        np.ascontiguousarray(image, dtype=np.uint8).reshape(-1, 3),
        w,
        order,
        offsets,
        _projection(ends),
        counts,
        np.ascontiguousarray(line),
        CURVE_SAMPLE,
        CURVE_SMOOTHING,
    )
    curved = sse_line - sse_curve >= min_gain * count
    rows = np.arange(g)
    used = counts[rows, best]
    chosen = ends[rows, best]
    keep = curved[:, None]
    return LinearFills(
        fills.region,
        np.where(keep, chosen[:, :2], fills.start),
        np.where(keep, chosen[:, 2:], fills.end),
        np.where(keep, stops[:, 0], fills.start_rgb).astype(np.uint8),
        np.where(keep, stops[rows, used - 1], fills.end_rgb).astype(np.uint8),
        stops[:, 1:-1].astype(np.uint8),
        np.where(curved, used, 2).astype(np.int64),
    )
