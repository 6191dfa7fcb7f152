"""The edge strength map: range and shape, known boundaries, texture boundaries, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.ndimage as ndi
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from engine import edges
from engine.errors import InputError
from tests.edges_support import boundary_mask, shapes_image, small_astronaut


def test_shape_dtype_range_on_a_photo():
    img = small_astronaut()
    s = edges.edge_strength(img)
    assert s.shape == img.shape[:2] and s.dtype == np.float32
    assert np.isfinite(s).all() and s.min() >= 0.0 and 0.3 < s.max() <= 1.0


def test_strength_is_in_absolute_units():
    # Not stretched per image: the same picture at a third of its contrast has weaker edges
    # (a per-image normalisation would give both a maximum of 1).
    img = small_astronaut()
    faint = np.rint(128 + (img.astype(np.float64) - 128) / 3).astype(np.uint8)
    s, f = edges.edge_strength(img), edges.edge_strength(faint)
    assert f.max() < 0.9 * s.max()
    assert np.percentile(f, 90) < 0.9 * np.percentile(s, 90)


def test_deterministic():
    img = small_astronaut()
    assert np.array_equal(edges.edge_strength(img), edges.edge_strength(img.copy()))


def test_known_boundaries_are_strong_and_interiors_weak():
    img, truth = shapes_image()
    s = edges.edge_strength(img)
    bd = boundary_mask(truth)
    interior = ndi.distance_transform_edt(~bd) >= 8
    inner_median, inner_p99 = np.percentile(s[interior], [50, 99])
    for k in range(1, 5):  # every shape, down to the weakest square, stands out all round
        ring = bd & ndi.binary_dilation(truth == k) & ndi.binary_dilation(truth != k)
        assert np.median(s[ring]) > 1.8 * inner_median, k
        # and at least 90 % of its boundary is above the interior's 99th percentile
        assert (s[ring] > inner_p99).mean() > 0.9, k


def test_strength_peaks_on_the_true_boundary():
    """Across a vertical step, the strength's maximum lies within a pixel of the step."""
    img = np.full((64, 64, 3), 80, np.uint8)
    img[:, 32:] = 170
    s = edges.edge_strength(img)
    peaks = np.argmax(s[8:-8], axis=1)
    assert np.all((peaks >= 31) & (peaks <= 32))


