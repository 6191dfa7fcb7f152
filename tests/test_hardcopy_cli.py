"""``brushgraph plot IMAGE``: a drawing for the tool, previewed as plotted, accepted by GRBL."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import skimage.data
from PIL import Image
from scipy import ndimage

from bench.bench_devices import cosimulate
from brushgraph.commands.plot_simulate import simulator_for
from devices.hardcopy import hard_copy, tool_drawing
from devices.profiles import load_profile
from devices.run import PlotRun
from engine.image import resize_to_max_side


def _ramp(w=96, h=48) -> np.ndarray:
    """Black on the left to white on the right."""
    v = np.linspace(0, 255, w).round().astype(np.uint8)
    return np.repeat(np.repeat(v[None, :, None], h, axis=0), 3, axis=2)


def _accepted(copy, profile) -> None:
    sim = simulator_for(profile)
    run = PlotRun(copy.plan, copy.program)
    cosimulate(run, sim)
    assert run.result.status == "finished", run.result
    assert sim.errors == [] and sim.dropped_bytes == 0


def test_a_pen_hatches_a_grey_ramp_darker_where_the_image_is_darker():
    prof = load_profile("pen-z")
    ramp = _ramp()
    copy = hard_copy(tool_drawing(ramp, prof, scale=0.5), prof, scale=0.5)
    preview = copy.preview(4.0).astype(float).mean(axis=2)
    assert preview.shape == (48 * 2, 96 * 2)
    seen = ndimage.gaussian_filter(preview, 4.0)  # the eye at a viewing distance, 1 mm
    tone = seen[8:-8].mean(axis=0)[8:-8]
    target = np.linspace(0, 255, tone.size)
    assert np.corrcoef(tone, target)[0, 1] > 0.97
    assert tone[:10].mean() < 90 and tone[-10:].mean() > 200
    assert {tuple(s.colour) for s in copy.strokes.strokes} == {prof.pens[0].colour}
    _accepted(copy, prof)


def test_a_brush_paints_only_in_its_wells_colours_and_grbl_accepts_it():
    prof = load_profile("brush-z")
    img = resize_to_max_side(skimage.data.coffee(), 72)
    copy = hard_copy(tool_drawing(img, prof, scale=1.0), prof, scale=1.0)
    wells = {w.colour for w in prof.wells}
    assert {s.colour for s in copy.strokes.strokes} <= wells
    preview = copy.preview(4.0)
    # inside a mark (a pixel like its 8 neighbours, not an anti-aliased rim): a well or paper
    code = preview.astype(np.int64) @ np.array([1, 256, 65536])
    flat = ndimage.maximum_filter(code, 3) == ndimage.minimum_filter(code, 3)
    assert {tuple(c) for c in preview[flat].tolist()} <= wells | {prof.paper}
    assert flat.mean() > 0.3
    seen = ndimage.gaussian_filter(preview.astype(float), (4, 4, 0))
    photo = np.asarray(Image.fromarray(img).resize(preview.shape[1::-1], Image.BILINEAR), float)
    photo = ndimage.gaussian_filter(photo, (4, 4, 0))
    assert np.corrcoef(seen.mean(axis=2).ravel(), photo.mean(axis=2).ravel())[0, 1] > 0.8
    _accepted(copy, prof)


@pytest.mark.parametrize("profile", ["brush-z", "pen-z"])
def test_plot_an_image_prints_the_plan_and_writes_the_preview(tmp_path, profile):
    src = tmp_path / "coffee.png"
    Image.fromarray(resize_to_max_side(skimage.data.coffee(), 64)).save(src)
    out = tmp_path / "preview.png"
    r = subprocess.run(
        [sys.executable, "-m", "brushgraph", "plot", str(src), "--profile", profile]
        + ["--scale", "1", "--dry-run", "--preview", str(out), "-o", str(tmp_path / "c.gcode")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert "estimated" in r.stdout and "reloads" in r.stdout and "drawn" in r.stdout
    assert "drawing coffee.png" in r.stderr  # progress goes to stderr
    with Image.open(out) as im:
        assert im.size == (64 * 4, 43 * 4)
    assert (tmp_path / "c.gcode").read_text().count("\n") > 10


def test_plot_refuses_an_unreadable_image_in_one_line(tmp_path):
    src = tmp_path / "broken.png"
    src.write_bytes(b"\x89PNG not really")
    r = subprocess.run(
        [sys.executable, "-m", "brushgraph", "plot", str(src), "--profile", "pen-z"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "broken.png" in r.stderr


def _disk(size=120, radius=35) -> np.ndarray:
    """A dark disk on light grey, centred."""
    yy, xx = np.mgrid[:size, :size]
    inside = (xx - size / 2 + 0.5) ** 2 + (yy - size / 2 + 0.5) ** 2 < radius**2
    img = np.where(inside[:, :, None], 40, 220).astype(np.uint8)
    return np.repeat(img, 3, axis=2)


def _ring_and_centre(preview: np.ndarray, size: int, radius: float):
    """From an (H, W, 3) preview of the ``size`` px disk image: the share of 90 directions in
    which a line is drawn within 1 px of the disk's edge, and the mean darkness (0-1) inside it
    (its tone: a pixel's share of ink, not whether it is mostly inked)."""
    grey = preview.astype(float).mean(axis=2)
    dark = grey < 128
    k = preview.shape[1] / size
    yy, xx = np.mgrid[: dark.shape[0], : dark.shape[1]]
    dx, dy = xx + 0.5 - size * k / 2, yy + 0.5 - size * k / 2
    r = np.hypot(dx, dy) / k
    band = dark & (np.abs(r - radius) < 1.0)
    angle = ((np.arctan2(dy, dx) + np.pi) / (2 * np.pi) * 90).astype(int) % 90
    return len(np.unique(angle[band])) / 90, 1.0 - grey[r < radius - 6].mean() / 255


def test_plot_a_vectorize_svg_draws_its_edges_as_pen_outlines(tmp_path):
    src = tmp_path / "disk.png"
    Image.fromarray(_disk()).save(src)
    svg = tmp_path / "disk.svg"
    cli = [sys.executable, "-m", "brushgraph"]
    subprocess.run([*cli, "vectorize", str(src), "-o", str(svg)], check=True, capture_output=True)
    out = tmp_path / "preview.png"
    r = subprocess.run(
        [*cli, "plot", str(svg), "--profile", "pen-z", "--scale", "1", "--dry-run"]
        + ["--preview", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    ring, centre = _ring_and_centre(np.asarray(Image.open(out).convert("RGB")), 120, 35)
    assert ring > 0.8 and centre == 0.0  # line art: the edge, no tone
    r = subprocess.run(
        [*cli, "plot", str(svg), "--profile", "brush-z", "--dry-run"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "with a pen" in r.stderr


def test_a_document_plots_as_hatching_plus_its_outlines(tmp_path):
    from devices.hardcopy import document_hard_copy
    from engine.core import initial_state, prepare

    prof = load_profile("pen-z")
    base = prepare(_disk())
    copy = document_hard_copy(base, initial_state(base), prof)
    layers = {s.layer for s in copy.strokes.strokes}
    assert layers == {0, 1}  # hatching, then the outlines over it
    outline_px = sum(
        float(np.hypot(*np.diff(s.points, axis=0).T).sum())
        for s in copy.strokes.strokes
        if s.layer == 1
    )
    assert outline_px == pytest.approx(2 * np.pi * 35, rel=0.1)  # the disk's edge, once
    ring, centre = _ring_and_centre(copy.preview(), 120, 35)
    # the edge drawn; the dark disk (grey 40) hatched to its tone, not solid
    assert ring > 0.8 and abs(centre - (1 - 40 / 255)) < 0.1 and centre < 0.95


def test_a_brush_copy_over_its_plot_time_is_drawn_again_within_it():
    from devices.hardcopy import tool_copy

    prof = load_profile("brush-z")
    img = resize_to_max_side(skimage.data.coffee(), 96)
    said = []
    copy = tool_copy(img, prof, plot_minutes=30, notice=said.append)
    assert any("drawing again for 30" in s for s in said)  # the first plan was over
    assert copy.seconds <= 30 * 60
    assert {s.colour for s in copy.strokes.strokes} <= {w.colour for w in prof.wells}
