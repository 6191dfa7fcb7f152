"""Linear-gradient fills fitted to a region's pixels by least squares.

A region whose colour changes smoothly (a sky, a lit wall) drawn flat shows its mean as a band
with a step at each edge. The best affine colour field c(p) ≈ m + G (p - p̄) has a direction per
channel; an SVG ``linearGradient`` varies along one, so the field is fitted as
m + a · wᵀ(p - p̄) with one direction w for all three channels: w maximises the squared error
explained, wᵀBw / wᵀΣw (Σ the pixels' position scatter, B = Σ_k b_k b_kᵀ with b_k the
covariance of channel k with position), the top generalised eigenvector of (B, Σ), and the
explained error is its eigenvalue. A region takes the gradient when that gain is worth its
bytes: at least :data:`MIN_GAIN` squared levels per pixel (RGB summed) and
:data:`MIN_SHARE` of the flat fill's own error.

A shading that bends along its direction (light falling off across a petal) is not a line:
:func:`curve_fills` refits a gradient's colours as evenly spaced stops (what SVG interpolates
linearly between) by least squares to the region's pixels, and keeps them where that removes
at least :data:`CURVE_MIN_GAIN` squared levels per pixel more than the two-stop line. A curve
need not run along the line's direction (the light across a fan of fibres varies most across
the fibres, not along the mean slope), so it is fitted along :data:`CURVE_DIRECTIONS`
directions evenly spaced over half a turn from the line's, and the one that fits best is drawn;
its stops are at least :data:`STOP_SPACING` px apart along it, at most :data:`CURVE_STOPS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

MIN_GAIN = 2.0  # squared RGB levels per pixel (three channels summed) a gradient must remove
MIN_SHARE = 0.1  # of the flat fill's squared error
MIN_PIXELS = 24  # regions smaller than this stay flat
# the compact drawing's (the photo preset's) thresholds: its budget is a number of paths, and a
# gradient costs bytes but no path, so its fewer, larger regions take one for a smaller gain
COMPACT_MIN_GAIN = 0.5
COMPACT_MIN_SHARE = 0.02
# the gradient's ends: the centroid ± this many standard deviations of the pixels along it (a
# uniform spread reaches ±√3; beyond the ends the fill holds its end colours)
REACH = 2.0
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


@dataclass(frozen=True)
class LinearFills:
    """Which regions take a linear gradient, and its ends (user space px, RGB).

    Attributes
    ----------
    region : (G,) int64 ids of the regions with a gradient, ascending.
    start, end : (G, 2) float64 the gradient vector's ends (x, y) in px.
    start_rgb, end_rgb : (G, 3) uint8 the colours at those ends.
    inner_rgb : (G, S - 2, 3) uint8 the colours of the inner stops, or None (two stops each):
        gradient k has ``n_stops[k]`` stops evenly spaced from start to end, its first
        ``n_stops[k] - 2`` inner colours here (the rest of its row unused).
    n_stops : (G,) int64 every gradient's number of stops (2: a straight line), or None (2).
    """

    region: np.ndarray
    start: np.ndarray
    end: np.ndarray
    start_rgb: np.ndarray
    end_rgb: np.ndarray
    inner_rgb: np.ndarray | None = None
    n_stops: np.ndarray | None = None

    @property
    def stop_counts(self) -> np.ndarray:
        """(G,) int64 every gradient's number of stops, ends included."""
        if self.n_stops is None:
            return np.full(self.region.shape[0], 2, np.int64)
        return np.asarray(self.n_stops, np.int64)

    @property
    def curved(self) -> np.ndarray:
        """(G,) bool: the gradients with inner stops."""
        return self.stop_counts > 2

    def stop_rgb(self) -> np.ndarray:
        """(G, S, 3) uint8 every stop's colour, ends included: gradient k's ``n_stops[k]``
        stops at offsets s / (n_stops[k] - 1), then its end colour again to fill the row."""
        g = self.region.shape[0]
        inner = self.inner_rgb
        if inner is None:
            inner = np.zeros((g, 0, 3), np.uint8)
        out = np.concatenate([self.start_rgb[:, None], inner, self.end_rgb[:, None]], axis=1)
        last = self.stop_counts - 1
        col = np.arange(out.shape[1])
        tail = col[None, :] >= last[:, None]
        return np.where(tail[:, :, None], self.end_rgb[:, None], out).astype(np.uint8)

    def subset(self, keep: np.ndarray) -> LinearFills:
        """The gradients where ``keep`` (G,) bool is true."""
        inner = None if self.inner_rgb is None else self.inner_rgb[keep]
        n_stops = None if self.n_stops is None else self.n_stops[keep]
        return LinearFills(
            self.region[keep],
            self.start[keep],
            self.end[keep],
            self.start_rgb[keep],
            self.end_rgb[keep],
            inner,
            n_stops,
        )

    def paint_index(self, n_regions: int) -> np.ndarray:
        """(R,) int64: each region's gradient number, -1 for a flat fill."""
        out = np.full(n_regions, -1, dtype=np.int64)
        out[self.region] = np.arange(self.region.shape[0])
        return out