def stripes(n: int, vertical: bool, period: int = 4) -> np.ndarray:
    idx = np.arange(n)
    wave = np.where((idx // (period // 2)) % 2 == 0, 70, 170).astype(np.uint8)
    return np.tile(wave[None, :], (n, 1)) if vertical else np.tile(wave[:, None], (1, n))


def test_texture_boundary_between_equal_mean_textures():
    """Vertical stripes | horizontal stripes: the same mean and histogram, only texture differs."""
    n = 96
    grey = np.where(np.arange(n)[None, :] < n // 2, stripes(n, True), stripes(n, False))
    img = np.repeat(grey[..., None], 3, axis=2)
    s = edges.builtin_strength(img)
    columns = s[10:-10].mean(axis=0)
    seam = columns[n // 2 - 3 : n // 2 + 3].max()
    inside = np.r_[columns[12 : n // 2 - 12], columns[n // 2 + 12 : -12]]
    assert seam > 2.0 * inside.mean()
    assert seam > inside.max()
    # without the texture cue the seam is no longer the strongest thing in the image
    plain = edges.builtin_strength(img, edges.PbParams(weight_texture=0.0))[10:-10].mean(axis=0)
    assert plain[n // 2 - 3 : n // 2 + 3].max() < 2.0 * plain[12 : n // 2 - 12].mean()


def test_thin_keeps_a_subset_of_ridge_pixels():
    img, _ = shapes_image(96)
    s = edges.edge_strength(img)
    t = edges.thin(s)
    assert t.shape == s.shape and t.dtype == np.float32
    kept = t > 0
    assert np.array_equal(t[kept], s[kept])
    assert 0 < kept.mean() < 0.6


@pytest.mark.parametrize("angle", [0, 30, 60, 90, 135])
def test_normal_is_across_a_straight_boundary(angle):
    """A straight step at any angle: the detector's normal and the map's ridge normal point
    across it, and suppression leaves a line about one pixel wide on it."""
    n = 96
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float64)
    t = np.deg2rad(angle)
    d = (xx - n / 2) * np.cos(t) + (yy - n / 2) * np.sin(t)
    # a moderate step (a saturated one flattens every cue's χ² into a plateau at 1)
    noise = np.random.default_rng(angle).normal(0.0, 2.0, d.shape)
    grey = np.clip(np.where(d > 0, 140, 115) + noise, 0, 255).astype(np.uint8)
    img = np.repeat(grey[..., None], 3, axis=2)
    s, normal = edges.edge_strength_and_normal(img)
    assert np.array_equal(s, edges.edge_strength(img))
    disc = np.hypot(xx - n / 2, yy - n / 2) < 30
    near = (np.abs(d) < 1.0) & disc

    def error(theta):
        e = np.abs(np.mod(theta[near] - t + np.pi / 2, np.pi) - np.pi / 2)
        return np.rad2deg(np.median(e))

    assert error(normal) < 5.0
    assert error(edges.ridge_orientation(s)) < 5.0
    # suppression keeps the step's crest
    kept = edges.thin(s) > 0
    on = (np.abs(d) <= 1.5) & disc
    assert kept[on].sum() >= 0.8 * 60  # the step is 60 px long inside the disc


def test_kmeans_recovers_separated_clusters_deterministically():
    rng = np.random.default_rng(3)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    x = np.concatenate([c + rng.normal(0, 0.3, (200, 2)) for c in centres])
    found = edges.kmeans(x, 3)
    assert np.array_equal(found, edges.kmeans(x, 3))
    dist = np.linalg.norm(found[:, None] - centres[None], axis=2)
    assert np.all(dist.min(axis=0) < 0.2)


def test_reweighting_brings_out_a_thin_line():
    """A one-pixel line: the 3×3 re-weighting sharpens its response relative to the plain map."""
    img = np.full((64, 64, 3), 120, np.uint8)
    img[:, 32] = 200
    raw = edges.builtin_strength(img)
    out = edges.reweight_local_gradient(raw, img, 0.5)
    band = slice(8, -8)
    assert out[band, 30:35].mean() / out[band, 10:20].mean() > (
        raw[band, 30:35].mean() / raw[band, 10:20].mean()
    )


@settings(max_examples=15, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(2, 24), st.integers(2, 24), st.just(3))))
def test_any_small_image_gives_a_valid_map(img):
    s = edges.edge_strength(img)
    assert s.shape == img.shape[:2] and s.dtype == np.float32
    assert np.isfinite(s).all() and 0.0 <= s.min() and s.max() <= 1.0


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((10, 10), np.uint8),
        np.zeros((10, 10, 4), np.uint8),
        np.zeros((10, 10, 3), np.float32),
        np.zeros((1, 10, 3), np.uint8),
        "not an image",
    ],
)
def test_bad_images_are_refused(bad):
    with pytest.raises(InputError):
        edges.edge_strength(bad)


def test_bad_detector_choices_are_refused(tmp_path):
    img = small_astronaut(32)
    with pytest.raises(InputError, match="unknown edge detector"):
        edges.edge_strength(img, "sobel")
    with pytest.raises(InputError, match="se-model"):
        edges.edge_strength(img, "se")
    with pytest.raises(InputError, match="not found"):
        edges.edge_strength(img, "se", tmp_path / "missing.yml.gz")
    with pytest.raises(InputError, match="a folder, not a Structured Edges model file"):
        edges.edge_strength(img, "se", tmp_path)
    bogus = tmp_path / "bogus.yml.gz"
    bogus.write_bytes(b"this is not a model")
    with pytest.raises(InputError, match="not a Structured Edges model"):
        edges.edge_strength(img, "se", bogus)
