"""Boundary quality of the hierarchy's contours on the BSDS500 validation sample, and timings.

Run: ``.venv/bin/python -m bench.bench_bsds [--data DIR] [--variants a,b] [--no-timing]
[--learned-model ONNX]`` (``--data ../shared/data/bsds500-trainval/val``: all 100 validation
images; the "learned CNN" variants run ``engine.learned_edges`` with the shipped model or the
given one).

For every variant, each of the 20 images gets an ultrametric contour map (UCM, each boundary
pixel's strength, :func:`engine.ucm.ucm_image`: every crack between two leaf regions given to
one pixel, so contours are one pixel wide). Thresholded at a common λ it is matched against each
human annotation with higra's ``match_pixels_image_2d`` (the BSDS ``correspondPixels``
re-implementation) at the benchmark's tolerance, 0.0075 × the image diagonal. Counts follow the
BSDS protocol: a machine pixel is a hit when it matches any annotator (precision = hits /
machine pixels); recall = Σ over annotators of matched ground-truth pixels / Σ of their pixels.
Each thresholded machine map is thinned first (skimage's ``thin``, the Guo–Hall thinning that
the BSDS code applies with ``bwmorph(bmap, 'thin', inf)``): it removes the redundant corner
pixels of 4-connected staircase contours.
Counts are summed over images per threshold; ODS is the best F at one common threshold, OIS the
F of the per-image best thresholds' summed counts. Thresholds: the BSDS code's 99 uniform
ones (0.01 .. 0.99), scanned with a cheap distance-transform upper bound (no one-to-one
assignment); the exact matching runs on the 7 around the bound's best, widened while the exact
best sits on the window's edge.

Baselines in the same run: Canny (an edge map, no hierarchy: hysteresis thresholds swept) and a
plain Lab-gradient OWT-UCM (mean-pb, no spectral step, no small-region absorption, its map
and UCM each divided by their per-image maximum, as the engine did before strengths became
absolute). "folds" is
the ODS of the even / odd images (id order) alone: the 2-fold split on which the hierarchy's
spectral constants were chosen (fit on one half, checked on the other). Timings: edges +
hierarchy at longest side 1024 on skimage.data coffee, chelsea and astronaut (median of 3).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from collections.abc import Callable
from multiprocessing import Pool
from pathlib import Path

import cv2
import numpy as np

from bench.bsds_eval import DEFAULT_DATA, MAX_DIST, evaluate, load_dataset
from engine import edges
from engine.hierarchy import OWT_CREST_MIX, build_hierarchy
from engine.ucm import ucm_image

# --- variants: image → UCM (H, W) float, or a "binary maps at thresholds" function -------------


class ucm_of:  # used like a function
    """A variant: strength map → hierarchy → UCM; :meth:`hierarchy` is the timed part."""

    def __init__(
        self,
        strength_fn: Callable[[np.ndarray], np.ndarray],
        per_image_max=False,
        colour=False,
        **hier_kw,
    ):
        self.strength_fn = strength_fn
        self.per_image_max = per_image_max
        self.colour = colour  # build the colour levels too, as prepare does
        self.hier_kw = hier_kw

    def hierarchy(self, image: np.ndarray):
        colour = {"image": image} if self.colour else {}
        strength = self.strength_fn(image)
        if isinstance(strength, tuple):  # (strength, the detector's boundary normal)
            strength, normal = strength
            colour["normal"] = normal
        elif isinstance(strength, edges.OrientedEdges):  # what prepare passes
            colour["oriented"] = strength
            strength = strength.strength
        return build_hierarchy(strength, **colour, **self.hier_kw)

    def __call__(self, image: np.ndarray) -> np.ndarray:
        ucm = ucm_image(self.hierarchy(image))
        if self.per_image_max:  # the UCM stretched to reach 1 on every image
            ucm = ucm / max(float(ucm.max()), 1e-12)
        return ucm


def lab_gradient(image: np.ndarray) -> np.ndarray:
    """Baseline: Sobel Lab gradient magnitude (σ = 1 smoothing), no re-weighting."""
    lab = cv2.cvtColor(image.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    lab = cv2.GaussianBlur(lab, (0, 0), 1.0)
    gx = cv2.Sobel(lab, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(lab, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.sqrt((gx * gx + gy * gy).sum(axis=2))
    return (mag / mag.max()).astype(np.float32)


class Canny:
    """Baseline edge map (no hierarchy): OpenCV Canny on σ=2 grey, high threshold swept."""

    is_binary = True

    def __call__(self, image: np.ndarray) -> np.ndarray:
        grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        return cv2.GaussianBlur(grey, (0, 0), 2.0)

    @staticmethod
    def maps(prepared: np.ndarray, thresholds: np.ndarray) -> list[np.ndarray]:
        return [cv2.Canny(prepared, 0.4 * t, t, L2gradient=True) > 0 for t in thresholds]


class Multiscale(ucm_of):
    """The "best" quality mode: the default map plus one at 0.7× scale, aligned and averaged."""

    def __init__(self, colour=False, **hier_kw):
        super().__init__(lambda im: edges.edge_strength(im), colour=colour, **hier_kw)

    def hierarchy(self, image: np.ndarray):
        coarser = edges.coarser_strengths(image, (0.7,))
        colour = {"image": image} if self.colour else {}
        oriented = edges.oriented_edges(image)  # what prepare passes
        return build_hierarchy(
            oriented.strength, coarser=coarser, oriented=oriented, **colour, **self.hier_kw
        )


def builtin_thinned(image: np.ndarray) -> np.ndarray:
    """The local detector alone: its map's crests (``edges.thin``), thresholded like a UCM."""
    return edges.thin(edges.edge_strength(image))


