"""A drawn-length budget for hatching (engine.hardcopy.hatch_budget, ``hatch_strokes(...,
max_length_mm=)``, ``brushgraph plot --max-length``): honoured, darks kept, tone still monotone."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import skimage.data
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image
from scipy.ndimage import gaussian_filter

from engine.errors import InputError
from engine.hardcopy import drawn_length_mm, hatch, hatch_strokes, ink_coverage
from engine.hardcopy.hatch_budget import budget_tone, length_cost, solve_mu
from engine.hardcopy.tone import target_coverage, tone_error
from engine.painting.strokes import Stroke, StrokeList

MM_PER_PX = 0.5
PEN_MM = 0.5
LEVELS = np.full(2, 1 / 1.2)  # two stacked levels at pitch 1.2 x the pen


def ramp(levels, band: int = 40, height: int = 100) -> np.ndarray:
    """Vertical bands of the grey ``levels`` (0-255), ``band`` px wide each."""
    row = np.repeat(np.asarray(levels, np.uint8), band)
    return np.repeat(np.repeat(row[None, :, None], height, axis=0), 3, axis=2)


def bands(strokes, n: int) -> np.ndarray:
    """Mean ink of the middle of each of the ``n`` 40 px bands of a ramp."""
    cover = ink_coverage(strokes, supersample=8)
    return np.array([cover[20:-20, 40 * i + 10 : 40 * i + 30].mean() for i in range(n)])


@pytest.fixture(scope="module")
def camera():
    return np.repeat(skimage.data.camera()[::2, ::2, None], 3, axis=2)


def test_the_budget_is_honoured_and_filled(camera):
    full = drawn_length_mm(hatch_strokes(camera, MM_PER_PX, PEN_MM), MM_PER_PX)
    assert full > 10_000  # 128 x 128 mm at about half coverage: over 10 m of line
    for share in (0.6, 0.3, 0.1):
        budget = share * full
        drawn = drawn_length_mm(
            hatch_strokes(camera, MM_PER_PX, PEN_MM, max_length_mm=budget), MM_PER_PX
        )
        assert drawn <= budget
        assert drawn >= 0.9 * budget, (share, drawn, budget)


def test_under_a_budget_short_dark_links_leave_more_length_for_tone(camera, monkeypatch):
    # a link between dark runs inks mostly what its runs ink already: at half the length the
    # copy that links them briefly is the closer to the photo's tone, seen blurred by 1 mm
    full = drawn_length_mm(hatch_strokes(camera, MM_PER_PX, PEN_MM), MM_PER_PX)
    want = target_coverage(camera)
    budgeted = hatch_strokes(camera, MM_PER_PX, PEN_MM, max_length_mm=0.5 * full)
    monkeypatch.setattr(hatch, "BUDGET_LINK_FACTOR", hatch.LINK_FACTOR)
    long_links = hatch_strokes(camera, MM_PER_PX, PEN_MM, max_length_mm=0.5 * full)
    for copy in (budgeted, long_links):
        assert 0.9 * 0.5 * full <= drawn_length_mm(copy, MM_PER_PX) <= 0.5 * full
    rms, dissimilar = tone_error(budgeted, want, MM_PER_PX)
    rms_long, dissimilar_long = tone_error(long_links, want, MM_PER_PX)
    assert rms < 0.95 * rms_long
    assert rms * dissimilar**2 <= rms_long * dissimilar_long**2


@pytest.mark.parametrize("grey", [40, 90, 150, 200])
def test_under_a_budget_the_marks_lay_the_tone_the_solver_planned(grey, monkeypatch):
    # every mark's ink (runs, the links between them, dashes drawn as discs) is counted in the
    # tone planned for the budget: the copy drawn lays that tone, not more where links join runs
    planned = []
    fit = hatch.fit_length

    def recording_fit(cover, level_cover, mm_per_cost, max_length_mm, draw, free=None):
        def recorded(tone):
            drawing, drawn = draw(tone)
            planned.append((tone, drawing))
            return drawing, drawn

        return fit(cover, level_cover, mm_per_cost, max_length_mm, recorded, free)

    monkeypatch.setattr(hatch, "fit_length", recording_fit)
    image = np.full((160, 160, 3), grey, np.uint8)
    full = drawn_length_mm(hatch_strokes(image, MM_PER_PX, PEN_MM), MM_PER_PX)
    copy = hatch_strokes(image, MM_PER_PX, PEN_MM, max_length_mm=0.5 * full)
    tone = next(t for t, drawing in planned if drawing is copy)
    inner = (slice(20, -20), slice(20, -20))  # away from the lines cut by the frame
    want = target_coverage(image)[inner].mean()
    assert tone[inner].mean() < 0.9 * want  # the budget lowered the tone
    assert ink_coverage(copy)[inner].mean() == pytest.approx(tone[inner].mean(), rel=0.025)


def test_a_roomy_budget_changes_nothing(camera):
    free = hatch_strokes(camera, MM_PER_PX, PEN_MM)
    roomy = hatch_strokes(camera, MM_PER_PX, PEN_MM, max_length_mm=1e9)
    assert roomy.canonical_bytes() == free.canonical_bytes()


def test_under_a_tight_budget_darks_keep_their_ink_and_lights_go_first():
    greys = np.linspace(255, 0, 12).round()
    image = ramp(greys)
    full = hatch_strokes(image, MM_PER_PX, PEN_MM)
    tight = hatch_strokes(
        image, MM_PER_PX, PEN_MM, max_length_mm=0.35 * drawn_length_mm(full, MM_PER_PX)
    )
    got, want = bands(tight, len(greys)), bands(full, len(greys))
    # coverage still rises with darkness: not falling anywhere, rising where there is ink
    assert np.all(np.diff(got) > -0.01), got
    inked = got > 0.02
    assert np.all(np.diff(got[inked]) > 0.01), got
    assert got[-1] > 0.6  # black stays dark
    assert got[:4].max() < 0.02  # the lightest greys are given up entirely
    lost = want - got
    assert lost[-1] < lost[6]  # black loses less than a mid grey, which lost a share
    assert np.all(got <= want + 0.02)


def test_a_budgeted_copy_still_follows_the_photo(camera):
    full = drawn_length_mm(hatch_strokes(camera, MM_PER_PX, PEN_MM), MM_PER_PX)
    half = hatch_strokes(camera, MM_PER_PX, PEN_MM, max_length_mm=0.5 * full)
    seen = gaussian_filter(1 - ink_coverage(half, supersample=4), 2.0)  # sigma 1 mm
    photo = gaussian_filter(camera[..., 0] / 255.0, 2.0)
    assert np.corrcoef(seen.ravel(), photo.ravel())[0, 1] > 0.9


@settings(max_examples=40, deadline=None)
@given(
    cover=st.lists(st.floats(0.0, 1.0), min_size=2, max_size=30),
    mu=st.floats(0.0, 1.0),
    more=st.floats(0.0, 0.5),
)
def test_budget_tone_is_monotone_below_the_tone_and_costs_less_for_more_mu(cover, mu, more):
    c = np.sort(np.asarray(cover))
    x = budget_tone(c, LEVELS, mu)
    assert np.all(x >= 0) and np.all(x <= c + 1e-12)
    assert np.all(np.diff(x) >= -1e-12)  # a darker pixel never gets less coverage
    y = budget_tone(c, LEVELS, mu + more)
    assert np.all(y <= x + 1e-12)
    assert length_cost(y, LEVELS).sum() <= length_cost(x, LEVELS).sum() + 1e-9
    assert np.allclose(budget_tone(c, LEVELS, 0.0), c)


def test_length_cost_counts_each_level_and_solve_mu_meets_its_target():
    # one level covers up to 5/6; past it the second level pays 6 times per unit of coverage
    assert np.isclose(length_cost(np.array([0.5]), LEVELS)[0], 0.5)
    assert np.isclose(length_cost(np.array([0.9]), LEVELS)[0], 5 / 6 + 6 * (0.9 - 5 / 6))
    cover = np.repeat(np.linspace(0, 0.95, 200)[:, None], 30, axis=1)  # a smooth ramp
    full = float(length_cost(cover, LEVELS).sum())
    mu = solve_mu(cover, LEVELS, 1.0, 0.4 * full)
    got = float(length_cost(budget_tone(cover, LEVELS, mu), LEVELS).sum())
    assert abs(got - 0.4 * full) < 0.02 * full


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    share=st.floats(0.05, 0.9),
    h=st.integers(20, 60),
    w=st.integers(20, 60),
)
def test_any_image_under_any_budget_draws_at_most_it(seed, share, h, w):
    rng = np.random.default_rng(seed)
    base = gaussian_filter(rng.random((h, w)), 3.0)
    image = np.repeat((base / base.max() * 255).astype(np.uint8)[..., None], 3, axis=2)
    full = drawn_length_mm(hatch_strokes(image, MM_PER_PX, PEN_MM), MM_PER_PX)
    if full == 0:
        return
    budget = share * full
    got = hatch_strokes(image, MM_PER_PX, PEN_MM, max_length_mm=budget)
    assert drawn_length_mm(got, MM_PER_PX) <= budget


def test_outlines_count_against_the_budget():
    from devices.hardcopy import tool_drawing
    from devices.profiles import load_profile

    prof = load_profile("pen-z")
    image = np.repeat(skimage.data.camera()[::4, ::4, None], 3, axis=2)
    frame = np.array([[4, 4], [120, 4], [120, 120], [4, 120], [4, 4]], np.float64)
    outline = StrokeList(128, 128, (255, 255, 255), (Stroke.make(frame, np.ones(5), (0, 0, 0)),))
    budget = 4000.0
    sl = tool_drawing(image, prof, outline, scale=MM_PER_PX, max_length_mm=budget)
    assert budget * 0.9 <= drawn_length_mm(sl, MM_PER_PX) <= budget
    assert sum(s.layer == 1 for s in sl.strokes) == 1  # the outline is drawn whole, on top
    with pytest.raises(InputError, match="outlines alone"):
        tool_drawing(image, prof, outline, scale=MM_PER_PX, max_length_mm=100.0)


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), float("inf"), "10"])
def test_a_bad_budget_is_named(bad):
    with pytest.raises(InputError, match="max_length_mm must be a positive length"):
        hatch_strokes(np.zeros((8, 8, 3), np.uint8), MM_PER_PX, PEN_MM, max_length_mm=bad)


def _plot(tmp_path, *extra):
    src = tmp_path / "coffee.png"
    Image.fromarray(skimage.data.coffee()[::8, ::8]).save(src)
    return subprocess.run(
        [sys.executable, "-m", "brushgraph", "plot", str(src), "--scale", "1", "--dry-run"]
        + list(extra),
        capture_output=True,
        text=True,
    )


@pytest.mark.parametrize("value", ["0", "-2"])
def test_plot_refuses_a_budget_not_above_zero_in_one_line(tmp_path, value):
    r = _plot(tmp_path, "--profile", "pen-z", "--max-length", value)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "--max-length must be a positive number of metres" in r.stderr


def test_plot_refuses_a_budget_for_a_brush_in_one_line(tmp_path):
    r = _plot(tmp_path, "--profile", "brush-z", "--max-length", "5")
    assert r.returncode == 2 and "for a pen" in r.stderr
    assert "Traceback" not in r.stderr


def test_plot_draws_within_the_budget(tmp_path):
    free = _plot(tmp_path, "--profile", "pen-z")
    assert free.returncode == 0, free.stderr
    drawn = float(free.stdout.split("drawn ")[1].split(" m")[0])
    r = _plot(tmp_path, "--profile", "pen-z", "--max-length", f"{drawn / 2:.3f}")
    assert r.returncode == 0, r.stderr
    budgeted = float(r.stdout.split("drawn ")[1].split(" m")[0])
    assert 0.85 * drawn / 2 <= budgeted <= drawn / 2 + 0.005
