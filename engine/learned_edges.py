"""The learned boundary detector (``edges="learned"``): a compact CNN run by OpenCV's dnn module.

image (H, W, 3) uint8 RGB → :class:`engine.edges.OrientedEdges`: the boundary probability in
[0, 1] per pixel, its normal and anisotropy from the map's structure tensor.

The network (HED-like, 0.33 M parameters; its design and training are described in
``bench/train_edges.py``) ships as ``models/edges.onnx`` beside this module, so no
deep-learning framework is needed at run time. It runs at the working scale of the built-in
detector (longest side at most :data:`engine.edges.ANALYSIS_SIDE`, the benchmark images' scale,
which it was trained at) and at :data:`SCALES` of it; the probabilities are averaged and
interpolated back to the image's size.

Orientation: the structure tensor J = G_σ * (∇p ∇pᵀ) of the probability map p. Across a
boundary the map rises and falls, so on both flanks ∇p points along the normal (with either
sign, which J ignores); J's leading eigenvector is the normal, and the ratio of its eigenvalues
(0 for a straight boundary, 1 where p varies alike in every direction) stands in for the
built-in detector's anisotropy, so the oriented watershed (:mod:`engine.owt`) scores a
watershed line by the response across its own direction, strength · (cos²Δ + minor · sin²Δ)^γ.

Determinism: OpenCV runs the network with a fixed thread count (:data:`THREADS`), and the
probabilities are rounded to a grid of 2⁻¹⁶, so the last-bit differences of floating-point
kernels on different processors rarely reach the output.
"""

from __future__ import annotations

import hashlib
import threading
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from engine.errors import InputError
from engine.image import check_rgb_image
from engine.oriented import ANALYSIS_SIDE, OrientedEdges

MODEL_PATH = Path(__file__).resolve().parent / "models" / "edges.onnx"
MEAN = (0.485, 0.456, 0.406)  # per-channel input offset of the network (RGB in [0, 1])
STRIDE = 8  # the network's input sides must be multiples of this
PAD = 16  # px of reflected border around each input: the map is not cut short at the frame
SCALES = (1.0, 0.5, 1.5)  # of the working size; the probabilities are averaged
THREADS = 2  # OpenCV threads during inference, fixed so the kernels' partition is too
TENSOR_SIGMA = 2.0  # px: the structure tensor's integration scale
GAMMA = 0.5  # exponent of the directional response (as the built-in map's)
CREST = 0.0  # share of the crest map in the frontier means: the network's map peaks on its own
QUANTUM = 2.0**-16  # the probabilities' rounding grid

_lock = threading.Lock()  # a cv2.dnn.Net is not safe to run from two threads at once


def network_input(image: np.ndarray) -> np.ndarray:
    """RGB uint8 (H, W, 3) → float32 (1, 3, H, W) in the network's input scaling."""
    x = image.astype(np.float32) / np.float32(255.0) - np.asarray(MEAN, np.float32)
    return np.ascontiguousarray(x.transpose(2, 0, 1)[None])


@lru_cache(maxsize=2)
def model_digest(path: str = str(MODEL_PATH)) -> str:
    """The first 16 hex digits of the model file's sha256: a Base prepared with the learned
    detector names it (:meth:`engine.core.PrepareParams.canonical`), so a retrained model makes
    new Base ids and never reuses a Base cached from the one before."""
    if not Path(path).is_file():
        raise InputError(f"{path}: learned edge model not found (reinstall brushgraph)")
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


@lru_cache(maxsize=2)
def load_network(path: str = str(MODEL_PATH)) -> cv2.dnn.Net:
    """The ONNX model at ``path`` as an OpenCV network (read once per process)."""
    if not Path(path).is_file():
        raise InputError(f"{path}: learned edge model not found (reinstall brushgraph)")
    try:
        net = cv2.dnn.readNetFromONNX(path)
    except cv2.error as exc:
        raise InputError(f"{path}: not a learned edge model ({exc.err})") from None
    net.setPreferableBackend(cv2.dnn.DNN_BACKEND_OPENCV)
    return net


