"""A learned boundary detector on the built-in detector's map (Pb's learned cue combination).

The built-in detector (:mod:`engine.edges`) sums its four cues' oriented χ² gradients with
equal weights and takes the maximum over orientations. Here a small model scores each pixel
from that map and its surroundings (:func:`features`: the map across the detector's normal, the
crest, the fine Lab gradient, crest continuity along the boundary and crest density around it,
the map at half size and relative to the image's own strong edges; optionally each cue's and
scale's χ²) with a one-hidden-layer perceptron (ReLU; a logistic regression is the special
case shipped) to the probability that a human marks a boundary nearby. The weights were fitted
on the 20 BSDS500 validation images by ``bench/fit_edge_model.py`` and ship as
``learned_edges_model.json`` beside this module. Held out (2-fold CV) it did not beat the
built-in map there (BENCHMARKS.md, "Boundary quality", session 5), so it lives with the
benchmarks, not in the engine: nothing of the engine uses it.

Inference is deterministic to the last bit: the perceptron runs in a compiled loop (numba) in
float64 in a fixed order (no BLAS, whose blocking and threads vary by machine), and its
probabilities are rounded to a grid of 2⁻¹⁶ before they leave as float32.

Like the built-in detector it works at longest side :data:`engine.edges.ANALYSIS_SIDE` and its
map and normal are interpolated up.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import cv2
import numba
import numpy as np

from engine import edges
from engine.errors import InputError
from engine.image import check_rgb_image

MODEL_PATH = Path(__file__).with_name("learned_edges_model.json")
OFFSETS = (1.0, 2.0, 4.0)  # px along the normal where the combined map is sampled
TANGENT = (3.0, 6.0)  # px along the boundary where the crest map is sampled (continuity)
CLUTTER = (7, 21)  # box sizes (px) of the local crest density
GRID = 2.0**-16  # the output probabilities' rounding grid


def feature_names(cues: bool = False) -> list[str]:
    """Names of :func:`features`' channels, in order (``cues``: with the per-cue ones first)."""
    names = []
    if cues:
        for cue in edges.CUE_NAMES:
            for k in range(3):
                names += [f"{cue} s{k} along normal", f"{cue} s{k} max"]
    names += ["strength"]
    for d in OFFSETS:
        names += [f"side max {d:g}", f"side min {d:g}"]
    names += ["crest", "lab gradient"]
    for d in TANGENT:
        names += [f"tangent max {d:g}", f"tangent min {d:g}"]
    names += [f"clutter {b}" for b in CLUTTER]
    names += ["half-size strength", "relative strength"]
    return names


def _sqrt_pos(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.maximum(x, 0.0, dtype=np.float32)).astype(np.float32)