class LearnedCV:
    """The learned detector (bench/learned_edges.py), honestly cross-validated: before
    scoring, :meth:`fit` fits one model on the even images (id order) and one on the odd ones
    (``bench/fit_edge_model.py``); each image is then scored by the model fitted on the other
    half, so its "folds" are held-out ODS. ``ucm``: the default hierarchy (no colour levels)
    on √p with the detector's normal; else the map thinned across that normal.
    """

    def __init__(self, ucm: bool, hidden: int = 0, label_tol: float = 1.0, crest=False):
        self.ucm, self.hidden, self.label_tol, self.crest = ucm, hidden, label_tol, crest
        self.by_image: dict[bytes, tuple] = {}

    def fit(self, dataset) -> None:
        from bench import fit_edge_model as fe

        recs = [fe.image_record(im, gts, self.label_tol) for _, im, gts in dataset]
        fe.set_labels(recs, dataset, self.label_tol)
        keys = [im.tobytes() for _, im, _ in dataset]
        for train, test in fe.FOLDS:
            train = [i for i in train if i < len(recs)]
            x, y = fe.training_rows(recs, train, 1.0 if self.crest else 1 / 3, crest=self.crest)
            model = fe.fit_mlp(x, y, self.hidden)
            for i in test:
                if i < len(recs):
                    self.by_image[keys[i]] = (model, recs[i])

    def __call__(self, image: np.ndarray) -> np.ndarray:
        from bench import fit_edge_model as fe

        model, rec = self.by_image[image.tobytes()]
        p = model.predict(rec["x"])
        if self.ucm:
            return fe.hierarchy_ucm(p, rec["theta"])
        if self.crest:
            return np.where(rec["crest"], np.sqrt(p), 0)
        return np.sqrt(edges.non_maximum_suppression(p, rec["theta"]))


def learned_shipped_thinned(image: np.ndarray) -> np.ndarray:
    """The shipped learned map thinned (fitted on all 20 images: in-sample here)."""
    from bench.learned_edges import learned_strength_and_normal

    p, normal = learned_strength_and_normal(image)
    return np.sqrt(edges.thin(p, normal))


def _learned_shipped(image: np.ndarray):
    from bench.learned_edges import learned_strength_and_normal

    p, normal = learned_strength_and_normal(image)
    return np.sqrt(p), normal


def _builtin(**pb):
    return lambda im: edges.edge_strength(im, params=edges.PbParams(**pb))


def _builtin_normal(**pb):
    return lambda im: edges.edge_strength_and_normal(im, params=edges.PbParams(**pb))


def _builtin_oriented(**pb):
    return lambda im: edges.oriented_edges(im, params=edges.PbParams(**pb))


