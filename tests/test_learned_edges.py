"""The learned boundary detector (bench/learned_edges.py) and its features."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bench import learned_edges as le
from engine import edges
from engine.errors import InputError


def shapes_image(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A 160×200 picture of a disc and a rectangle on a noisy ground, and its true boundary
    pixels (bool: the label changes between 4-neighbours)."""
    h, w = 160, 200
    labels = np.zeros((h, w), np.int32)
    yy, xx = np.mgrid[0:h, 0:w]
    labels[(yy - 70) ** 2 + (xx - 60) ** 2 <= 35**2] = 1
    labels[30:130, 120:180] = 2
    colours = np.array([[90, 110, 140], [200, 80, 60], [60, 170, 90]], np.float64)
    rng = np.random.default_rng(seed)
    img = colours[labels] + rng.normal(0.0, 6.0, (h, w, 3))
    image = np.clip(img, 0, 255).astype(np.uint8)
    boundary = np.zeros((h, w), bool)
    boundary[:, :-1] |= labels[:, :-1] != labels[:, 1:]
    boundary[:-1, :] |= labels[:-1, :] != labels[1:, :]
    return image, boundary


def test_cue_scale_tensors_sum_to_pb_tensor_exactly():
    image, _ = shapes_image()
    forms = edges.cue_scale_tensors(image)
    assert list(forms) == list(edges.CUE_NAMES)
    assert all(len(f) == 3 for f in forms.values())
    for got, want in zip(edges.combine_cue_forms(forms), edges.pb_tensor(image), strict=True):
        assert got.dtype == np.float32
        assert np.array_equal(got, want)
    params = edges.PbParams(weight_texture=0.0, weight_l=2.0)
    got = edges.combine_cue_forms(edges.cue_scale_tensors(image, params), params)
    for g, w in zip(got, edges.pb_tensor(image, params), strict=True):
        assert np.array_equal(g, w)


@pytest.mark.parametrize("cues", [False, True])
def test_features_layout_and_the_builtin_map(cues):
    image, _ = shapes_image()
    x, strength, theta = le.features(image, cues=cues)
    assert x.shape == image.shape[:2] + (len(le.feature_names(cues)),)
    assert x.dtype == np.float32 and np.isfinite(x).all()
    assert np.array_equal(strength, edges.builtin_strength(image))
    assert np.array_equal(theta, edges.edge_strength_and_normal(image)[1])
    assert np.array_equal(x[..., le.feature_names(cues).index("strength")], strength)
    crest = x[..., le.feature_names(cues).index("crest")]
    assert set(np.unique(crest)) <= {0.0, 1.0}


def test_shipped_model_loads_and_matches_the_features():
    model = le.load_model()
    names = le.feature_names(bool(model.meta.get("cues", False)))
    assert model.meta["features"] == names
    assert model.w1.shape == (len(model.b1), len(names))
    assert np.isfinite(model.w1).all() and np.all(model.scale > 0)


