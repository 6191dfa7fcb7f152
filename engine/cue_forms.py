"""The built-in edge detector's cues as quadratic forms: image (H, W, 3) uint8 RGB → (A, B, C),
each float32 (H, W), with χ²(θ) = cos²θ A + 2 cos θ sin θ B + sin²θ C.

The cues: lightness, the a and b colour channels of CIE Lab and textons
(:mod:`engine.textons`), each at three scales, and colour co-occurrence
(:mod:`engine.cooccurrence`). :mod:`engine.edges` turns the summed form into the map.

How the oriented χ² gradient comes cheaply. Pb compares the histograms of a
cue in the two halves of a disc split at angle θ: χ²(θ) = ½ Σ_k (L_k − R_k)² / (L_k + R_k). We
soft-bin each cue into K channels, weight the discs with a Gaussian, and replace the sign of the
half-disc split by the Gaussian's derivative across θ (scaled so that a step between two pure
bins still gives χ² = 1). Then L_k − R_k = cos θ X_k + sin θ Y_k, with X_k, Y_k the bin channel's
x and y Gaussian-derivative responses, and L_k + R_k = S_k, its Gaussian blur; so
χ²(θ) = cos²θ A + 2 cos θ sin θ B + sin²θ C with A = Σ X²/S, B = Σ XY/S, C = Σ Y²/S — a 2×2
quadratic form whose largest eigenvalue is the maximum over every θ and whose eigenvector is the
boundary normal. Weighted sums over cues and scales stay quadratic forms (mPb sums the cues'
χ²(θ) before taking the maximum), so all orientations cost three separable filters per bin.
The co-occurrence cue is the same construction with the χ² weights 1/S_k replaced by the
image's PMI matrix M of colour clusters: (L − R)ᵀ M (L − R) (:func:`pmi_tensor`).
Coarse scales are filtered on a block-averaged pyramid level and interpolated back.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from engine.cooccurrence import pmi_matrix
from engine.cue_kernels import block_means
from engine.textons import cluster_pixels, texton_map


@dataclass(frozen=True)
class PbParams:
    """Constants of the built-in detector (pixel scales are at the analysis size).

    sigmas_* are Gaussian scales of the disc weighting per cue; bins_* the histogram sizes;
    weight_* the cue weights of the mPb-style linear combination; gamma shapes the summed χ²
    (strength = χ²^gamma); mix is the share of the 3×3 re-weighting.
    """

    sigmas_l: tuple[float, ...] = (1.0, 2.0, 4.0)
    sigmas_ab: tuple[float, ...] = (2.0, 4.0, 8.0)
    sigmas_texture: tuple[float, ...] = (4.0, 8.0, 16.0)
    bins_l: int = 8
    bins_ab: int = 6
    ab_range: tuple[float, float] = (-50.0, 70.0)
    textons: int = 16
    colours: int = 32  # colour clusters of the co-occurrence cue
    sigmas_pmi: tuple[float, ...] = (2.0, 4.0, 8.0)
    pair_sigma: float = 16.0  # px: how far apart the co-occurrence cue's colour pairs are
    weight_l: float = 1.0
    weight_a: float = 1.0
    weight_b: float = 1.0
    weight_texture: float = 1.0
    weight_pmi: float = 1.0
    gamma: float = 0.5
    mix: float = 0.0  # the seed's re-weighting hurts this detector on BSDS500 (see engine.edges)
    pyramid_sigma: float = 2.0  # coarser scales are filtered on a pyramid level at ≥ this σ


DEFAULT_PB = PbParams()


def cie_lab(image: np.ndarray) -> np.ndarray:
    """CIE Lab, float32: L in [0, 100], a and b roughly in [-100, 100]."""
    return cv2.cvtColor(image.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)


def soft_bins(values: np.ndarray, n: int, lo: float, hi: float) -> np.ndarray:
    """(H, W) float → (H, W, n) float32 channels, linear interpolation between bin centres."""
    pos = np.clip((values - lo) * ((n - 1) / (hi - lo)), 0.0, n - 1 - 1e-4).astype(np.float32)
    low = pos.astype(np.int32)
    frac = pos - low
    out = np.zeros(values.shape + (n,), np.float32)
    np.put_along_axis(out, low[..., None], (1.0 - frac)[..., None], axis=2)
    np.put_along_axis(out, low[..., None] + 1, frac[..., None], axis=2)
    return out


def _gaussian_pair(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """1-D Gaussian and its derivative, the latter scaled to turn a pure step into ½."""
    r = int(np.ceil(3.0 * sigma))
    x = np.arange(-r, r + 1, dtype=np.float64)
    g = np.exp(-0.5 * (x / sigma) ** 2)
    g /= g.sum()
    # Σ_{x·n>0} (x·n)/σ² G = 1/(σ√(2π)) for a unit Gaussian; ×σ√(2π)/2 makes a half-disc of mass ½.
    d = -x / sigma**2 * g * (sigma * np.sqrt(2.0 * np.pi) / 2.0)
    return g.astype(np.float32), d.astype(np.float32)


def _block_mean(x: np.ndarray, f: int) -> np.ndarray:
    """(H, W, C) float32 → its f × f block means (:func:`engine.cue_kernels.block_means`)."""
    if f == 1:
        return x
    return block_means(np.ascontiguousarray(x, dtype=np.float32), f)


def _upsample(x: np.ndarray, f: int, h: int, w: int) -> np.ndarray:
    if f == 1:
        return x
    size = (x.shape[1] * f, x.shape[0] * f)
    return cv2.resize(x, size, interpolation=cv2.INTER_LINEAR)[:h, :w]


def chi2_tensor(bins: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """χ²(θ) quadratic form (A, B, C), each (H, W) float32, of soft-binned channels (H, W, K)."""
    g, d = _gaussian_pair(sigma)
    border = cv2.BORDER_REFLECT
    s = cv2.sepFilter2D(bins, cv2.CV_32F, g, g, borderType=border).reshape(bins.shape)
    x = cv2.sepFilter2D(bins, cv2.CV_32F, d, g, borderType=border).reshape(bins.shape)
    y = cv2.sepFilter2D(bins, cv2.CV_32F, g, d, borderType=border).reshape(bins.shape)
    inv = 1.0 / np.maximum(s, 1e-3)
    xi = x * inv
    yi = y * inv
    return (
        np.einsum("ijk,ijk->ij", x, xi),
        np.einsum("ijk,ijk->ij", y, xi),
        np.einsum("ijk,ijk->ij", y, yi),
    )


def pmi_tensor(bins: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Co-occurrence form (A, B, C), each (H, W) float32, of (H, W, 2K) channels: a cluster
    image's K one-hot channels h, then the same pixels' rows of the (K, K) matrix M, Mh.

    (cos θ X + sin θ Y)ᵀ M (cos θ X + sin θ Y), with X, Y the Gaussian-derivative responses of
    h, is the half-discs' histogram difference under M; M X is the response of M h, so no
    (K, K) product runs per pixel.
    """
    g, d = _gaussian_pair(sigma)
    border = cv2.BORDER_REFLECT
    x = cv2.sepFilter2D(bins, cv2.CV_32F, d, g, borderType=border).reshape(bins.shape)
    y = cv2.sepFilter2D(bins, cv2.CV_32F, g, d, borderType=border).reshape(bins.shape)
    k = bins.shape[2] // 2
    xh, yh, xm, ym = x[..., :k], y[..., :k], x[..., k:], y[..., k:]
    return (
        np.einsum("ijk,ijk->ij", xh, xm),
        np.einsum("ijk,ijk->ij", yh, xm),
        np.einsum("ijk,ijk->ij", yh, ym),
    )


