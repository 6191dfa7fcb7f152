"""Edge strength maps: image (H, W, 3) uint8 RGB → float32 (H, W) strength in [0, 1].

Two detectors behind one function, :func:`edge_strength`:

- ``builtin`` (default, needs no model file): multi-scale colour gradients in CIE Lab, in the
  Pb/mPb family of Arbelaez et al., followed by the seed's 3×3 local-gradient re-weighting.
- ``se``: Structured Edges (Dollár & Zitnick) through OpenCV's ximgproc, given a trained model
  file (``model.yml.gz`` from opencv_extra), then the same re-weighting.

The hierarchy is built on the *unthinned* map (a non-maximum-suppressed map wrecks the
oriented watershed); :func:`thin` gives the suppressed map for display and inspection.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from engine.errors import InputError

SCALES = (1.0, 2.0, 4.0)  # Gaussian derivative scales in pixels at working size
SCALE_WEIGHTS = (0.25, 0.4, 0.35)
# Lab channel weights: lightness carries most boundaries, chroma separates isoluminant ones.
CHANNEL_WEIGHTS = (1.0, 0.7, 0.7)


def edge_strength(
    image: np.ndarray, method: str = "builtin", se_model: str | Path | None = None
) -> np.ndarray:
    """Return the edge strength of ``image`` (H, W, 3) uint8 as float32 (H, W) in [0, 1]."""
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(f"edge_strength needs an (H, W, 3) uint8 image, got {image.shape}")
    if method == "builtin":
        raw = builtin_strength(image)
    elif method == "se":
        raw = structured_edges(image, se_model)
    else:
        raise InputError(f"unknown edge detector {method!r} (builtin or se)")
    return reweight_local_gradient(raw, image)


def _lab(image: np.ndarray) -> np.ndarray:
    lab = cv2.cvtColor(image.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    lab *= np.asarray(CHANNEL_WEIGHTS, np.float32) / np.asarray([100.0, 128.0, 128.0], np.float32)
    return lab


def builtin_strength(image: np.ndarray) -> np.ndarray:
    """Multi-scale Lab gradient magnitude, each scale normalised, float32 (H, W) in [0, 1]."""
    lab = _lab(image)
    total = np.zeros(image.shape[:2], np.float32)
    for sigma, weight in zip(SCALES, SCALE_WEIGHTS, strict=True):
        blurred = cv2.GaussianBlur(lab, (0, 0), sigma)
        gx = cv2.Sobel(blurred, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(blurred, cv2.CV_32F, 0, 1, ksize=3)
        mag = np.sqrt((gx * gx + gy * gy).sum(axis=2)) * sigma  # scale-normalised derivative
        total += weight * mag / (np.percentile(mag, 99.5) + 1e-6)
    return np.clip(total, 0.0, 1.0).astype(np.float32)


def structured_edges(image: np.ndarray, model_path: str | Path | None) -> np.ndarray:
    """Structured Edges from OpenCV ximgproc with a trained model file."""
    if not model_path:
        raise InputError("--edges se needs --se-model PATH (a Structured Edges model.yml.gz)")
    path = Path(model_path)
    if not path.is_file():
        raise InputError(f"{path}: Structured Edges model file not found")
    try:
        detector = cv2.ximgproc.createStructuredEdgeDetection(str(path))
    except cv2.error as exc:
        raise InputError(f"{path}: not a Structured Edges model ({exc.err})") from None
    rgb = image.astype(np.float32) / 255.0
    return np.clip(detector.detectEdges(rgb), 0.0, 1.0).astype(np.float32)


def local_gradient(image: np.ndarray) -> np.ndarray:
    """Colour gradient magnitude with 3×3 support, float32 (H, W) in [0, 1]."""
    lab = _lab(image)
    gx = cv2.Sobel(lab, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(lab, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.sqrt((gx * gx + gy * gy).sum(axis=2))
    return np.clip(mag / (np.percentile(mag, 99.5) + 1e-6), 0.0, 1.0)


def reweight_local_gradient(
    strength: np.ndarray, image: np.ndarray, mix: float = 0.5
) -> np.ndarray:
    """The seed's re-weighting of a coarse edge map by the 3×3 local gradient.

    Small structures are where large-support detectors are weak and noisy; multiplying by a
    blend of 1 and the fine gradient sharpens them without erasing coarse edges.
    """
    fine = local_gradient(image)
    out = strength * ((1.0 - mix) + mix * fine)
    top = float(out.max())
    return (out / top if top > 0 else out).astype(np.float32)


def orientation(strength: np.ndarray) -> np.ndarray:
    """Boundary orientation in [0, π) per pixel, float32 (H, W), from the strength map."""
    smooth = cv2.GaussianBlur(strength, (0, 0), 2.0)
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)
    return np.mod(np.arctan2(gy, gx), np.pi).astype(np.float32)


def thin(strength: np.ndarray) -> np.ndarray:
    """Non-maximum suppression across the boundary orientation, float32 (H, W)."""
    theta = orientation(strength)
    dx = np.rint(np.cos(theta)).astype(np.int32)
    dy = np.rint(np.sin(theta)).astype(np.int32)
    h, w = strength.shape
    ys, xs = np.mgrid[0:h, 0:w]
    a = strength[np.clip(ys + dy, 0, h - 1), np.clip(xs + dx, 0, w - 1)]
    b = strength[np.clip(ys - dy, 0, h - 1), np.clip(xs - dx, 0, w - 1)]
    keep = (strength >= a) & (strength >= b)
    return np.where(keep, strength, 0.0).astype(np.float32)
