"""Fit and cross-validate a learned merge score for the hierarchy's frontiers (BSDS500 sample).

Run: ``.venv/bin/python -m bench.fit_merge_model [--data DIR] [--variants a,b] [--proxy]``

The default hierarchy (:func:`engine.hierarchy.build_hierarchy`) merges the watershed leaf
regions of the built-in map by average linkage of a hand-set frontier value: the mean of
0.5 · map + 0.5 · crest map along the frontier, blended 0.8 / 0.2 with the region graph's
spectral strength (BENCHMARKS.md, sessions 2–3). This script asks whether a *learned* value
does better. Per image it rebuilds the same leaf regions and, for every frontier between two
adjacent regions, the features of :data:`FEATURE_NAMES` (frontier means of the map and its
crest map, the frontier's largest strength, spectral strength, length, the two areas, Lab
mean-colour distance, L / a / b histogram χ² between the two regions, agreement of the crack
with the detector's normal, and the hand-set value itself). Its label is the fraction of the
frontier's pixel pairs within ``--label-tol`` px of each annotator's boundaries, averaged over
annotators. A logistic regression (soft labels, each frontier weighted by its length, Newton
iterations, small L2) is fitted on the even images and applied to the odd ones, and vice
versa; the held-out probabilities replace the hand-set values, the hierarchy is built from
them by average linkage, and its UCM is scored by the benchmark's own protocol
(:func:`bench.bsds_eval.evaluate`). The claim is the held-out one: "folds" are the ODS of the
even images under the model fitted on the odd ones, and of the odd images under the model
fitted on the even ones; CV is their mean. (The all-20 ODS mixes two models whose
probability scales differ, so it sits below both folds.)

Two places for the model:

- ``leaf``: on the leaf regions' frontiers (a few thousand per image), then average linkage;
- ``mid``: on the regions of the default hierarchy's cut at λ = ``MID_LAMBDA`` (a few hundred;
  region colour statistics are less noisy there), the default hierarchy kept below it.

``--proxy`` scores with the bench's distance-transform upper bound instead of the exact
matching (faster; it ranks variants the same way in these runs, about 0.03 above exact).
Results (BENCHMARKS.md, "Boundary quality", session 4): no learned variant beat the hand-set
value on held-out images, so nothing fitted here is shipped in the engine.
"""

from __future__ import annotations

import argparse
import os
import sys
from multiprocessing import Pool
from pathlib import Path

import cv2
import higra as hg
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from skimage.morphology import thin

from bench.bsds_eval import DEFAULT_DATA, MAX_DIST, evaluate, load_dataset, prf, proxy_counts
from engine import edges
from engine.grid import grid_edge_orientations, grid_edge_weights, grid_graph
from engine.hierarchy import (
    AUTO_MIN_AREA,
    CREST_MIX,
    SPECTRAL_WEIGHT,
    Hierarchy,
    calibrate,
)
from engine.mean_pb import blend, frontier_stats, spectral_strength
from engine.region_tree import absorb_small_regions
from engine.ucm import ucm_image

FEATURE_NAMES = (
    "mean strength",
    "mean crest",
    "max strength",
    "spectral",
    "log length",
    "log min area",
    "log max area",
    "lab distance",
    "sqrt chi2 L",
    "sqrt chi2 a",
    "sqrt chi2 b",
    "orientation agreement",
    "hand-set value",
)
MAP_FEATURES = (0, 1, 2, 3)  # what the detector's map and the spectral step say
HAND_SET = 12
MID_LAMBDA = 0.45  # the ``mid`` variants' level: below the default's best λ (0.62)


# --- features -------------------------------------------------------------------------------


def region_histograms(values: np.ndarray, region: np.ndarray, n: int, bins: int, lo, hi):
    """(n, bins) float64: each region's normalised histogram of the pixel ``values`` (linear
    soft bins over [lo, hi]); ``region`` (pixels,) int64 region id per pixel."""
    x = np.clip((values - lo) / (hi - lo) * bins - 0.5, 0, bins - 1)
    i0 = np.floor(x).astype(np.int64)
    i1 = np.minimum(i0 + 1, bins - 1)
    f = x - i0
    h = np.bincount(region * bins + i0, weights=1.0 - f, minlength=n * bins)
    h += np.bincount(region * bins + i1, weights=f, minlength=n * bins)
    h = h.reshape(n, bins)
    return h / np.maximum(h.sum(axis=1, keepdims=True), 1e-12)


