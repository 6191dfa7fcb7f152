"""Curved gradient fills: a gradient's stops fitted by least squares (engine.gradient_curves)."""

from __future__ import annotations

import io

import cairosvg
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from bench.svg_raster import rasterize
from engine.core import apply_event, initial_state, prepare, render_svg
from engine.gradient_curves import CURVE_STOPS, STOP_SPACING, curve_fills
from engine.gradients import (
    COMPACT_MIN_GAIN,
    COMPACT_MIN_SHARE,
    fit_linear_fills,
    gradient_defs,
)
from engine.presets import PRESETS, svg_options
from engine.svg import UNITS_PER_PX
from engine.texture import fill_raster


def _bent_ramp(h: int = 120, w: int = 160) -> np.ndarray:
    """Grey from 40 to 210 along x, rising as the square of x (a shading that bends)."""
    x = 40 + 170 * (np.arange(w) / (w - 1)) ** 2
    return np.repeat(np.repeat(x[None, :, None], h, 0), 3, 2).round().astype(np.uint8)


def _one_region_svg(fills, w: int, h: int) -> str:
    u = UNITS_PER_PX
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
        f'viewBox="0 0 {w * u} {h * u}">' + gradient_defs(fills, u) + f'<rect width="{w * u}" '
        f'height="{h * u}" fill="url(#g0)"/></svg>'
    )


def test_a_bent_ramp_is_one_curved_gradient_within_two_levels():
    image = _bent_ramp()
    h, w = image.shape[:2]
    labels = np.zeros((h, w), np.int64)
    colour = image.reshape(-1, 3).mean(0)[None]
    line = fit_linear_fills(image, labels, 1)
    curved = curve_fills(image, labels, line)
    assert line.region.tolist() == [0] and curved.curved.tolist() == [True]
    # 185 px long (the centroid ± 2 standard deviations of the pixels): every stop it may have
    assert curved.stop_counts.tolist() == [CURVE_STOPS]
    stops = curved.stop_rgb()[0, :, 0].astype(int)
    assert stops.shape[0] == CURVE_STOPS and (np.diff(stops) >= 0).all()
    # the straight gradient misses the bend; the fitted stops follow it
    assert np.abs(fill_raster(labels, colour, line) - image).max() > 8
    assert np.abs(fill_raster(labels, colour, curved) - image).max() <= 2
    # and both renderers paint it so
    svg = _one_region_svg(curved, w, h)
    by_resvg = rasterize(svg, w, h, crisp=False).astype(int)
    png = cairosvg.svg2png(bytestring=svg.encode(), output_width=w, output_height=h)
    by_cairo = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    assert np.abs(by_resvg - image).max() <= 2
    assert np.abs(by_cairo - image).max() <= 2


