"""Edge strength maps: image (H, W, 3) uint8 RGB → float32 (H, W) strength in [0, 1].

Two detectors behind one function, :func:`edge_strength`:

- ``builtin`` (default, needs no model file; :mod:`engine.cue_forms`): oriented histogram
  gradients in the Pb/mPb family (Martin et al. 2004; Arbelaez et al. 2011) on four cues —
  lightness, the a and b colour channels of CIE Lab, and textons (k-means clusters of a small
  filter bank's responses) — at three scales each, plus a fifth, image-adaptive one: colour
  co-occurrence (which colours of *this* picture meet side by side; :mod:`engine.cooccurrence`,
  after Isola et al. 2014), which complements the four χ² cues rather than replacing them. The
  seed's 3×3 local-gradient re-weighting is available (``PbParams.mix``) but off by default: it
  lowers this detector's boundary scores and displaces boundaries at square corners. The
  scores behind these choices: BENCHMARKS.md, Boundary quality.
- ``se``: Structured Edges (Dollár & Zitnick) through OpenCV's ximgproc, given a trained model
  file (``model.yml.gz`` from opencv_extra), then the same re-weighting.
- ``learned``: a compact CNN trained on BSDS500's training split and shipped as an ONNX file,
  run by OpenCV's dnn module (:mod:`engine.learned_edges`).

The detector runs at a working scale of at most :data:`ANALYSIS_SIDE` pixels (the scale of the
benchmark images the constants were chosen on) and its map is interpolated back up: smooth, so
the watershed finds few spurious minima, which keeps the hierarchy fast at 1024 px.

The hierarchy is built on the *unthinned* map (a non-maximum-suppressed map wrecks the
oriented watershed); :func:`engine.crests.thin` gives the suppressed map for display and
inspection. The names of those two modules and of :mod:`engine.textons` that callers use are
re-exported here.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from engine.crests import non_maximum_suppression, orientation, ridge_orientation, thin
from engine.cue_forms import (
    CUE_NAMES,
    DEFAULT_PB,
    PbParams,
    average_scales,
    cie_lab,
    combine_cue_forms,
    cue_scale_tensors,
    max_over_orientation,
    minor_ratio,
    pb_tensor,
)
from engine.errors import InputError
from engine.image import check_rgb_image
from engine.oriented import ANALYSIS_SIDE, OrientedEdges
from engine.textons import cluster_pixels, kmeans

__all__ = [
    "ANALYSIS_SIDE",
    "CUE_NAMES",
    "DEFAULT_PB",
    "OrientedEdges",
    "PbParams",
    "analysis_image",
    "average_scales",
    "builtin_strength",
    "cie_lab",
    "cluster_pixels",
    "coarser_strengths",
    "combine_cue_forms",
    "cue_scale_tensors",
    "edge_strength",
    "edge_strength_and_normal",
    "kmeans",
    "local_gradient",
    "max_over_orientation",
    "minor_ratio",
    "non_maximum_suppression",
    "orientation",
    "oriented_edges",
    "oriented_strength",
    "pb_tensor",
    "reweight_local_gradient",
    "ridge_orientation",
    "structured_edges",
    "thin",
    "upsample_map_and_normal",
]

SE_MIX = 0.5  # share of the seed's 3×3 re-weighting applied to Structured Edges


def edge_strength(
    image: np.ndarray,
    method: str = "builtin",
    se_model: str | Path | None = None,
    params: PbParams = DEFAULT_PB,
) -> np.ndarray:
    """Return the edge strength of ``image`` (H, W, 3) uint8 as float32 (H, W) in [0, 1].

    ``builtin``: in the detector's absolute units (not stretched to reach 1); ``se``: the
    seed's pipeline, normalised so its maximum is 1.
    """
    return edge_strength_and_normal(image, method, se_model, params)[0]


def edge_strength_and_normal(
    image: np.ndarray,
    method: str = "builtin",
    se_model: str | Path | None = None,
    params: PbParams = DEFAULT_PB,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`edge_strength` and the boundary normal's angle in [0, π) per pixel, both float32
    (H, W) (x towards the column index, y towards the row index).

    ``builtin``: the detector's own orientation (the eigenvector of its χ² form: the
    orientation of the largest histogram difference); ``se``: :func:`ridge_orientation` of
    the map. The crest map of the hierarchy (``engine.hierarchy.frontier_map``) is the better
    for the detector's normal than for the map's ridge normal (BENCHMARKS.md).
    """
    edges = oriented_edges(image, method, se_model, params)
    return edges.strength, edges.normal


