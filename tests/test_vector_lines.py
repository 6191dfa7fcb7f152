"""Thin lines as stroked centre lines with a width, and the lineart preset that draws them."""

from __future__ import annotations

import re

import cv2
import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from bench.svg_raster import rasterize
from engine.centre_lines import centre_lines
from engine.core import apply_event, initial_state, prepare, render_svg
from engine.presets import PRESETS, svg_options
from tests.vector_support import INK, LINES, lines_image


def _line(cl, k):
    return cl.points[cl.offsets[k] : cl.offsets[k + 1]]


def test_lines_1_2_3_px_wide_are_one_centre_line_each_with_their_width():
    _, masks = lines_image()
    cl = centre_lines(np.logical_or.reduce(masks))
    assert cl.n_lines == len(LINES)
    found = sorted((_line(cl, k)[:, 0].mean(), cl.width[k], k) for k in range(cl.n_lines))
    for (x0, width), (x, got_width, k) in zip(LINES, found, strict=True):
        assert abs(x - (x0 + width / 2)) <= 0.6  # along the line's middle
        assert abs(got_width - width) <= 0.25
        ys = _line(cl, k)[:, 1]
        assert ys.max() - ys.min() >= 0.95 * 100  # the whole 100 px length


def test_blobs_are_not_lines_and_a_ring_is_one_closed_line():
    yy, xx = np.mgrid[0:100, 0:100]
    r = np.hypot(yy - 50, xx - 50)
    assert centre_lines(r < 8).n_lines == 0
    ring = centre_lines((r >= 29) & (r < 31))
    assert ring.n_lines == 1
    pts = _line(ring, 0)
    assert np.allclose(pts[0], pts[-1]) and abs(np.hypot(*(pts - 50.5).T).mean() - 30) < 1
    assert abs(ring.width[0] - 2) <= 0.3


@settings(max_examples=30, deadline=None)
@given(st.floats(0, np.pi), st.integers(1, 3), st.integers(40, 80))
@example(0.75, 1, 40)  # Zhang-Suen's skeleton lost 10 px of this line's start
def test_a_straight_line_at_any_angle_keeps_its_length_and_width(angle, width, length):
    # the pixels whose centres lie within about width / 2 of the segment (a little more, so
    # that a 1 px line is 8-connected at every angle)
    c = np.array([60.5, 60.5])
    u = np.array([np.cos(angle), np.sin(angle)])
    yy, xx = np.mgrid[0:120, 0:120] + 0.5
    rel = np.stack([xx - c[0], yy - c[1]], axis=-1)
    along = rel @ u
    across = np.abs(rel @ np.array([-u[1], u[0]]))
    mask = (np.abs(along) <= length / 2) & (across <= width / 2 + 0.25)
    cl = centre_lines(mask)
    assert cl.n_lines >= 1
    total = sum(np.hypot(*np.diff(_line(cl, k), axis=0).T).sum() for k in range(cl.n_lines))
    assert 0.85 * length <= total <= 1.1 * length
    mean_width = float(np.average(cl.width, weights=np.diff(cl.offsets)))
    assert abs(mean_width - mask.sum() / length) <= 0.75


def test_lineart_strokes_the_lines_with_their_width_in_black_on_white():
    image, masks = lines_image()
    base = prepare(image)
    lam = PRESETS["lineart"].lam
    state = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})[0]
    svg = render_svg(base, state, **svg_options(PRESETS["lineart"]))
    assert (
        "<rect" in svg
        and 'fill="#fff"' in svg
        and set(re.findall(r'stroke="([^"]+)"', svg)) == {"#000"}
    )
    h, w = image.shape[:2]
    got = rasterize(svg, w, h).astype(int).sum(axis=2)
    every = np.logical_or.reduce(masks)
    assert (got[every] < 3 * 100).mean() >= 0.9  # the lines are inked
    far = cv2.dilate(every.astype(np.uint8), np.ones((9, 9), np.uint8)) == 0
    assert (got[far] > 3 * 250).mean() >= 0.97  # the paper around them stays white
    assert INK[0] < 100