def test_synthetic_shapes_get_their_true_boundaries():
    image, boundary = shapes_image()
    prob, theta = le.learned_strength_and_normal(image)
    assert prob.shape == boundary.shape and prob.dtype == np.float32
    assert prob.min() >= 0.0 and prob.max() <= 1.0
    near = cv2.dilate(boundary.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    far = cv2.dilate(boundary.astype(np.uint8), np.ones((15, 15), np.uint8)) == 0
    far[:8], far[-8:], far[:, :8], far[:, -8:] = False, False, False, False
    # every true boundary pixel has a strong response within 2 px; the flat insides stay low
    strong = cv2.dilate((prob > 0.5).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert strong[boundary].mean() > 0.95
    assert np.percentile(prob[far], 99) < 0.1
    assert prob[near].max() > 0.8
    # thinned across the normal, the crests lie on the true boundaries
    crests = edges.thin(prob, theta) > 0.5
    on_truth = cv2.dilate(boundary.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert on_truth[crests].mean() > 0.95


def test_inference_is_deterministic_and_on_its_grid():
    image, _ = shapes_image(seed=3)
    a, ta = le.learned_strength_and_normal(image)
    b, tb = le.learned_strength_and_normal(image.copy())
    assert a.tobytes() == b.tobytes() and ta.tobytes() == tb.tobytes()
    steps = a.astype(np.float64) / le.GRID
    assert np.array_equal(steps, np.round(steps))


def test_compiled_perceptron_matches_a_float64_reference():
    rng = np.random.default_rng(1)
    f, hidden = 7, 5
    model = le.EdgeModel(
        rng.normal(0, 1, f),
        rng.uniform(0.5, 2.0, f),
        rng.normal(0, 1, (hidden, f)),
        rng.normal(0, 1, hidden),
        rng.normal(0, 1, hidden),
        0.3,
    )
    x = rng.normal(0, 2, (500, f)).astype(np.float32)
    z = (x.astype(np.float64) - model.mean) / model.scale
    o = np.maximum(z @ model.w1.T + model.b1, 0.0) @ model.w2 + model.b2
    want = 1.0 / (1.0 + np.exp(-o))
    got = model.predict(x)
    assert np.abs(got - want).max() <= le.GRID
    # rows are independent of each other and of the batch they come in
    assert np.array_equal(model.predict(x[123:124]), got[123:124])
    grid = model.predict(x.reshape(20, 25, f))
    assert grid.shape == (20, 25) and np.array_equal(grid.reshape(-1), got)


def test_model_json_round_trip_is_exact(tmp_path):
    model = le.load_model()
    path = tmp_path / "m.json"
    model.save(path)
    again = le.load_model(path)
    for k in ("mean", "scale", "w1", "b1", "w2"):
        assert np.array_equal(getattr(again, k), getattr(model, k))
    assert again.b2 == model.b2 and again.meta == model.meta
    with pytest.raises(InputError):
        le.load_model(tmp_path / "missing.json")
    with pytest.raises(InputError):
        model.predict(np.zeros((3, len(model.mean) + 1), np.float32))


def test_large_images_are_analysed_at_the_analysis_side():
    image, _ = shapes_image()
    big = cv2.resize(image, (1000, 800), interpolation=cv2.INTER_LINEAR)
    prob, theta = le.learned_strength_and_normal(big)
    assert prob.shape == (800, 1000) and theta.shape == (800, 1000)
    assert theta.min() >= 0.0 and theta.max() < np.pi + 1e-6


def test_fit_mlp_learns_a_nonlinear_rule_and_the_logistic_case_is_linear():
    from bench.fit_edge_model import fit_mlp

    rng = np.random.default_rng(0)
    x = rng.normal(0, 1, (20000, 3)).astype(np.float32)
    y = (np.abs(x[:, 0]) > 1.0).astype(np.float32)  # not linearly separable
    mlp = fit_mlp(x, y, hidden=8, epochs=30, batch=256, lr=1e-2, l2=1e-4)
    acc = ((mlp.predict(x) > 0.5) == (y > 0.5)).mean()
    assert acc > 0.95
    lin = fit_mlp(x, (x[:, 1] > 0).astype(np.float32), hidden=0)
    assert ((lin.predict(x) > 0.5) == (x[:, 1] > 0)).mean() > 0.97
    # the logistic model, written as a perceptron, is linear in its inputs
    z = (x[:5].astype(np.float64) - lin.mean) / lin.scale
    o = np.maximum(z @ lin.w1.T + lin.b1, 0) @ lin.w2 + lin.b2
    assert np.allclose(o, z @ (lin.w1[0] * lin.w2[0]) + lin.b1[0] * lin.w2[0] + lin.b2)


def test_matched_labels_count_a_parallel_duplicate_as_negative():
    from bench.fit_edge_model import matched_labels

    gt = np.zeros((300, 400), bool)  # tolerance 0.0075 × 500 = 3.75 px
    gt[150, 50:350] = True
    crest = np.zeros_like(gt)
    crest[151, 50:350] = True  # one px off the human boundary: matched
    crest[153, 50:350] = True  # a second, parallel crest within the tolerance: not matched
    crest[200, 50:350] = True  # far from it: not matched
    y = matched_labels(crest, [gt, gt])
    assert y[151, 50:350].mean() > 0.95 and y[153, 50:350].mean() < 0.05
    assert y[200].max() == 0.0
    assert y[~crest].max() == 0.0