def oriented_edges(
    image: np.ndarray,
    method: str = "builtin",
    se_model: str | Path | None = None,
    params: PbParams = DEFAULT_PB,
) -> OrientedEdges:
    """:func:`edge_strength_and_normal` of ``image`` (H, W, 3) uint8, with the built-in
    detector's anisotropy (see :class:`OrientedEdges`), which the hierarchy's oriented
    watershed reads (:mod:`engine.owt`)."""
    check_rgb_image(image, "edge_strength")
    if method == "builtin":
        # The whole detector, re-weighting included, works at the analysis size: its constants
        # are chosen there, and the interpolated map has few spurious minima, which keeps the
        # watershed's leaf regions (and so the hierarchy's cost) down.
        # The map keeps its absolute units (χ² of the summed cues, ^gamma; 1 = a step between
        # pure bins in every cue), not divided by its per-image maximum: the hierarchy's
        # strengths inherit them, so one λ means the same contrast on every image.
        small = analysis_image(image)
        a, b, c = pb_tensor(small, params)
        lam, theta = max_over_orientation(a, b, c)
        strength = (np.clip(lam, 0.0, 1.0) ** np.float32(params.gamma)).astype(np.float32)
        minor = minor_ratio(a, b, c, lam)
        out = reweight_local_gradient(strength, small, params.mix, normalize=False)
        out, theta = upsample_map_and_normal(out, theta, image.shape[:2])
        if minor.shape != out.shape:
            h, w = out.shape
            minor = cv2.resize(minor, (w, h), interpolation=cv2.INTER_LINEAR)
        return OrientedEdges(
            np.clip(out, 0.0, 1.0).astype(np.float32),
            theta.astype(np.float32),
            minor,
            float(params.gamma),
        )
    if method == "se":
        # the seed's pipeline: SE re-weighted by the 3×3 gradient (SE's responses are thin and
        # weak on small structures, which is what the re-weighting was made for)
        out = reweight_local_gradient(structured_edges(image, se_model), image, SE_MIX)
        return OrientedEdges(out, ridge_orientation(out), None, 1.0)
    if method == "learned":
        # imported here: the learned detector loads OpenCV's dnn module and its model file
        from engine.learned_edges import learned_oriented_edges

        return learned_oriented_edges(image)
    raise InputError(f"unknown edge detector {method!r} (builtin, se or learned)")


def oriented_strength(edges: OrientedEdges, angle: np.ndarray, index: np.ndarray) -> np.ndarray:
    """The map's response across direction ``angle`` (radians, (N,)) at the flat pixel
    indices ``index`` (N,): strength · max(cos²Δ + minor · sin²Δ, 0)^γ, Δ the angle from the
    detector's normal — the χ² form evaluated at that orientation instead of its best one
    (gPb's E(x, θ)). float64 (N,); the plain strength when the map has no form."""
    s = edges.strength.reshape(-1)[index].astype(np.float64)
    if edges.minor is None:
        return s
    delta = angle - edges.normal.reshape(-1)[index]
    cos2 = np.cos(delta) ** 2
    q = edges.minor.reshape(-1)[index].astype(np.float64)
    return s * np.maximum(cos2 + q * (1.0 - cos2), 0.0) ** edges.gamma