def test_a_straight_ramp_keeps_two_stops():
    x = np.linspace(40, 200, 160)
    image = np.repeat(np.repeat(x[None, :, None], 120, 0), 3, 2).round().astype(np.uint8)
    labels = np.zeros(image.shape[:2], np.int64)
    curved = curve_fills(image, labels, fit_linear_fills(image, labels, 1))
    assert curved.curved.tolist() == [False]
    assert gradient_defs(curved, UNITS_PER_PX).count("<stop") == 2


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_curves_are_kept_only_where_they_fit_better(seed):
    rng = np.random.default_rng(seed)
    h, w = 48, 64
    yy, xx = np.mgrid[0:h, 0:w]
    field = rng.uniform(-3, 3, (3, 1, 1)) * xx + rng.uniform(-3, 3, (3, 1, 1)) * yy
    bend = rng.uniform(-0.08, 0.08, (3, 1, 1)) * (xx - 32) ** 2
    field = field + bend + rng.normal(0, 6, (1, h, w))
    image = np.clip(field.transpose(1, 2, 0) + 128, 0, 255).astype(np.uint8)
    labels = (yy // 16) * 4 + xx // 16
    n = int(labels.max()) + 1
    colours = np.array([image[labels == r].mean(0) for r in range(n)])
    line = fit_linear_fills(image, labels, n)
    curved = curve_fills(image, labels, line)
    a = fill_raster(labels, colours, line)
    b = fill_raster(labels, colours, curved)
    for k, r in enumerate(curved.region):
        px = labels == r
        if curved.curved[k]:
            sse_line = ((a[px] - image[px]) ** 2).sum()
            assert ((b[px] - image[px]) ** 2).sum() < sse_line
        else:  # its stops on the line: painted as the line, within their rounding
            assert np.abs(a[px] - b[px]).max() <= 0.5 + 1e-9


def test_only_the_compact_drawing_curves_its_gradients():
    image = _bent_ramp(96, 128)
    base = prepare(image)
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": 0.0})
    compact = render_svg(base, state, **svg_options(PRESETS["photo"]))
    every = render_svg(base, state, gradients=True)
    assert 'offset="0.5"' in compact
    assert 'offset="0.5"' not in every
    h, w = image.shape[:2]
    got = rasterize(compact, w, h, crisp=False).astype(int)
    assert np.abs(got - image).mean() <= 2


def test_a_shading_across_the_slope_is_curved_along_its_own_direction():
    # a valley along x (symmetric: no straight slope that way) over a gentle slope down y
    h, w = 96, 128
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    grey = 40 + 150 * ((xx - 64) / 64) ** 2 + 0.5 * yy
    image = np.repeat(grey[:, :, None], 3, 2).round().astype(np.uint8)
    labels = np.zeros((h, w), np.int64)
    colour = image.reshape(-1, 3).mean(0)[None]
    line = fit_linear_fills(image, labels, 1, COMPACT_MIN_GAIN, COMPACT_MIN_SHARE)
    along_line = curve_fills(image, labels, line, directions=1)
    turned = curve_fills(image, labels, line)
    # the straight gradient runs down the slope, and no curve that way fits the valley
    dx, dy = (line.end - line.start)[0]
    assert abs(dx) < 1e-6 * abs(dy) and along_line.curved.tolist() == [False]
    # turned across it, the stops draw the valley: what is left is the slope, ±24 levels
    dx, dy = (turned.end - turned.start)[0]
    assert turned.curved.tolist() == [True] and abs(dy) < 1e-6 * abs(dx)
    miss = np.abs(fill_raster(labels, colour, turned) - image)
    assert miss.max() <= 26 and np.sqrt((miss**2).mean()) < 15
    assert np.sqrt(((fill_raster(labels, colour, line) - image) ** 2).mean()) > 40


def test_stops_are_no_closer_than_the_spacing():
    # three bands of a ramp with a wave on it (40 px a period) across x, 100, 20 and 8 px
    # wide: more stops the longer
    h, w = 64, 128
    xx = np.arange(w)[None, :].repeat(h, 0)
    grey = 40 + 1.2 * xx + 30 * np.sin(2 * np.pi * (xx + 0.5) / 40)
    image = np.repeat(grey[:, :, None], 3, 2).round().astype(np.uint8)
    labels = np.digitize(xx, [100, 120]).astype(np.int64)
    line = fit_linear_fills(image, labels, 3, COMPACT_MIN_GAIN, COMPACT_MIN_SHARE)
    curved = curve_fills(image, labels, line)
    assert curved.region.tolist() == [0, 1, 2] and curved.curved[:2].all()
    length = np.linalg.norm(curved.end - curved.start, axis=1)
    counts = curved.stop_counts
    want = np.clip(1 + np.floor(length / STOP_SPACING), 3, CURVE_STOPS)
    assert (counts[curved.curved] == want[curved.curved]).all()
    assert (length[curved.curved] / (counts[curved.curved] - 1) >= STOP_SPACING).all()
    assert counts[1] < counts[0]
    # gradients of different stop counts, side by side, painted as the model says
    colours = np.array([image[labels == r].mean(0) for r in range(3)])
    model = fill_raster(labels, colours, curved)
    u = UNITS_PER_PX
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
        f'viewBox="0 0 {w * u} {h * u}">',
        gradient_defs(curved, u),
    ]
    for k, (x0, x1) in enumerate(((0, 100), (100, 120), (120, w))):
        parts.append(
            f'<rect x="{x0 * u}" width="{(x1 - x0) * u}" height="{h * u}" fill="url(#g{k})"/>'
        )
    got = rasterize("".join(parts) + "</svg>", w, h, crisp=False).astype(float)
    assert np.abs(got - model).max() <= 2