def run_network(image: np.ndarray, path: str = str(MODEL_PATH)) -> np.ndarray:
    """Boundary probability of ``image`` (H, W, 3) uint8 at its own size, float32 (H, W)."""
    h, w = image.shape[:2]
    bottom = PAD + (-(h + 2 * PAD)) % STRIDE
    right = PAD + (-(w + 2 * PAD)) % STRIDE
    padded = cv2.copyMakeBorder(image, PAD, bottom, PAD, right, cv2.BORDER_REFLECT_101)
    net = load_network(path)
    with _lock:
        threads = cv2.getNumThreads()
        cv2.setNumThreads(THREADS)
        try:
            net.setInput(network_input(padded))
            out = net.forward()
        finally:
            cv2.setNumThreads(threads)
    return np.ascontiguousarray(out[0, 0, PAD : PAD + h, PAD : PAD + w], np.float32)


def boundary_probability(
    image: np.ndarray, scales: tuple[float, ...] = SCALES, path: str = str(MODEL_PATH)
) -> np.ndarray:
    """The network's boundary probability, averaged over ``scales`` of the working size
    (longest side ≤ :data:`engine.edges.ANALYSIS_SIDE`), float32 (H, W) in [0, 1] at the
    image's size, on a grid of :data:`QUANTUM`."""
    check_rgb_image(image, "boundary_probability")
    h, w = image.shape[:2]
    base = min(1.0, ANALYSIS_SIDE / max(h, w))
    bh, bw = max(2, round(h * base)), max(2, round(w * base))
    total = np.zeros((bh, bw), np.float64)
    for s in scales:
        size = (max(2, round(w * base * s)), max(2, round(h * base * s)))
        shrink = size[0] < w
        scaled = cv2.resize(
            image, size, interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
        )
        p = run_network(scaled, path)
        total += cv2.resize(p, (bw, bh), interpolation=cv2.INTER_LINEAR)
    mean = (total / len(scales)).astype(np.float32)
    if (bh, bw) != (h, w):
        mean = cv2.resize(mean, (w, h), interpolation=cv2.INTER_LINEAR)
    grid = np.round(np.clip(mean, 0.0, 1.0) / QUANTUM) * QUANTUM
    return grid.astype(np.float32)


def structure_orientation(
    strength: np.ndarray, sigma: float = TENSOR_SIGMA
) -> tuple[np.ndarray, np.ndarray]:
    """The normal angle in [0, π) (x towards columns) and the eigenvalue ratio in [0, 1] of
    the structure tensor of ``strength`` (H, W), both float32 (H, W)."""
    s = strength.astype(np.float32)
    gx = cv2.Sobel(s, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(s, cv2.CV_32F, 0, 1, ksize=3)
    jxx = cv2.GaussianBlur(gx * gx, (0, 0), sigma).astype(np.float64)
    jyy = cv2.GaussianBlur(gy * gy, (0, 0), sigma).astype(np.float64)
    jxy = cv2.GaussianBlur(gx * gy, (0, 0), sigma).astype(np.float64)
    half_trace = 0.5 * (jxx + jyy)
    root = np.sqrt(0.25 * (jxx - jyy) ** 2 + jxy**2)
    major, minor = half_trace + root, half_trace - root
    ratio = np.divide(minor, major, out=np.ones_like(major), where=major > 1e-12)
    normal = np.mod(0.5 * np.arctan2(2.0 * jxy, jxx - jyy), np.pi)
    return normal.astype(np.float32), np.clip(ratio, 0.0, 1.0).astype(np.float32)


def learned_oriented_edges(
    image: np.ndarray, scales: tuple[float, ...] = SCALES, path: str = str(MODEL_PATH)
) -> OrientedEdges:
    """The learned detector's map of ``image`` (H, W, 3) uint8 with its structure-tensor
    orientation, as :func:`engine.edges.oriented_edges` returns it."""
    strength = boundary_probability(image, scales, path)
    normal, minor = structure_orientation(strength)
    return OrientedEdges(strength, normal, minor, GAMMA, CREST)