def _remap(x: np.ndarray, xs, ys, dx, dy) -> np.ndarray:
    return cv2.remap(x, xs + dx, ys + dy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def features(
    image: np.ndarray, params: edges.PbParams = edges.DEFAULT_PB, cues: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-pixel features (H, W, F) float32 of ``image`` at its own size (no resizing),
    :func:`feature_names` order, with the built-in detector's map and normal there (both
    (H, W) float32: exactly :func:`engine.edges.builtin_strength` and the normal of
    :func:`engine.edges.edge_strength_and_normal` before interpolation).

    The map m and what surrounds it: m; m one, two and four px either side along the normal
    (the larger and the smaller side); whether the pixel is a crest (m not below either
    neighbour across the normal); the fine Lab gradient (σ 1); the crest map (widened to 3×3)
    three and six px either side *along* the boundary (continuity); the density of crests
    in 7 and 21 px boxes (clutter); m of the image at half size; m over the image's 95th
    percentile of m. ``cues``: first each cue's and scale's χ² along the combined normal and
    at its own best orientation (square roots; 24 channels): on BSDS500 those overfit
    (``bench/fit_edge_model.py``), so the shipped model does without.
    """
    if cues:
        forms = edges.cue_scale_tensors(image, params)
        lam, theta = edges.max_over_orientation(*edges.combine_cue_forms(forms, params))
    else:
        lam, theta = edges.max_over_orientation(*edges.pb_tensor(image, params))
    strength = (np.clip(lam, 0.0, 1.0) ** np.float32(params.gamma)).astype(np.float32)
    c, s = np.cos(theta), np.sin(theta)
    chans = []
    if cues:
        cc, cs2, ss = c * c, 2.0 * c * s, s * s
        for name in edges.CUE_NAMES:
            for a, b, cc_ in forms[name]:
                chans.append(_sqrt_pos(cc * a + cs2 * b + ss * cc_))
                chans.append(_sqrt_pos(edges.max_over_orientation(a, b, cc_)[0]))
    chans.append(strength)
    h, w = strength.shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    for d in OFFSETS:
        dx, dy = (np.float32(d) * c).astype(np.float32), (np.float32(d) * s).astype(np.float32)
        sides = [_remap(strength, xs, ys, k * dx, k * dy) for k in (1.0, -1.0)]
        chans += [np.maximum(*sides), np.minimum(*sides)]
    crest = edges.non_maximum_suppression(strength, theta)
    chans.append((crest > 0).astype(np.float32))
    lab = cv2.GaussianBlur(edges.cie_lab(image) / np.float32(100.0), (0, 0), 1.0)
    gx = cv2.Sobel(lab, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(lab, cv2.CV_32F, 0, 1, ksize=3)
    chans.append(np.sqrt((gx * gx + gy * gy).sum(axis=2)).astype(np.float32))
    wide = cv2.dilate(crest, np.ones((3, 3), np.uint8))
    for d in TANGENT:
        tx, ty = (np.float32(d) * -s).astype(np.float32), (np.float32(d) * c).astype(np.float32)
        sides = [_remap(wide, xs, ys, k * tx, k * ty) for k in (1.0, -1.0)]
        chans += [np.maximum(*sides), np.minimum(*sides)]
    for b in CLUTTER:
        chans.append(cv2.blur(crest, (b, b), borderType=cv2.BORDER_REFLECT))
    half = cv2.resize(image, (max(2, w // 2), max(2, h // 2)), interpolation=cv2.INTER_AREA)
    coarse = edges.builtin_strength(half, params)
    chans.append(cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR))
    top = np.float32(np.percentile(strength, 95.0))
    chans.append((strength / (top + np.float32(1e-3))).astype(np.float32))
    return np.stack(chans, axis=2), strength, theta


# --- the model ------------------------------------------------------------------------------


@numba.njit(cache=True, nogil=True)
def _mlp(x, w1, b1, w2, b2, grid):  # pragma: no cover - compiled
    """Probabilities (N,) float32 of rows x (N, F) float32: σ(w2 · relu(w1 x + b1) + b2),
    inputs already folded into w1 / b1's standardisation; float64, fixed order, rounded."""
    n, f = x.shape
    hidden = w1.shape[0]
    out = np.empty(n, np.float32)
    for i in range(n):
        o = b2
        for j in range(hidden):
            z = b1[j]
            for k in range(f):
                z += w1[j, k] * np.float64(x[i, k])
            if z > 0.0:
                o += w2[j] * z
        if o > 30.0:
            p = 1.0
        elif o < -30.0:
            p = 0.0
        else:
            p = 1.0 / (1.0 + np.exp(-o))
        out[i] = np.float32(np.floor(p / grid + 0.5) * grid)
    return out


class EdgeModel:
    """A fitted perceptron: standardisation (mean, scale per feature), hidden layer (w1, b1),
    output (w2, b2); ``w1`` (hidden, F). :meth:`predict` folds the standardisation in."""

    def __init__(self, mean, scale, w1, b1, w2, b2, meta=None):
        self.mean = np.asarray(mean, np.float64)
        self.scale = np.asarray(scale, np.float64)
        self.w1 = np.asarray(w1, np.float64).reshape(len(b1), len(self.mean))
        self.b1 = np.asarray(b1, np.float64)
        self.w2 = np.asarray(w2, np.float64)
        self.b2 = float(b2)
        self.meta = dict(meta or {})
        self._fw1 = np.ascontiguousarray(self.w1 / self.scale[None, :])
        self._fb1 = self.b1 - self._fw1 @ self.mean

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Probabilities of the rows of x (N, F) (or of an (H, W, F) map → (H, W)), float32."""
        x = np.asarray(x, np.float32)
        shape = x.shape[:-1]
        if x.shape[-1] != len(self.mean):
            raise InputError(f"edge model wants {len(self.mean)} features, got {x.shape[-1]}")
        flat = np.ascontiguousarray(x.reshape(-1, x.shape[-1]))
        return _mlp(flat, self._fw1, self._fb1, self.w2, self.b2, GRID).reshape(shape)

    def to_json(self) -> dict:
        return {
            "meta": self.meta,
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "w1": self.w1.tolist(),
            "b1": self.b1.tolist(),
            "w2": self.w2.tolist(),
            "b2": self.b2,
        }

    @classmethod
    def from_json(cls, data: dict) -> EdgeModel:
        keys = ("mean", "scale", "w1", "b1", "w2", "b2")
        return cls(*(data[k] for k in keys), meta=data.get("meta"))

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=1) + "\n")


@lru_cache(maxsize=4)
def load_model(path: str | Path = MODEL_PATH) -> EdgeModel:
    """The model at ``path`` (default: the shipped one)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: learned edge model not found")
    return EdgeModel.from_json(json.loads(path.read_text()))


def learned_strength_and_normal(
    image: np.ndarray, model: EdgeModel | None = None, params: edges.PbParams = edges.DEFAULT_PB
) -> tuple[np.ndarray, np.ndarray]:
    """The learned boundary probability (H, W) float32 in [0, 1] and the built-in detector's
    normal (its angle in [0, π)), like :func:`engine.edges.edge_strength_and_normal`: computed
    at longest side ≤ :data:`engine.edges.ANALYSIS_SIDE`, interpolated back up."""
    check_rgb_image(image, "learned_strength_and_normal")
    model = load_model() if model is None else model
    small = edges.analysis_image(image)
    feats, _, theta = features(small, params, cues=bool(model.meta.get("cues", False)))
    prob = model.predict(feats)
    prob, theta = edges.upsample_map_and_normal(prob, theta, image.shape[:2])
    return np.clip(prob, 0.0, 1.0).astype(np.float32), theta.astype(np.float32)
