"""Texture blobs over a compact drawing's fills (engine.texture)."""

from __future__ import annotations

import re

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.ndimage import label as cc

from bench.svg_raster import rasterize
from engine.core import apply_event, initial_state, prepare, render_svg, state_faces
from engine.gradients import fit_linear_fills
from engine.presets import (
    COARSE_TEXTURE,
    COMPACT_KEEP,
    FINE_TEXTURE,
    PRESETS,
    TEXTURE_FULL,
    svg_options,
    texture_rule,
)
from engine.svg import UNITS_PER_PX
from engine.texture import MIN_PIXELS, blob_paths, fill_raster, texture_blobs
from tests.conftest import small


def _svg(body: str, h: int, w: int) -> str:
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
        f'viewBox="0 0 {w * UNITS_PER_PX} {h * UNITS_PER_PX}">\n'
        f'<rect width="{w * UNITS_PER_PX}" height="{h * UNITS_PER_PX}" fill="#000"/>\n'
        f"{body}</svg>\n"
    )


def _textured(h: int = 96, w: int = 128, seed: int = 0) -> np.ndarray:
    """A flat grey ground with a square of stone-like texture: 4 px cells of random light and
    dark grey in its middle."""
    rng = np.random.default_rng(seed)
    image = np.full((h, w, 3), 128, np.uint8)
    cells = rng.choice([70, 190], size=(12, 12))
    patch = np.kron(cells, np.ones((4, 4), int))
    image[24:72, 40:88] = patch[:, :, None]
    return image


def test_blobs_find_the_texture_a_flat_fill_loses_and_bring_the_drawing_closer():
    image = _textured()
    drawn = np.full(image.shape, float(image[24:72, 40:88].mean()))
    drawn[:24] = drawn[72:] = 128.0
    drawn[:, :40] = drawn[:, 88:] = 128.0
    blobs = texture_blobs(image, drawn, count=10_000)
    assert blobs.n_blobs >= 4 and blobs.darker.any() and (~blobs.darker).any()
    inside = blobs.labels > 0
    assert not inside[:20].any() and not inside[:, :36].any()  # the flat ground has none
    # every blob is one 8-connected piece of at least MIN_PIXELS, its colour the photo's mean
    for k in range(blobs.n_blobs):
        mask = blobs.labels == k + 1
        assert cc(mask, np.ones((3, 3)))[1] == 1 and mask.sum() >= MIN_PIXELS
        assert np.abs(image[mask].mean(0) - blobs.colours[k]).max() <= 0.5
    after = drawn.copy()
    after[inside] = blobs.colours[blobs.labels[inside] - 1]
    err = lambda x: ((x - image) ** 2).mean()  # noqa: E731
    assert err(after) < 0.2 * err(drawn)


def test_blobs_are_the_most_gainful_first_and_no_more_than_asked():
    image = _textured()
    drawn = np.full(image.shape, 128.0)
    every = texture_blobs(image, drawn, count=10_000)
    few = texture_blobs(image, drawn, count=5)
    assert few.n_blobs == 5
    # each blob's gain: the drawing's squared error on it less its own mean colour's
    gain = []
    for k in range(every.n_blobs):
        px = image[every.labels == k + 1].astype(float)
        gain.append(((px - 128.0) ** 2).sum() - ((px - px.mean(0)) ** 2).sum())
    assert np.all(np.diff(gain) <= 1e-6 * max(gain))
    # the five kept are the five best of all
    assert sorted(np.unique(few.labels[few.labels > 0]).tolist()) == [1, 2, 3, 4, 5]
    for k in range(5):
        assert np.array_equal(few.labels == k + 1, every.labels == k + 1)


