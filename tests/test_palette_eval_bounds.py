"""The bounds bench.palette_eval reports: the nearest colour any optical mix of the wells and
paper can show (the convex hull of their colours), and the nearest mix of two paints."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from bench.palette_eval import hull_projection, two_paint_projection
from tests.hardcopy_support import BRUSH_Z_WELLS

PAPER = np.array([255.0, 255.0, 255.0])
PALETTE = np.vstack([BRUSH_Z_WELLS.astype(np.float64), PAPER])
COLOURS = arrays(np.float64, (40, 3), elements=st.floats(0, 255))


@settings(max_examples=25, deadline=None)
@given(COLOURS, st.integers(0, 2**32 - 1))
def test_the_hull_projection_is_the_nearest_mix_of_the_paints(x, seed):
    """No convex mix of the paints (sampled at random, and every pair at 101 shares) is nearer
    a colour than its hull projection, and the projection is itself such a mix (inside the
    hull: a mix of the paints at non-negative weights summing to 1, found by least squares)."""
    p = hull_projection(x, PALETTE)
    d_hull = ((p - x) ** 2).sum(1)
    rng = np.random.default_rng(seed)
    weights = rng.dirichlet(np.full(len(PALETTE), 0.3), 4000)
    t = np.linspace(0, 1, 101)[:, None]
    pairs = [a + t * (b - a) for i, a in enumerate(PALETTE) for b in PALETTE[i + 1 :]]
    mixes = np.vstack([weights @ PALETTE, *pairs])
    d_mix = ((x[:, None, :] - mixes[None]) ** 2).sum(2).min(1)
    assert np.all(d_hull <= d_mix + 1e-6)
    # a colour inside the hull stays where it is
    assert np.allclose(hull_projection(weights[:50] @ PALETTE, PALETTE), weights[:50] @ PALETTE)


@settings(max_examples=25, deadline=None)
@given(COLOURS)
def test_two_paints_are_no_nearer_than_any_mix_and_exact_on_their_own_mixes(x):
    two = two_paint_projection(x, BRUSH_Z_WELLS, PAPER, 0.25)
    hull = hull_projection(x, PALETTE)
    assert np.all(((two - x) ** 2).sum(1) >= ((hull - x) ** 2).sum(1) - 1e-6)
    # red at 40 % over the yellow well, and 10 % black over paper (below the least cover)
    red_on_yellow = BRUSH_Z_WELLS[3] + 0.4 * (BRUSH_Z_WELLS[2].astype(float) - BRUSH_Z_WELLS[3])
    got = two_paint_projection(red_on_yellow, BRUSH_Z_WELLS, PAPER, 0.25)
    assert np.allclose(got, red_on_yellow)
    faint = PAPER + 0.1 * (BRUSH_Z_WELLS[0] - PAPER)
    got = two_paint_projection(faint, BRUSH_Z_WELLS, PAPER, 0.25)
    assert np.linalg.norm(got - faint) > 1.0
