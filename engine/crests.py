"""An edge map's orientation and crests: float32 (H, W) strength → the boundary normal's angle
in [0, π) (from the map's gradient or across its ridges), and the map thinned to its crests by
non-maximum suppression across that normal. For display and inspection: the hierarchy is built
on the unthinned map."""

from __future__ import annotations

import cv2
import numpy as np


def orientation(strength: np.ndarray) -> np.ndarray:
    """Boundary normal orientation in [0, π) per pixel, float32 (H, W), from the strength map.

    The direction of the map's gradient (σ = 2 blur): across an edge's flanks; see
    :func:`ridge_orientation` for the direction across a ridge's crest.
    """
    smooth = cv2.GaussianBlur(strength, (0, 0), 2.0)
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)
    return np.mod(np.arctan2(gy, gx), np.pi).astype(np.float32)


def ridge_orientation(strength: np.ndarray, sigma: float = 1.5) -> np.ndarray:
    """Normal of the strength map's ridges in [0, π) per pixel, float32 (H, W).

    The eigenvector of the Hessian (σ-blurred) with the most negative eigenvalue: across a
    crest the map curves down hardest. (The gradient's direction, :func:`orientation`, is
    undefined on the crest itself, which is where suppression needs it.)
    """
    g = cv2.GaussianBlur(strength.astype(np.float32), (0, 0), sigma)
    hxx = cv2.Sobel(g, cv2.CV_32F, 2, 0)
    hyy = cv2.Sobel(g, cv2.CV_32F, 0, 2)
    hxy = cv2.Sobel(g, cv2.CV_32F, 1, 1)
    return np.mod(0.5 * np.arctan2(2.0 * hxy, hxx - hyy) + np.pi / 2, np.pi).astype(np.float32)


def non_maximum_suppression(strength: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Keep the pixels not below their two neighbours one pixel along the normal ``theta``.

    Neighbours are bilinearly interpolated (as Dollár's ``edgesNms``); float32 (H, W).
    """
    s = strength.astype(np.float32)
    h, w = s.shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    dx, dy = np.cos(theta).astype(np.float32), np.sin(theta).astype(np.float32)
    keep = np.ones(s.shape, dtype=bool)
    for sign in (1.0, -1.0):
        side = cv2.remap(
            s, xs + sign * dx, ys + sign * dy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
        )
        keep &= s * np.float32(1.01) >= side  # 1 % slack: a flat-topped crest keeps a pixel
    return np.where(keep, s, np.float32(0.0)).astype(np.float32)


def thin(strength: np.ndarray, normal: np.ndarray | None = None) -> np.ndarray:
    """The strength map's crests, float32 (H, W): non-maximum suppression across ``normal``
    (the detector's boundary normal, :func:`edge_strength_and_normal`), else across the
    map's own ridges. Neighbours across the normal are sampled bilinearly, not rounded to
    the 8 neighbours.
    """
    return non_maximum_suppression(
        strength, ridge_orientation(strength) if normal is None else normal
    )