def _thinned_on_normal(**pb):
    """The map suppressed across the detector's own normal, thresholded like a UCM."""
    normal_fn = _builtin_normal(**pb)
    return lambda im: edges.thin(*normal_fn(im))


LEARNED_MODEL = {"path": None}  # the CNN's ONNX file (--learned-model); None: the shipped one


def _learned(scales: tuple[float, ...] | None = None):
    """The CNN detector's oriented map (engine.learned_edges) at ``scales`` (default: its own)."""
    from engine import learned_edges

    def oriented(im: np.ndarray) -> edges.OrientedEdges:
        path = LEARNED_MODEL["path"] or str(learned_edges.MODEL_PATH)
        return learned_edges.learned_oriented_edges(im, scales or learned_edges.SCALES, path)

    return oriented


def _learned_gamma(gamma: float):
    """The CNN detector's oriented map with the directional exponent ``gamma``."""
    learned = _learned()
    return lambda im: dataclasses.replace(learned(im), gamma=gamma)


def _learned_thinned(image: np.ndarray) -> np.ndarray:
    """The CNN's probability map suppressed across its structure-tensor normal."""
    oriented = _learned()(image)
    return edges.thin(oriented.strength, oriented.normal)


VARIANTS: dict[str, Callable] = {
    "canny": Canny(),
    # the anchor as first measured: per-image-max map, plain mean-pb, UCM stretched to 1
    "lab-gradient owt-ucm": ucm_of(lab_gradient, per_image_max=True, min_area=0, spectral=0.0),
    "lab-gradient owt-ucm absolute": ucm_of(lab_gradient, min_area=0, spectral=0.0),
    "builtin no spectral per-image max": ucm_of(_builtin(), per_image_max=True, spectral=0.0),
    # what prepare builds: the oriented watershed's and the crests' frontiers, spectral
    # order, colour levels below 0.5
    "builtin (default)": ucm_of(_builtin_oriented(), colour=True),
    "builtin no colour levels": ucm_of(_builtin_oriented()),
    # session 13's hierarchy: frontiers of the plain map and its crests (no OWT, no frame)
    "builtin without OWT (session 13)": ucm_of(_builtin_normal()),
    # the detector before session 13: the four χ² cues without colour co-occurrence
    "builtin without co-occurrence (before)": ucm_of(_builtin_normal(weight_pmi=0.0)),
    "builtin without co-occurrence thinned": _thinned_on_normal(weight_pmi=0.0),
    "builtin crest on the map's ridge normal": ucm_of(_builtin()),
    "builtin no crest (before session 3)": ucm_of(_builtin(), crest=0.0),
    "builtin no spectral": ucm_of(_builtin(), spectral=0.0),
    "builtin min_area=0": ucm_of(_builtin(), min_area=0),
    "builtin + seed re-weighting mix=0.5": ucm_of(_builtin(mix=0.5)),
    "builtin multiscale 0.7 (best)": Multiscale(colour=True),
    "builtin multiscale 0.7 no crest (before)": Multiscale(crest=0.0),
    "builtin multiscale 0.7 no spectral": Multiscale(spectral=0.0),
    "builtin edge map thinned (no hierarchy)": builtin_thinned,
    "builtin edge map thinned on its detector normal": _thinned_on_normal(),
    # the learned detector, 2-fold cross-validated (the claim: its "folds" are held out)
    "learned edge map thinned (2-fold CV)": LearnedCV(ucm=False),
    "learned UCM (2-fold CV)": LearnedCV(ucm=True),
    "learned MLP16 edge map thinned (2-fold CV)": LearnedCV(ucm=False, hidden=16),
    "learned MLP16 UCM (2-fold CV)": LearnedCV(ucm=True, hidden=16),
    "learned crest re-score matched labels (2-fold CV)": LearnedCV(False, 0, 0.0, crest=True),
    # the shipped model, fitted on all 20 images: in-sample here, never a result
    "learned shipped edge map thinned (in-sample)": learned_shipped_thinned,
    "learned shipped UCM (in-sample)": ucm_of(_learned_shipped),
    # the CNN of bench/train_edges.py (trained on BSDS500 train/ only): what --edges learned
    # builds, then single-scale, then its map alone
    "learned CNN (--edges learned)": ucm_of(_learned(), colour=True),
    "learned CNN single scale": ucm_of(_learned((1.0,)), colour=True),
    "learned CNN no spectral": ucm_of(_learned(), colour=True, spectral=0.0),
    "learned CNN no colour levels": ucm_of(_learned()),
    # the shipped settings take crest share 0 from the map (learned_edges.CREST); this row
    # gives the hierarchy's own share beside the oriented watershed instead
    "learned CNN hierarchy's crest share": ucm_of(_learned(), colour=True, crest=OWT_CREST_MIX),
    "learned CNN gamma 1": ucm_of(_learned_gamma(1.0), colour=True),
    "learned CNN gamma 0.25": ucm_of(_learned_gamma(0.25), colour=True),
    "learned CNN scales 1 0.5 1.5 2": ucm_of(_learned((1.0, 0.5, 1.5, 2.0)), colour=True),
    "learned CNN scales 1 0.75 1.25": ucm_of(_learned((1.0, 0.75, 1.25)), colour=True),
    "learned CNN scales 1 0.5 0.75 1.25": ucm_of(_learned((1.0, 0.5, 0.75, 1.25)), colour=True),
    "learned CNN scales 1 0.5 0.75 1.25 1.5": ucm_of(
        _learned((1.0, 0.5, 0.75, 1.25, 1.5)), colour=True
    ),
    "learned CNN edge map thinned": _learned_thinned,
}


