"""Linear-gradient fills fitted to a region's pixels by least squares, and their SVG.

A region whose colour changes smoothly (a sky, a lit wall) drawn flat shows its mean as a band
with a step at each edge. The best affine colour field c(p) ≈ m + G (p - p̄) has a direction per
channel; an SVG ``linearGradient`` varies along one, so the field is fitted as
m + a · wᵀ(p - p̄) with one direction w for all three channels: w maximises the squared error
explained, wᵀBw / wᵀΣw (Σ the pixels' position scatter, B = Σ_k b_k b_kᵀ with b_k the
covariance of channel k with position), the top generalised eigenvector of (B, Σ), and the
explained error is its eigenvalue. A region takes the gradient when that gain is worth its
bytes: at least :data:`MIN_GAIN` squared levels per pixel (RGB summed) and
:data:`MIN_SHARE` of the flat fill's own error.

:class:`LinearFills` holds the gradients (straight, or curved by
:func:`engine.gradient_curves.curve_fills`) and :func:`gradient_defs` writes them as SVG
``<defs>``.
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