def _onehot(labels: np.ndarray, k: int) -> np.ndarray:
    """(H, W) int labels in [0, k) → (H, W, k) float32 indicator channels."""
    return (labels[..., None] == np.arange(k)).astype(np.float32)


def _cue_scale_forms(
    bins: np.ndarray, sigmas: tuple[float, ...], pyramid_sigma: float, form=chi2_tensor
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """One cue's form (A, B, C) (``form``: :func:`chi2_tensor` or :func:`pmi_tensor`) at each
    of its scales, at the bins' size."""
    h, w = bins.shape[:2]
    out = []
    for sigma in sigmas:
        f = max(1, int(2 ** np.floor(np.log2(sigma / pyramid_sigma))))
        parts = form(_block_mean(bins, f), sigma / f)
        out.append(tuple(_upsample(part, f, h, w) for part in parts))
    return out


def average_scales(forms: list[tuple[np.ndarray, ...]]) -> list[np.ndarray]:
    """A cue's forms at its scales → their mean form (A, B, C), accumulated in scale order."""
    h, w = forms[0][0].shape
    acc = [np.zeros((h, w), np.float32) for _ in range(3)]
    for parts in forms:
        for a, part in zip(acc, parts, strict=True):
            a += part * np.float32(1.0 / len(forms))
    return acc


def _cue_tensor(
    bins: np.ndarray, sigmas: tuple[float, ...], pyramid_sigma: float, form=chi2_tensor
) -> list[np.ndarray]:
    """One cue's form (A, B, C) averaged over its scales, at the bins' size."""
    return average_scales(_cue_scale_forms(bins, sigmas, pyramid_sigma, form))


# the order :func:`cue_scale_tensors` returns the cues in
CUE_NAMES = ("colour co-occurrence", "texture", "L", "a", "b")


def _cue_makers(lab: np.ndarray, params: PbParams) -> list[tuple[str, float, object]]:
    """(name, weight, maker) of the five cues, in :data:`CUE_NAMES` order; a maker returns
    the cue's channels (H, W, K), its scales and its form (χ² or co-occurrence)."""

    def lightness():
        return soft_bins(lab[..., 0], params.bins_l, 0.0, 100.0), params.sigmas_l, chi2_tensor

    def chroma(ch):
        bins = soft_bins(lab[..., ch], params.bins_ab, *params.ab_range)
        return bins, params.sigmas_ab, chi2_tensor

    def texture():
        labels = texton_map(lab[..., 0] / 100.0, params.textons)
        return _onehot(labels, params.textons), params.sigmas_texture, chi2_tensor

    def cooccurrence():
        # which colours meet in this picture (engine.cooccurrence), beside the χ² cues
        labels = cluster_pixels(lab, params.colours)
        m = pmi_matrix(labels, params.colours, params.pair_sigma)
        bins = np.concatenate([_onehot(labels, params.colours), m[labels]], axis=2)
        return bins, params.sigmas_pmi, pmi_tensor

    return [
        ("colour co-occurrence", params.weight_pmi, cooccurrence),
        ("texture", params.weight_texture, texture),
        ("L", params.weight_l, lightness),
        ("a", params.weight_a, lambda: chroma(1)),
        ("b", params.weight_b, lambda: chroma(2)),
    ]


def cue_scale_tensors(
    image: np.ndarray, params: PbParams = DEFAULT_PB
) -> dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """Every cue's χ² form (A, B, C) at each of its scales (finest first), float32 (H, W), at
    the image's own size: {cue name: [form per scale]}, cues in :data:`CUE_NAMES` order
    (all four, whatever their weights). :func:`combine_cue_forms` sums them exactly as
    :func:`pb_tensor` does. The learned detector's features (:mod:`bench.learned_edges`).
    """
    lab = cie_lab(image)

    def run(make):
        bins, sigmas, form = make()
        return _cue_scale_forms(bins, sigmas, params.pyramid_sigma, form)

    makers = _cue_makers(lab, params)
    with ThreadPoolExecutor(max_workers=2) as pool:
        forms = list(pool.map(run, [make for _, _, make in makers]))
    return {name: f for (name, _, _), f in zip(makers, forms, strict=True)}


def combine_cue_forms(
    forms: dict[str, list[tuple[np.ndarray, ...]]], params: PbParams = DEFAULT_PB
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The weighted sum of :func:`cue_scale_tensors`' forms: the same (A, B, C), to the last
    bit, as :func:`pb_tensor` of the same image."""
    weights = {name: w for name, w, _ in _cue_makers(np.zeros((1, 1, 3), np.float32), params)}
    return _sum_cues([(weights[n], average_scales(f)) for n, f in forms.items() if weights[n]])


def _sum_cues(weighted: list[tuple[float, list[np.ndarray]]]):
    total = sum(weight for weight, _ in weighted) or 1.0
    h, w = weighted[0][1][0].shape
    acc = [np.zeros((h, w), np.float32) for _ in range(3)]
    for weight, form in weighted:
        for a, part in zip(acc, form, strict=True):
            a += part * np.float32(weight / total)
    return acc[0], acc[1], acc[2]


def pb_tensor(
    image: np.ndarray, params: PbParams = DEFAULT_PB
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The summed quadratic form (A, B, C) of the cues of ``image`` (χ² and co-occurrence) at
    its own size, float32 (H, W).

    The five cues run on two threads (OpenCV and numpy release the GIL); their forms are summed
    in a fixed order, so the result does not depend on scheduling.
    """
    lab = cie_lab(image)
    cues = [(weight, make) for _, weight, make in _cue_makers(lab, params) if weight]

    def run(make):
        bins, sigmas, form = make()
        return _cue_tensor(bins, sigmas, params.pyramid_sigma, form)

    with ThreadPoolExecutor(max_workers=2) as pool:
        forms = list(pool.map(run, [make for _, make in cues]))
    if not cues:  # every weight zero: a zero form
        zero = np.zeros(lab.shape[:2], np.float32)
        return zero, zero.copy(), zero.copy()
    return _sum_cues([(weight, form) for (weight, _), form in zip(cues, forms, strict=True)])


def max_over_orientation(
    a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Largest eigenvalue and its direction in [0, π) of the 2×2 forms [[a, b], [b, c]]."""
    half = 0.5 * (a - c)
    lam = 0.5 * (a + c) + np.sqrt(half * half + b * b)
    theta = np.mod(0.5 * np.arctan2(2.0 * b, a - c), np.pi)
    return lam.astype(np.float32), theta.astype(np.float32)


def minor_ratio(a: np.ndarray, b: np.ndarray, c: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """The smaller eigenvalue of the 2×2 forms [[a, b], [b, c]] over the larger ``lam``
    (:func:`max_over_orientation`), float32 (H, W) in [−1, 1]; 1 where the form is zero."""
    lam = lam.astype(np.float64)
    small = (a.astype(np.float64) + c) - lam  # the trace is the sum of the two eigenvalues
    ratio = np.divide(small, lam, out=np.ones_like(lam), where=lam > 1e-12)
    return np.clip(ratio, -1.0, 1.0).astype(np.float32)