def timing_images() -> dict[str, np.ndarray]:
    """skimage.data coffee, chelsea, astronaut upscaled to longest side 1024 (bicubic)."""
    import skimage.data

    out = {}
    for name in ("coffee", "chelsea", "astronaut"):
        img = getattr(skimage.data, name)()[..., :3]
        h, w = img.shape[:2]
        s = 1024 / max(h, w)
        out[name] = cv2.resize(img, (round(w * s), round(h * s)), interpolation=cv2.INTER_CUBIC)
    return out


def time_prepare_edges(variant: Callable, images: dict[str, np.ndarray], repeats: int = 3):
    """Median wall and CPU seconds (edges + hierarchy) per image at 1024, and leaf count.

    CPU time (all threads of this process) is printed beside wall time because the machine
    is shared: when other jobs load it, wall time measures them too.
    """
    result = {}
    for name, img in images.items():
        variant.hierarchy(img)  # warm caches (grid graph, imports)
        wall, cpu = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            hier = variant.hierarchy(img)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        result[name] = (statistics.median(wall), statistics.median(cpu), hier.n_leaves)
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--no-timing", action="store_true")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--learned-model", help="ONNX file for the learned CNN variants")
    args = ap.parse_args(argv)
    LEARNED_MODEL["path"] = args.learned_model
    names = [n.strip() for n in args.variants.split(",") if n.strip()]
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        print(f"unknown variants {unknown}; known: {list(VARIANTS)}", file=sys.stderr)
        return 2
    if not (args.data / "images").is_dir():
        print(f"{args.data}: BSDS500 sample not found, skipping quality", file=sys.stderr)
        dataset = []
    else:
        dataset = load_dataset(args.data)
    print(f"BSDS500 val sample: {len(dataset)} images, tolerance {MAX_DIST} × diagonal")
    timing = None if args.no_timing else timing_images()
    with Pool(args.workers) as pool:
        for name in names:
            variant = VARIANTS[name]
            line = f"{name:40s}"
            if dataset:
                r = evaluate(variant, dataset, pool)
                line += (
                    f" ODS {r['ods']:.4f} (P {r['p']:.3f} R {r['r']:.3f} at {r['threshold']:.4g})"
                    f" OIS {r['ois']:.4f}  [bound {r['bound']:.3f}]"
                    f"  folds {r['ods_folds'][0]:.3f}/{r['ods_folds'][1]:.3f}"
                    f"  {r['seconds'] * 1000:.0f} ms/img at BSDS size"
                )
            if timing is not None and hasattr(variant, "hierarchy"):
                t = time_prepare_edges(variant, timing)
                line += "  at 1024 (wall/cpu s, leaves): " + ", ".join(
                    f"{k} {w:.2f}/{c:.2f} {n}" for k, (w, c, n) in t.items()
                )
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
