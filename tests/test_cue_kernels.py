"""The cue kernels compute the numpy expressions they replace to the last bit."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data

from engine.cue_forms import cie_lab
from engine.cue_kernels import block_means, dot_products, einsum_term_order, nearest_centres
from engine.textons import kmeans, texton_filter_bank


@pytest.mark.parametrize("d", [1, 3, 4, 5, 10, 16, 17, 33])
def test_dot_products_sum_in_einsums_order(d):
    """Every dot product equals numpy's float32 einsum bit for bit, whatever the length
    (below, at and past einsum's unrolled block of 16)."""
    rng = np.random.default_rng(d)
    x = rng.standard_normal((200, d)).astype(np.float32)
    c = rng.standard_normal((6, d)).astype(np.float32)
    got = dot_products(x, np.ascontiguousarray(c.T), einsum_term_order(d))
    assert np.array_equal(got, np.einsum("ij,kj->ik", x, c))


def _numpy_nearest(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    c = centres.astype(np.float32)
    cross = np.einsum("ij,kj->ik", x.astype(np.float32), c)
    return np.argmin((c * c).sum(axis=1)[None, :] - 2.0 * cross, axis=1)


@pytest.mark.parametrize("cue", ["colour", "texture"])
def test_nearest_centres_match_numpys_argmin(cue):
    """The labels of astronaut's pixels (Lab colours, 32 clusters; filter-bank responses,
    16 textons) are numpy's argmin of |c|² − 2 x·c, ties to the first centre included."""
    lab = cie_lab(skimage.data.astronaut()[::4, ::4])
    feats = lab if cue == "colour" else texton_filter_bank(lab[..., 0] / 100.0)
    x = np.ascontiguousarray(feats.reshape(-1, feats.shape[2]), dtype=np.float32)
    centres = kmeans(x[::7], 32 if cue == "colour" else 16).astype(np.float32)
    centres[1] = centres[0]  # a tie: both take centre 0's pixels, numpy gives them to 0
    norms = (centres * centres).sum(axis=1)
    order = einsum_term_order(x.shape[1])
    got = nearest_centres(x, np.ascontiguousarray(centres.T), norms, order)
    assert np.array_equal(got, _numpy_nearest(x, centres))
    assert not np.any(got == 1)


def _numpy_block_mean(x: np.ndarray, f: int) -> np.ndarray:
    h, w = x.shape[:2]
    hh, ww = -(-h // f) * f, -(-w // f) * f
    x = np.pad(x, ((0, hh - h), (0, ww - w), (0, 0)), mode="edge")
    return x.reshape(hh // f, f, ww // f, f, x.shape[2]).mean(axis=(1, 3), dtype=np.float32)


@pytest.mark.parametrize(("shape", "f"), [((64, 64, 6), 2), ((61, 50, 16), 4), ((33, 70, 3), 8)])
def test_block_means_match_numpys_mean(shape, f):
    """Block means equal numpy's mean over the blocks, sides that f does not divide
    extended by their last row and column."""
    x = np.random.default_rng(f).random(shape, dtype=np.float32) * 7.0
    got = block_means(x, f)
    assert got.shape == (-(-shape[0] // f), -(-shape[1] // f), shape[2])
    assert np.array_equal(got, _numpy_block_mean(x, f))