def chi2(h: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """χ² distance between the histograms of regions src[i] and dst[i], (E,) in [0, 1]."""
    a, b = h[src], h[dst]
    return 0.5 * ((a - b) ** 2 / np.maximum(a + b, 1e-12)).sum(axis=1)


def colour_features(image: np.ndarray, region: np.ndarray, n: int, src, dst) -> np.ndarray:
    """(E, 4): Lab mean distance / 100 and √χ² of the L, a, b histograms between the regions
    src[i], dst[i] of the per-pixel ``region`` ids."""
    lab = cv2.cvtColor(image.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab).reshape(-1, 3)
    lab = lab.astype(np.float64)
    area = np.maximum(np.bincount(region, minlength=n), 1).astype(np.float64)
    means = np.stack([np.bincount(region, lab[:, k], n) for k in range(3)], axis=1)
    means /= area[:, None]
    dist = np.sqrt(((means[src] - means[dst]) ** 2).sum(axis=1)) / 100.0
    hists = [
        region_histograms(lab[:, 0], region, n, 12, 0.0, 100.0),
        region_histograms(lab[:, 1], region, n, 10, -50.0, 70.0),
        region_histograms(lab[:, 2], region, n, 10, -50.0, 70.0),
    ]
    return np.stack([dist] + [np.sqrt(chi2(h, src, dst)) for h in hists], axis=1)


def _crack_normal_agreement(shape: tuple[int, int], normal: np.ndarray) -> np.ndarray:
    """Per 4-adjacency edge: |cos| of the angle between the detector's normal and the crack's
    (0 for a right neighbour, π/2 for a lower one), higra's edge order."""
    h, w = shape
    kind = np.full((h, w, 2), np.nan)
    kind[:, :-1, 0] = 0.0
    kind[:-1, :, 1] = 1.0
    kind = kind.reshape(-1)
    kind = kind[~np.isnan(kind)]
    return np.abs(np.cos(grid_edge_orientations(normal) - kind * np.pi / 2))


def leaf_record(image: np.ndarray, gts: list[np.ndarray], label_tol: float) -> dict:
    """The default pipeline's leaf regions of one image with their frontiers' features
    (E, len(FEATURE_NAMES)), labels (E,) and what rebuilding a hierarchy needs."""
    strength, normal = edges.edge_strength_and_normal(image)
    shape = strength.shape
    graph = grid_graph(shape)
    weights = grid_edge_weights(strength)
    crest = edges.non_maximum_suppression(strength, normal)
    crest_w = grid_edge_weights(cv2.dilate(crest, np.ones((3, 3), np.uint8)))
    front_w = (1.0 - CREST_MIX) * weights + CREST_MIX * crest_w  # = hierarchy.frontier_map
    rag = hg.make_region_adjacency_graph_from_labelisation(
        graph, hg.labelisation_watershed(graph, weights)
    )
    vmap = np.asarray(hg.CptRegionAdjacencyGraph.get_vertex_map(rag))
    mean, length, area = frontier_stats(rag, front_w)
    spb = spectral_strength(rag, mean, length, area)
    hand = blend(mean, spb, SPECTRAL_WEIGHT)
    src, dst = (np.asarray(x, np.int64) for x in rag.edge_list())
    acc = hg.Accumulators

    def on_frontiers(accumulator, w):
        return np.asarray(hg.rag_accumulate_on_edges(rag, accumulator, w))

    amin, amax = np.minimum(area[src], area[dst]), np.maximum(area[src], area[dst])
    x = np.column_stack(
        [
            on_frontiers(acc.mean, weights),
            on_frontiers(acc.mean, crest_w),
            on_frontiers(acc.max, weights),
            spb,
            np.log(length),
            np.log(amin),
            np.log(amax),
            colour_features(image, vmap, len(area), src, dst),
            on_frontiers(acc.mean, _crack_normal_agreement(shape, normal)),
            hand,
        ]
    )
    gs, gd = graph.edge_list()
    near = np.zeros(len(gs))
    for gt in gts:
        d = cv2.distanceTransform((~gt).astype(np.uint8), cv2.DIST_L2, 5).reshape(-1)
        near += np.minimum(d[gs], d[gd]) <= label_tol
    y = on_frontiers(acc.mean, near / len(gts))
    return dict(x=x, y=y, length=length, area=area, src=src, dst=dst, vmap=vmap, shape=shape)


# --- the model ------------------------------------------------------------------------------


def fit_logistic(x: np.ndarray, y: np.ndarray, w: np.ndarray, l2: float = 1e-3, iters: int = 50):
    """Logistic regression of soft labels y ∈ [0, 1] on x (N, F), sample weights w (N,).

    Features are standardised; Newton's method on the weighted cross-entropy + l2 · |β|²/2
    (no penalty on the intercept). Deterministic. Returns (mean, scale, β (F + 1,), last the
    intercept).
    """
    mu, sd = x.mean(axis=0), x.std(axis=0) + 1e-12
    z = np.column_stack([(x - mu) / sd, np.ones(len(x))])
    beta = np.zeros(z.shape[1])
    w = w / w.mean()
    penalty = l2 * np.r_[np.ones(len(beta) - 1), 0.0]
    for _ in range(iters):
        p = 1.0 / (1.0 + np.exp(-z @ beta))
        grad = z.T @ (w * (p - y)) / len(y) + penalty * beta
        hess = (z * (w * p * (1 - p))[:, None]).T @ z / len(y) + np.diag(penalty)
        step = np.linalg.solve(hess, grad)
        beta -= step
        if np.abs(step).max() < 1e-9:
            break
    return mu, sd, beta


def predict(model, x: np.ndarray) -> np.ndarray:
    """Probabilities (N,) of a :func:`fit_logistic` model."""
    mu, sd, beta = model
    return 1.0 / (1.0 + np.exp(-(((x - mu) / sd) @ beta[:-1] + beta[-1])))


# --- hierarchies from frontier values ------------------------------------------------------


def _leaf_graph(n: int, src, dst):
    g = hg.UndirectedGraph(n)
    g.add_edges(src, dst)
    return g


def _finish(rec: dict, tree, alt) -> tuple:
    """The engine's small-region absorption on a tree over the leaves: (group per leaf,
    number of groups, pairs a, b, their ultrametric values)."""
    shape = rec["shape"]
    graph = _leaf_graph(len(rec["area"]), rec["src"], rec["dst"])
    min_area = int(AUTO_MIN_AREA * shape[0] * shape[1])
    return absorb_small_regions(tree, np.asarray(alt, np.float64), graph, rec["vmap"], min_area)


def _hierarchy(rec: dict, group, n, a, b, lam) -> Hierarchy:
    a, b = a.astype(np.int32), b.astype(np.int32)
    order = np.lexsort((b, a))
    labels = group[rec["vmap"]].reshape(rec["shape"]).astype(np.int32)
    s = np.maximum(np.asarray(lam, np.float32)[order], np.float32(1e-6))
    return Hierarchy(labels, n, a[order], b[order], s, np.zeros(1, np.int64), np.zeros(1))


def leaf_hierarchy(rec: dict, values: np.ndarray, gain: float = 1.0) -> Hierarchy:
    """Average linkage of ``values`` on the leaf frontiers, the engine's absorption of small
    regions and calibration (altitudes × ``gain`` first)."""
    graph = _leaf_graph(len(rec["area"]), rec["src"], rec["dst"])
    tree, alt = hg.binary_partition_tree_average_linkage(graph, values, rec["length"])
    group, n, a, b, sal = _finish(rec, tree, np.asarray(alt) * gain)
    return _hierarchy(rec, group, n, a, b, calibrate(sal))


def mid_record(rec: dict, image: np.ndarray, level: float = MID_LAMBDA) -> dict:
    """The default hierarchy cut at λ = ``level``: its regions' frontiers, with features
    (frontier ones length-averaged from the leaves', colour ones of the whole regions) and
    labels, plus the default's pairs and strengths below the level."""
    graph = _leaf_graph(len(rec["area"]), rec["src"], rec["dst"])
    hand = rec["x"][:, HAND_SET]
    tree, alt = hg.binary_partition_tree_average_linkage(graph, hand, rec["length"])
    group, n, a, b, sal = _finish(rec, tree, alt)
    lam = calibrate(sal)
    inside = lam <= level
    adj = sp.coo_matrix((np.ones(int(inside.sum())), (a[inside], b[inside])), shape=(n, n))
    n_mid, mid = connected_components(adj, directed=False)
    ma, mb = mid[group[rec["src"]]], mid[group[rec["dst"]]]
    between = ma != mb
    key = np.minimum(ma, mb)[between].astype(np.int64) * n_mid + np.maximum(ma, mb)[between]
    keys, inv = np.unique(key, return_inverse=True)
    x, length = rec["x"][between], rec["length"][between]
    total = np.bincount(inv, length, len(keys))

    def mean(v):
        return np.bincount(inv, v * length, len(keys)) / total

    largest = np.full(len(keys), -np.inf)
    np.maximum.at(largest, inv, x[:, 2])
    pixels = mid[group[rec["vmap"]]]
    area = np.bincount(pixels, minlength=n_mid).astype(np.float64)
    src, dst = keys // n_mid, keys % n_mid
    feats = np.column_stack(
        [
            mean(x[:, 0]),
            mean(x[:, 1]),
            largest,
            mean(x[:, 3]),
            np.log(total),
            np.log(np.minimum(area[src], area[dst])),
            np.log(np.maximum(area[src], area[dst])),
            colour_features(image, pixels, n_mid, src, dst),
            mean(x[:, 11]),
            mean(x[:, HAND_SET]),
        ]
    )
    out = dict(x=feats, y=mean(rec["y"][between]), length=total, src=src, dst=dst)
    out.update(n_mid=n_mid, mid=mid, group=group, n=n, a=a, b=b, lam=lam, level=level)
    return out


def mid_hierarchy(rec: dict, m: dict, values: np.ndarray) -> Hierarchy:
    """The default hierarchy below ``m['level']``; above it, average linkage of ``values``
    (in [0, 1]) on the mid regions, mapped to λ in (level, 0.99]."""
    a, b, lam = m["a"], m["b"], m["lam"].copy()
    ma, mb = m["mid"][a], m["mid"][b]
    between = ma != mb
    if between.any():
        graph = _leaf_graph(m["n_mid"], m["src"], m["dst"])
        tree, alt = hg.binary_partition_tree_average_linkage(graph, values, m["length"])
        merged = np.asarray(alt)[tree.lowest_common_ancestor(m["src"], m["dst"])]
        lo, hi = np.minimum(ma, mb)[between], np.maximum(ma, mb)[between]
        key = lo.astype(np.int64) * m["n_mid"] + hi
        own = m["src"].astype(np.int64) * m["n_mid"] + m["dst"]  # sorted (np.unique)
        level = m["level"]
        v = np.clip(merged[np.searchsorted(own, key)], 0.0, 1.0)
        lam[between] = level + 1e-4 + (0.99 - level - 1e-4) * v
    # the two parts together are ultrametric (every value above the level exceeds every one
    # below); a canonical tree makes the pair values exactly so
    graph = _leaf_graph(m["n"], a, b)
    tree, alt = hg.bpt_canonical(graph, lam)
    lam = np.asarray(alt)[tree.lowest_common_ancestor(a, b)]
    return _hierarchy(rec, m["group"], m["n"], np.minimum(a, b), np.maximum(a, b), lam)


# --- variants and evaluation ----------------------------------------------------------------

FOLDS = ((range(0, 20, 2), range(1, 20, 2)), (range(1, 20, 2), range(0, 20, 2)))
ALL = tuple(range(len(FEATURE_NAMES)))
VARIANTS = {
    # name: (place, feature columns or None for the hand-set value unchanged)
    "hand-set (default)": ("leaf", None),
    "leaf: map features": ("leaf", MAP_FEATURES),
    "leaf: all features": ("leaf", ALL[:-1]),
    "leaf: all + hand-set": ("leaf", ALL),
    "mid: hand-set (= default)": ("mid", None),
    "mid: all features": ("mid", ALL[:-1]),
    "mid: all + hand-set": ("mid", ALL),
}


def held_out_hierarchies(leaves, mids, place, cols, l2=1e-3):
    """One hierarchy per image, its values predicted by the model fitted on the other fold;
    also the two fitted models."""
    recs = leaves if place == "leaf" else mids
    values: list = [None] * len(recs)
    models = []
    for train, test in FOLDS:
        if cols is None:
            for i in test:
                values[i] = recs[i]["x"][:, HAND_SET]
            continue
        x = np.concatenate([recs[i]["x"][:, cols] for i in train])
        y = np.concatenate([recs[i]["y"] for i in train])
        w = np.concatenate([recs[i]["length"] for i in train])
        models.append(fit_logistic(x, y, w, l2))
        for i in test:
            values[i] = predict(models[-1], recs[i]["x"][:, cols])
    if place == "leaf":
        # probabilities × 0.6 put the best threshold well inside calibrate()'s linear range
        gain = 1.0 if cols is None else 0.6
        return [leaf_hierarchy(r, v, gain) for r, v in zip(leaves, values, strict=True)], models
    return [mid_hierarchy(r, m, v) for r, m, v in zip(leaves, mids, values, strict=True)], models


class _Precomputed:
    """A bench variant that hands out precomputed UCMs in dataset order."""

    def __init__(self, ucms):
        self.ucms = iter(ucms)

    def __call__(self, image):
        return next(self.ucms)


def _proxy_job(job):
    ucm, gts = job
    tol = MAX_DIST * float(np.hypot(*ucm.shape))
    dist = [cv2.distanceTransform((~g).astype(np.uint8), cv2.DIST_L2, 5) for g in gts]
    return np.stack([proxy_counts(thin(ucm >= t), dist, tol) for t in np.arange(1, 100) / 100])


def proxy_scores(ucms, dataset, pool) -> dict:
    """The bench's distance-transform upper bound: ODS of all / even / odd images."""
    counts = np.stack(pool.map(_proxy_job, [(u, d[2]) for u, d in zip(ucms, dataset, strict=True)]))

    def ods(c):
        return float(prf(c.sum(axis=0))[2].max())

    return {"ods": ods(counts), "ods_folds": [ods(counts[0::2]), ods(counts[1::2])]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--label-tol", type=float, default=1.0, help="px (default 1)")
    ap.add_argument("--proxy", action="store_true", help="upper-bound scoring (faster)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.variants.split(",") if n.strip()]
    unknown = [n for n in names if n not in VARIANTS]
    if unknown or not (args.data / "images").is_dir():
        print(f"unknown variants {unknown} or no data at {args.data}", file=sys.stderr)
        return 2
    dataset = load_dataset(args.data)
    print(f"{len(dataset)} images; labels: frontier share within {args.label_tol} px of a human")
    leaves = [leaf_record(im, gts, args.label_tol) for _, im, gts in dataset]
    mids = [mid_record(r, im) for r, (_, im, _) in zip(leaves, dataset, strict=True)]
    with Pool(args.workers) as pool:
        for name in names:
            place, cols = VARIANTS[name]
            hiers, models = held_out_hierarchies(leaves, mids, place, cols)
            ucms = [ucm_image(h) for h in hiers]
            if args.proxy:
                r = proxy_scores(ucms, dataset, pool)
                extra = ""
            else:
                r = evaluate(_Precomputed(ucms), dataset, pool)
                extra = f" (P {r['p']:.3f} R {r['r']:.3f} at {r['threshold']:.3g})"
                extra += f" OIS {r['ois']:.3f}"
            even, odd = r["ods_folds"]
            print(
                f"{name:28s} ODS {r['ods']:.3f}{extra}  held-out folds even {even:.3f} / "
                f"odd {odd:.3f}  CV {(even + odd) / 2:.3f}",
                flush=True,
            )
            for fold, model in zip(("even", "odd"), models, strict=False):
                weights = ", ".join(f"{b:+.2f}" for b in model[2])
                print(f"    fitted on the {fold} images: standardised β = [{weights}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