def test_no_blob_where_the_fills_already_match_the_photo():
    image = _textured()
    assert texture_blobs(image, image.astype(float), count=100).n_blobs == 0


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_blob_paths_cover_their_pixels(seed):
    """Rendered, each blob's pixels take its colour: inside exactly, and its outline runs on
    the pixel edges (only where a polygon cuts a corner is a pixel partly covered)."""
    rng = np.random.default_rng(seed)
    h, w = 40, 48
    field = rng.normal(size=(h // 4 + 1, w // 4 + 1))
    field = np.kron(field, np.ones((4, 4)))[:h, :w] + 0.3 * rng.normal(size=(h, w))
    image = np.where(field[:, :, None] > 0.6, 230, np.where(field[:, :, None] < -0.6, 20, 128))
    image = image.astype(np.uint8).repeat(3, 2)
    blobs = texture_blobs(image, np.full(image.shape, 128.0), count=1000, sigma=0.0)
    got = rasterize(_svg(blob_paths(blobs, UNITS_PER_PX), h, w), w, h, crisp=False)
    want = np.zeros((h, w, 3))
    inside = blobs.labels > 0
    want[inside] = blobs.colours[blobs.labels[inside] - 1]
    deep = np.zeros_like(inside)  # pixels whose 8 neighbours are in the same blob
    lab = np.pad(blobs.labels, 1)
    deep = inside & np.all(
        [
            lab[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] == blobs.labels
            for dy in (-1, 0, 1)
            for dx in (-1, 0, 1)
        ],
        axis=0,
    )
    assert np.abs(got[deep].astype(int) - want[deep]).max() <= 1
    far = ~inside & np.all(
        [
            lab[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] == 0
            for dy in (-1, 0, 1)
            for dx in (-1, 0, 1)
        ],
        axis=0,
    )
    assert got[far].max() <= 1
    # the covered area is the blobs' area, less at most half a pixel per outline corner
    cover = got.astype(float).sum() / max(want.sum(), 1.0)
    assert 0.9 <= cover <= 1.001


def test_fill_raster_is_what_the_renderer_paints():
    image = small("coffee", 96)
    base = prepare(image)
    state = apply_event(base, initial_state(base), "threshold.set", {"lambda": 0.3})[0]
    svg = render_svg(base, state, gradients=True)
    from engine.core import region_labels
    from engine.regions import region_colours

    labels = region_labels(base, state)
    f = state_faces(base, state)
    colours = region_colours(base.leaf_sum, base.leaf_count, f)
    fills = fit_linear_fills(base.image, labels, f.n_regions)
    assert fills.region.shape[0] > 0
    model = fill_raster(labels, colours, fills)
    h, w = labels.shape
    got = rasterize(svg, w, h, crisp=False).astype(float)
    # 2 px from region boundaries (curves fitted within 0.5 px, then anti-aliased), the
    # model is the rendering within the rounding of the gradients' end colours
    lab = np.pad(labels, 2, mode="edge")
    interior = np.all(
        [
            lab[2 + dy : 2 + dy + h, 2 + dx : 2 + dx + w] == labels
            for dy in range(-2, 3)
            for dx in range(-2, 3)
        ],
        axis=0,
    )
    assert interior.mean() > 0.3
    assert np.abs(got[interior] - model[interior]).max() <= 2.0


def test_texture_rule_ramps_from_the_photo_preset_budget_to_the_fine_end():
    assert texture_rule(COMPACT_KEEP) == COARSE_TEXTURE == texture_rule(0.01)
    assert texture_rule(TEXTURE_FULL) == FINE_TEXTURE == texture_rule(0.9)
    mid = texture_rule((COMPACT_KEEP + TEXTURE_FULL) / 2)
    for field in ("share", "threshold", "min_pixels"):
        lo, hi = sorted((getattr(COARSE_TEXTURE, field), getattr(FINE_TEXTURE, field)))
        assert lo < getattr(mid, field) < hi
    assert svg_options(PRESETS["photo"])["texture"] is True


def _drawn_paths(svg: str) -> int:
    return len(re.findall(r'<path[^>]* fill="(?:#|url)', svg))


def test_a_fine_compact_drawing_keeps_texture_within_its_path_budget():
    """At the fine end the textured square is not one flat region: blobs draw its cells, and
    the drawing has no more paths than the compact budget allows."""
    image = _textured()
    base = prepare(image)
    state = apply_event(base, initial_state(base), "threshold.set", {"lambda": 0.0})[0]
    keep = 0.4
    budget = round(keep * base.n_leaves)
    options = {**svg_options(PRESETS["photo"]), "keep": keep}
    with_texture = render_svg(base, state, **options)
    without = render_svg(base, state, **{**options, "texture": False})
    assert _drawn_paths(with_texture) <= budget and _drawn_paths(without) <= budget
    h, w = image.shape[:2]
    patch = (slice(28, 68), slice(44, 84))
    assert '<g fill-rule="evenodd" stroke-width=' in with_texture  # blobs over the fills
    flat = ((image[patch] - image[patch].mean()) ** 2).mean()
    for svg in (with_texture, without):
        got = rasterize(svg, w, h, crisp=False).astype(float)
        assert got[patch].std() > 30  # not one flat average
        assert ((got[patch] - image[patch]) ** 2).mean() < 0.25 * flat
    # a coarse cut exported compact stays coarse: no more paths than the cut's own regions
    coarse = apply_event(base, initial_state(base), "threshold.set", {"lambda": 0.5})[0]
    n_cut = int(state_faces(base, coarse).n_regions)
    assert n_cut < budget
    assert _drawn_paths(render_svg(base, coarse, **options)) <= n_cut
