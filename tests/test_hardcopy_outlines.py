"""Outlines for a pen (engine.hardcopy.outlines): a vectorized drawing's edges as strokes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from engine.core import initial_state, prepare, render_svg
from engine.errors import InputError
from engine.hardcopy import outline_strokes, outline_strokes_from_svg
from engine.hardcopy.outlines import FLATTEN_MM

H, W = 80, 120
MM_PER_PX = 0.5
PEN_MM = 0.4


def shapes() -> tuple[np.ndarray, np.ndarray]:
    """A disk and a rectangle on light paper, and points every 0.1 px along their true
    boundaries (the disk's circle, the rectangle's sides), in px."""
    yy, xx = np.mgrid[0:H, 0:W] + 0.5
    img = np.full((H, W, 3), 230, np.uint8)
    img[(xx - 35) ** 2 + (yy - 40) ** 2 < 20**2] = (40, 60, 160)
    img[20:60, 70:105] = (180, 40, 40)
    t = np.linspace(0, 2 * np.pi, 1300, endpoint=False)
    circle = np.column_stack([35 + 20 * np.cos(t), 40 + 20 * np.sin(t)])
    s = np.linspace(0, 1, 400)[:, None]
    corners = np.array([[70, 20], [105, 20], [105, 60], [70, 60], [70, 20]], float)
    sides = [a + s * (b - a) for a, b in zip(corners[:-1], corners[1:], strict=True)]
    return img, np.concatenate([circle, *sides])


@pytest.fixture(scope="module")
def drawing():
    img, truth = shapes()
    base = prepare(img)
    return base, initial_state(base), truth


def points(strokes) -> np.ndarray:
    return np.concatenate([s.points for s in strokes])


def assert_on_edges(strokes, truth: np.ndarray) -> None:
    p = points(strokes)
    off, _ = cKDTree(truth).query(p)
    assert off.max() < 2.0 and off.mean() < 0.75, (off.max(), off.mean())
    missed, _ = cKDTree(p).query(truth)
    assert missed.max() < 2.0, missed.max()  # every edge is drawn


def length(strokes) -> float:
    return sum(float(np.hypot(*np.diff(s.points, axis=0).T).sum()) for s in strokes)


def test_outlines_of_a_document_land_on_its_edges(drawing):
    base, state, truth = drawing
    strokes = outline_strokes(base, state, MM_PER_PX, PEN_MM, (0, 0, 200))
    assert len(strokes) == 2  # two closed curves, one stroke each, no frame
    assert_on_edges(strokes, truth)
    for s in strokes:
        assert np.allclose(s.points[0], s.points[-1])
        assert np.all(s.widths == PEN_MM / MM_PER_PX) and s.colour == (0, 0, 200)
        # flattened to steps of about 0.5 mm on paper
        assert np.hypot(*np.diff(s.points, axis=0).T).max() <= 1.5 * 0.5 / MM_PER_PX
    perimeters = 2 * np.pi * 20 + 2 * (35 + 40)
    assert abs(length(strokes) - perimeters) < 0.05 * perimeters


def test_outlines_of_the_vectorize_svg_draw_each_shared_edge_once(drawing):
    base, state, truth = drawing
    svg = render_svg(base, state)
    strokes = outline_strokes_from_svg(svg, MM_PER_PX, PEN_MM)
    assert (strokes.width, strokes.height) == (W, H)
    assert_on_edges(strokes, truth)
    # both regions of each curve write it, and the background's path the frame: drawn once
    assert abs(length(strokes) - length(outline_strokes(base, state, MM_PER_PX, PEN_MM))) < 1.0
    assert len(strokes) == 2


def test_shared_edges_are_joined_into_one_stroke_per_chain():
    # two squares side by side: three chains meet at two junctions on the frame-free middle
    svg = (
        '<svg xmlns="http://www.w3.org/2000/svg" width="30" height="20" viewBox="0 0 30 20">'
        '<path d="M5 5L15 5L15 15L5 15Z"/><path d="M15 5L25 5L25 15L15 15Z"/>'
        '<path d="M0 0L30 0L30 20L0 20Z M5 5L5 15L15 15L25 15L25 5L15 5Z"/></svg>'
    )
    strokes = outline_strokes_from_svg(svg, 1.0, 0.5)
    # the outer square's frame is dropped; the middle edge is one stroke, the two open
    # sides meeting only at the junctions are one stroke each
    assert len(strokes) == 3
    assert abs(length(strokes) - (10 + 30 + 30)) < 1e-6


def test_deterministic(drawing):
    base, state, _ = drawing
    a = outline_strokes_from_svg(render_svg(base, state), MM_PER_PX, PEN_MM)
    b = outline_strokes_from_svg(render_svg(base, state), MM_PER_PX, PEN_MM)
    assert a.canonical_bytes() == b.canonical_bytes()


def test_bad_svg_is_named_and_an_empty_one_draws_nothing():
    for text in ("not svg at all <", ""):
        with pytest.raises(InputError, match="not a readable SVG"):
            outline_strokes_from_svg(text, 0.5, 0.5)
    empty = outline_strokes_from_svg(
        "<svg xmlns='http://www.w3.org/2000/svg' width='10' height='5'/>", 0.5, 0.5
    )
    assert (empty.width, empty.height, len(empty)) == (10, 5, 0)


def test_bad_pen_is_named(drawing):
    base, state, _ = drawing
    with pytest.raises(InputError, match="pen_width_mm"):
        outline_strokes(base, state, 0.5, 0.0)
    with pytest.raises(InputError, match="mm_per_px"):
        outline_strokes_from_svg("<svg/>", float("nan"), 0.5)


def test_own_svg_reader_agrees_with_svgelements(drawing, monkeypatch):
    import engine.hardcopy.outlines as outlines

    base, state, _ = drawing
    svg = render_svg(base, state)
    fast = outlines._svg_segments(svg)
    assert outlines._own_segments(svg) is not None  # brushgraph's own SVG takes the fast path
    monkeypatch.setattr(outlines, "_own_segments", lambda text: None)
    general = outlines._svg_segments(svg)
    assert fast[1] == general[1]
    assert np.allclose(fast[0], general[0], atol=1e-9)


def test_any_svg_with_transforms_is_read():
    svg = (
        '<svg xmlns="http://www.w3.org/2000/svg" width="40" height="20">'
        '<g transform="translate(10,0)"><path d="m5 5 h10 v10 h-10 z"/></g></svg>'
    )
    strokes = outline_strokes_from_svg(svg, 1.0, 0.5)
    p = points(strokes)
    assert len(strokes) == 1 and abs(length(strokes) - 40) < 1e-6
    assert np.allclose(p.min(axis=0), [15, 5]) and np.allclose(p.max(axis=0), [25, 15])


def test_control_points_far_off_the_canvas_are_refused_and_near_ones_bounded():
    def svg(d):
        return (
            '<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100" '
            f'viewBox="0 0 100 100"><path d="{d}"/></svg>'
        )

    # 1e8 px out would ask the flattener for ~1e9 points; 1e308 overflows its arithmetic
    for far in ("M 10 10 C 1e8 1e8 5 5 90 90", "M 10 10 C 1e308 1e308 5 5 90 90"):
        with pytest.raises(InputError, match="coordinates are out of range"):
            outline_strokes_from_svg(svg(far), 0.5, 0.5)
    # 5e4 px out (within reach) is drawn, clipped to the canvas, in boundedly many points
    strokes = outline_strokes_from_svg(svg("M 10 10 C 5e4 5e4 5 5 90 90"), 0.5, 0.5)
    points = sum(len(s.points) for s in strokes)
    assert 0 < points <= 4 * (100 + 100) / (FLATTEN_MM / 0.5) + 2
    for s in strokes:
        assert np.isfinite(s.points).all()
        assert s.points.min() >= 0.0 and s.points.max() <= 100.0
    ends = {tuple(np.round(p, 3)) for s in strokes for p in (s.points[0], s.points[-1])}
    assert (10.0, 10.0) in ends and (90.0, 90.0) in ends