@njit(cache=True)
def _moments(image, labels, n):  # pragma: no cover - compiled
    # per region: count, Σx, Σy, Σxx, Σxy, Σyy, then per channel Σc, Σcx, Σcy, Σcc
    m = np.zeros((n, 18))
    h, w = labels.shape
    for i in range(h):
        y = i + 0.5
        for j in range(w):
            r = labels[i, j]
            x = j + 0.5
            row = m[r]
            row[0] += 1.0
            row[1] += x
            row[2] += y
            row[3] += x * x
            row[4] += x * y
            row[5] += y * y
            for k in range(3):
                c = float(image[i, j, k])
                row[6 + k] += c
                row[9 + k] += c * x
                row[12 + k] += c * y
                row[15 + k] += c * c
    return m


def region_moments(image: np.ndarray, labels: np.ndarray, n_regions: int) -> np.ndarray:
    """(R, 18) float64 per region of ``labels`` (H, W) int 0..n_regions-1 over ``image``
    (H, W, 3) uint8 RGB: count, Σx, Σy, Σxx, Σxy, Σyy, then per channel Σc, Σcx, Σcy, Σcc
    (pixel p's centre at (j + 0.5, i + 0.5) px). Additive: a union's moments are the sum."""
    return _moments(
        np.ascontiguousarray(image, dtype=np.uint8),
        np.ascontiguousarray(labels, dtype=np.int64),
        int(n_regions),
    )


@dataclass(frozen=True)
class _Fit:
    """The best one-direction linear field of each region (see the module docstring)."""

    n: np.ndarray  # (R,) pixels (at least 1)
    mean_p: np.ndarray  # (R, 2)
    mean_c: np.ndarray  # (R, 3)
    sigma: np.ndarray | None  # (R, 2, 2) position scatter (None when fitted without directions)
    b: np.ndarray | None  # (R, 3, 2) colour-position covariance (None likewise)
    flat_sse: np.ndarray  # (R,) squared error of the mean colour, channels summed
    gain: np.ndarray  # (R,) squared error the gradient removes
    wdir: np.ndarray  # (R, 2) direction, s = wᵀ(p - p̄) (zero where not taken)
    take: np.ndarray  # (R,) bool: worth a gradient


def _rows3(v: np.ndarray) -> np.ndarray:
    return v[:, 0] + v[:, 1] + v[:, 2]


def _fit(m: np.ndarray, min_gain: float, min_share: float, directions: bool = True) -> _Fit:
    n = np.maximum(m[:, 0], 1.0)
    mean_p = m[:, 1:3] / n[:, None]
    sxx = m[:, 3] - m[:, 1] * mean_p[:, 0]
    sxy = m[:, 4] - m[:, 1] * mean_p[:, 1]
    syy = m[:, 5] - m[:, 2] * mean_p[:, 1]
    mean_c = m[:, 6:9] / n[:, None]
    bx = m[:, 9:12] - m[:, 6:9] * mean_p[:, 0:1]  # (R, 3): Σ (c - c̄)(x - x̄)
    by = m[:, 12:15] - m[:, 6:9] * mean_p[:, 1:2]
    flat_sse = np.maximum(_rows3(m[:, 15:18] - m[:, 6:9] * mean_c), 0.0)
    det = sxx * syy - sxy * sxy
    ok = (m[:, 0] >= MIN_PIXELS) & (det > 1e-9 * np.maximum(sxx * syy, 1.0))
    # the top root g of det(B - gΣ) = 0, B = Σ_k b_k b_kᵀ: the generalised eigenvalue
    # the channels added in order, as .sum(1) adds them, without its slow short-axis reduction
    b11, b22, b12 = (_rows3(bx * bx), _rows3(by * by), _rows3(bx * by))
    trace = b11 * syy + b22 * sxx - 2.0 * b12 * sxy
    disc = np.sqrt(np.maximum(trace * trace - 4.0 * det * (b11 * b22 - b12 * b12), 0.0))
    gain = np.where(ok, (trace + disc) / (2.0 * np.where(ok, det, 1.0)), 0.0)
    take = ok & (gain >= min_gain * n) & (gain >= min_share * flat_sse)
    wdir = np.zeros((m.shape[0], 2))
    if not directions:  # the error alone (fill_error): no fill to write, so no Σ or B
        return _Fit(n, mean_p, mean_c, None, None, flat_sse, gain, wdir, take)
    sigma = np.stack([np.stack([sxx, sxy], -1), np.stack([sxy, syy], -1)], -2)  # (R, 2, 2)
    b = np.stack([bx, by], -1)  # (R, 3, 2)
    if take.any():
        # its vector through Σ^{-1/2}: Σ's eigen-decomposition, then the top pair
        ev, evec = np.linalg.eigh(sigma[take])
        inv_sqrt = np.einsum("rik,rk,rjk->rij", evec, 1.0 / np.sqrt(np.maximum(ev, 1e-12)), evec)
        bb = np.einsum("rki,rkj->rij", b[take], b[take])
        mtx = np.einsum("rij,rjk,rkl->ril", inv_sqrt, bb, inv_sqrt)
        vecs = np.linalg.eigh(mtx)[1]
        wdir[take] = np.einsum("rij,rj->ri", inv_sqrt, vecs[:, :, 1])
    return _Fit(n, mean_p, mean_c, sigma, b, flat_sse, gain, wdir, take)