def upsample_map_and_normal(
    strength: np.ndarray, theta: np.ndarray, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """A map and its normal angle (both (h, w), float) computed at the analysis size, brought
    to ``shape`` (H, W) by bilinear interpolation; returned as they are when already there.
    Angles mod π are interpolated as the doubled angle's unit vector (a normal at 179° and
    one at 1° average to 0°, not 90°)."""
    if strength.shape[:2] == tuple(shape):
        return strength, theta
    h, w = shape
    strength = cv2.resize(strength, (w, h), interpolation=cv2.INTER_LINEAR)
    c = cv2.resize(np.cos(2.0 * theta), (w, h), interpolation=cv2.INTER_LINEAR)
    s = cv2.resize(np.sin(2.0 * theta), (w, h), interpolation=cv2.INTER_LINEAR)
    return strength, np.mod(0.5 * np.arctan2(s, c), np.pi)


def analysis_image(image: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    scale = ANALYSIS_SIDE / max(h, w)
    if scale >= 1.0:
        return image
    size = (max(2, round(w * scale)), max(2, round(h * scale)))
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA)


def builtin_strength(image: np.ndarray, params: PbParams = DEFAULT_PB) -> np.ndarray:
    """The built-in Pb-family strength at the image's own size (no re-weighting, no resizing),
    float32 (H, W) in [0, 1]."""
    check_rgb_image(image, "edge_strength")
    lam, _ = max_over_orientation(*pb_tensor(image, params))
    return (np.clip(lam, 0.0, 1.0) ** np.float32(params.gamma)).astype(np.float32)


def coarser_strengths(
    image: np.ndarray,
    factors: tuple[float, ...] = (0.7,),
    method: str = "builtin",
    se_model: str | Path | None = None,
    params: PbParams = DEFAULT_PB,
) -> list[np.ndarray]:
    """:func:`edge_strength` of ``image`` shrunk by each factor, interpolated back to (H, W).

    The extra scales of :func:`engine.hierarchy.build_hierarchy`'s multiscale mode (its
    ``coarser`` argument); shrinking is relative to the analysis size the detector works at.
    """
    check_rgb_image(image, "edge_strength")
    small = analysis_image(image)
    h, w = image.shape[:2]
    out = []
    for f in factors:
        if not 0.0 < f < 1.0:
            raise InputError(f"coarser scale factors must lie in (0, 1), got {f}")
        sh, sw = small.shape[:2]
        size = (max(2, round(sw * f)), max(2, round(sh * f)))
        shrunk = cv2.resize(small, size, interpolation=cv2.INTER_AREA)
        s = edge_strength(shrunk, method, se_model, params)
        out.append(cv2.resize(s, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32))
    return out


# --- Structured Edges ------------------------------------------------------------------------


def structured_edges(image: np.ndarray, model_path: str | Path | None) -> np.ndarray:
    """Structured Edges from OpenCV ximgproc with a trained model file."""
    if not model_path:
        raise InputError("--edges se needs --se-model PATH (a Structured Edges model.yml.gz)")
    path = Path(model_path)
    if path.is_dir():
        raise InputError(f"{path}: a folder, not a Structured Edges model file (model.yml.gz)")
    if not path.is_file():
        raise InputError(f"{path}: Structured Edges model file not found")
    try:
        detector = cv2.ximgproc.createStructuredEdgeDetection(str(path))
    except cv2.error as exc:
        raise InputError(f"{path}: not a Structured Edges model ({exc.err})") from None
    rgb = image.astype(np.float32) / 255.0
    return np.clip(detector.detectEdges(rgb), 0.0, 1.0).astype(np.float32)


# --- the seed's 3×3 re-weighting -------------------------------------------------------------


def local_gradient(image: np.ndarray) -> np.ndarray:
    """Colour gradient magnitude with 3×3 support, float32 (H, W) in [0, 1]."""
    lab = cie_lab(image) / np.asarray([100.0, 128.0, 128.0], np.float32)
    gx = cv2.Sobel(lab, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(lab, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.sqrt((gx * gx + gy * gy).sum(axis=2))
    return np.clip(mag / (np.percentile(mag, 99.5) + 1e-6), 0.0, 1.0)


def reweight_local_gradient(
    strength: np.ndarray, image: np.ndarray, mix: float = 0.5, normalize: bool = True
) -> np.ndarray:
    """The seed's re-weighting of a coarse edge map by the 3×3 local gradient.

    Small structures are where large-support detectors are weak and noisy; multiplying by a
    blend of 1 and the fine gradient sharpens them without erasing coarse edges. With
    ``normalize`` the result is divided by its maximum (the seed's pipeline); without, it
    keeps the strength's own units (the factor is at most 1).
    """
    out = strength if mix == 0 else strength * ((1.0 - mix) + mix * local_gradient(image))
    top = float(out.max())
    return (out / top if normalize and top > 0 else out).astype(np.float32)