def fill_error(
    moments: np.ndarray,
    gradients: bool = True,
    min_gain: float = MIN_GAIN,
    min_share: float = MIN_SHARE,
) -> np.ndarray:
    """(R,) squared RGB error (channels summed) of each region drawn as it would be: its
    linear gradient where that is worth its bytes (``gradients``; a gain of at least
    ``min_gain`` squared levels per pixel and ``min_share`` of the flat error), else its mean
    colour. ``moments`` as :func:`region_moments` returns them."""
    fit = _fit(np.atleast_2d(moments), min_gain, min_share, directions=False)
    if not gradients:
        return fit.flat_sse
    return np.maximum(fit.flat_sse - np.where(fit.take, fit.gain, 0.0), 0.0)


def fit_linear_fills(
    image: np.ndarray,
    labels: np.ndarray,
    n_regions: int,
    min_gain: float = MIN_GAIN,
    min_share: float = MIN_SHARE,
) -> LinearFills:
    """The regions of ``labels`` (H, W) int 0..n_regions-1 worth a linear gradient of ``image``
    (see :func:`fill_error` for ``min_gain`` and ``min_share``).

    ``image`` (H, W, 3) uint8 RGB. Pixel p's centre is (j + 0.5, i + 0.5) in px.
    """
    fit = _fit(region_moments(image, labels, n_regions), min_gain, min_share)
    region = np.flatnonzero(fit.take)
    n = fit.n[region]
    w = fit.wdir[region]
    var_s = np.einsum("ri,rij,rj->r", w, fit.sigma[region], w)  # Σ s², summed over the pixels
    a = np.einsum("rkj,rj->rk", fit.b[region], w) / var_s[:, None]  # colour per unit of s
    std_s = np.sqrt(var_s / n)
    norm_w = np.linalg.norm(w, axis=1)
    u = w / norm_w[:, None]
    half = REACH * std_s / norm_w  # px along u
    centre = fit.mean_p[region]
    start = centre - u * half[:, None]
    end = centre + u * half[:, None]
    step = a * (REACH * std_s)[:, None]
    c = fit.mean_c[region]
    rgb = lambda v: np.clip(np.rint(v), 0, 255).astype(np.uint8)  # noqa: E731
    return LinearFills(region, start, end, rgb(c - step), rgb(c + step))


@njit(cache=True)
def offset_along(ends, k, x, y):  # pragma: no cover - compiled
    """Gradient ``k``'s offset in [0, 1] at point (x, y) px, ``ends`` (G, 4) its x1 y1 x2 y2:
    the projection on its vector, held at its ends (SVG's pad)."""
    dx, dy = ends[k, 2] - ends[k, 0], ends[k, 3] - ends[k, 1]
    t = ((x - ends[k, 0]) * dx + (y - ends[k, 1]) * dy) / max(dx * dx + dy * dy, 1e-12)
    return min(1.0, max(0.0, t))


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
    its pixels' position covariance ``cov`` (G, 2, 2)), each reaching :data:`REACH` standard
    deviations of the pixels either way; (G, D) int64 their stops, ``spacing`` px apart or
    more, 3 to ``max_stops``."""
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
    centroid ± :data:`REACH` standard deviations along it; stops at least ``spacing`` px
    apart, 3 to ``n_stops`` of them), kept where it removes at least ``min_gain`` squared RGB
    levels per pixel more than the straight gradient; elsewhere the straight gradient."""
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


def gradient_defs(fills: LinearFills, units_per_px: int, prefix: str = "g") -> str:
    """``<defs>`` with one ``linearGradient`` (id ``<prefix><k>``) per fill, in user-space
    units: two stops, or every stop of a curved one."""
    g = fills.region.shape[0]
    if g == 0:
        return ""
    ends = np.rint(np.c_[fills.start, fills.end] * units_per_px).astype(np.int64)
    stops = fills.stop_rgb()
    counts = fills.stop_counts.tolist()
    out = ["<defs>\n"]
    for k, e in enumerate(ends.tolist()):
        last = counts[k] - 1
        inner = "".join(
            f'<stop offset="{s / last:.4g}" stop-color="#{bytes(stops[k, s]).hex()}"/>'
            for s in range(1, last)
        )
        out.append(
            f'<linearGradient id="{prefix}{k}" gradientUnits="userSpaceOnUse" x1="{e[0]}" '
            f'y1="{e[1]}" x2="{e[2]}" y2="{e[3]}"><stop stop-color="#{bytes(stops[k, 0]).hex()}"/>'
            f'{inner}<stop offset="1" stop-color="#{bytes(stops[k, last]).hex()}"/>'
            "</linearGradient>\n"
        )
    out.append("</defs>\n")
    return "".join(out)
