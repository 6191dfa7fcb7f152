"""Test inputs for devices/ and simulators/ tests, and the checks they share.

``standin_strokes``: a simple stand-in for the painting engine (skeletons of thresholded regions
of an ``skimage.data`` image, widths from the distance transform). ``painted_strokes``: the real
painting engine on a downscaled image. ``compare_drawing``: what the simulator drew against the
plan. The tests at the bottom check the stand-in itself.
"""

from __future__ import annotations

import functools

import numpy as np
import skimage.data
from scipy import ndimage
from skimage import measure, morphology, transform

from devices.plan import Plan
from devices.strokes import StrokeList, parse_strokes
from simulators.grbl_sim import GrblSim


def _image(name: str, scale: float) -> np.ndarray:
    img = getattr(skimage.data, name)()
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    img = transform.rescale(img[:, :, :3], scale, channel_axis=2, anti_aliasing=True)
    return (img * 255).round().astype(np.uint8)


@functools.lru_cache(maxsize=8)
def standin_strokes(name: str = "coins", scale: float = 0.25, min_len: int = 4) -> StrokeList:
    """Strokes along the skeletons of the dark and light regions (Otsu) of an image."""
    img = _image(name, scale)
    grey = img.mean(axis=2)
    from skimage.filters import threshold_otsu

    t = threshold_otsu(grey)
    strokes = []
    for layer, mask in enumerate((grey < t, grey >= t)):
        mask = morphology.remove_small_objects(mask, max_size=16)
        dist = ndimage.distance_transform_edt(mask)
        skel = morphology.skeletonize(mask)
        # follow skeleton pixels as contours of the thin mask (each gives an ordered polyline)
        for contour in measure.find_contours(skel.astype(float), 0.5):
            if len(contour) < min_len:
                continue
            pts = contour[:: max(1, len(contour) // 60)][:, ::-1]  # (x, y)
            ij = np.clip(np.round(pts[:, ::-1]).astype(int), 0, np.array(mask.shape) - 1)
            widths = np.maximum(2 * dist[ij[:, 0], ij[:, 1]], 1.0)
            if widths[-1] > widths[0]:  # start at the widest end
                pts, widths = pts[::-1], widths[::-1]
            c = img[ij[:, 0], ij[:, 1]].mean(axis=0).round().astype(int)
            strokes.append(
                {
                    "points": pts.tolist(),
                    "widths": widths.tolist(),
                    "color": [int(v) for v in c],
                    "layer": layer,
                    "segment": len(strokes),
                }
            )
    doc = {
        "format": "brushgraph-strokes",
        "version": 1,
        "width": img.shape[1],
        "height": img.shape[0],
        "background": [255, 255, 255],
        "strokes": strokes,
    }
    return parse_strokes(doc)


@functools.lru_cache(maxsize=8)
def painted_strokes(name: str = "chelsea", scale: float = 0.15) -> StrokeList:
    """The painting engine's stroke list for a downscaled ``skimage.data`` image."""
    from engine.painting import PaintConfig, paint

    return parse_strokes(paint(_image(name, scale), PaintConfig()).to_json())


def _near(points: np.ndarray, a: np.ndarray, b: np.ndarray, step: float = 0.02) -> np.ndarray:
    """(P,) distance from each point to the segments a[i]→b[i], within ``step / 2`` above the
    true distance (the segments are sampled every ``step`` mm into a k-d tree)."""
    from scipy.spatial import cKDTree

    if not len(points):
        return np.zeros(0)
    return cKDTree(_samples(a, b, step)).query(points)[0]


def planned_segments(plan: Plan):
    """(A, B, path index) arrays of the plan's drawn XY segments, and its dots."""
    a, b, owner, dots = [], [], [], []
    for i, p in enumerate(plan.paths):
        if len(p.xy) == 1:
            dots.append(p.xy[0])
        a.append(p.xy[:-1])
        b.append(p.xy[1:])
        owner.append(np.full(len(p.xy) - 1, i))
    return np.vstack(a), np.vstack(b), np.concatenate(owner), np.array(dots).reshape(-1, 2)


def drawn_segments(sim: GrblSim):
    segs = sim.drawn_segments()
    a = np.array([s.start[:2] for s in segs]).reshape(-1, 2)
    b = np.array([s.end[:2] for s in segs]).reshape(-1, 2)
    return a, b


def _samples(a: np.ndarray, b: np.ndarray, step: float = 0.5) -> np.ndarray:
    """Points every ``step`` (or closer) along each segment a[i]→b[i], both ends included."""
    if not len(a):
        return np.zeros((0, 2))
    n = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / step).astype(int), 1) + 1
    seg = np.repeat(np.arange(len(a)), n)
    first = np.repeat(np.cumsum(n) - n, n)
    t = ((np.arange(n.sum()) - first) / np.repeat(n - 1, n))[:, None]
    return a[seg] + t * (b[seg] - a[seg])


def compare_drawing(plan: Plan, sim: GrblSim, tol: float = 0.1) -> dict:
    """How the simulator's drawing compares with the plan.

    Returns ``stray``: the largest distance (mm) of a drawn point from the planned segments;
    ``missing``: the largest distance of a planned point from the drawn segments; ``ratios``:
    drawn length / planned length per planned path (a path drawn twice is near 2, or between 1
    and 2 when its first pass was cut short; for a dot, the number of times it was dabbed);
    ``runs``: pen-down runs per planned path.
    """
    pa, pb, owner, _ = planned_segments(plan)
    da, db = drawn_segments(sim)
    drawn_pts = _samples(da, db)
    planned_pts = _samples(pa, pb)
    stray = float(_near(drawn_pts, pa, pb).max()) if len(drawn_pts) else 0.0
    missing = float(_near(planned_pts, da, db).max()) if len(da) else np.inf
    # Drawn length per planned path. Each pen-down run of the recording (touching segments
    # between two lifts) draws one path, and starts where that path starts.
    runs, cur = [], []
    for seg in sim.segments:
        if seg.touch:
            cur.append(seg)
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    starts = np.array([p.xy[0] for p in plan.paths])
    drawn_len = np.zeros(len(plan.paths))
    drawn_runs = np.zeros(len(plan.paths), int)
    for run in runs:
        first = np.array(run[0].start[:2])
        k = int(np.argmin(np.linalg.norm(starts - first, axis=1)))
        drawn_runs[k] += 1
        drawn_len[k] += sum(
            float(np.hypot(sg.end[0] - sg.start[0], sg.end[1] - sg.start[1])) for sg in run
        )
    planned_len = np.array([p.length for p in plan.paths])
    ratios = np.where(
        planned_len > 0, drawn_len / np.maximum(planned_len, 1e-12), drawn_runs.astype(float)
    )
    return {"stray": stray, "missing": missing, "ratios": ratios, "runs": drawn_runs}


# ---- tests of the stand-in ----------------------------------------------------------------


def test_standin_is_a_valid_stroke_list_starting_at_the_widest_end():
    sl = standin_strokes("coins")
    assert len(sl.strokes) > 20
    for s in sl.strokes:
        assert s.widths[0] >= s.widths[-1]
        assert (s.points[:, 0] >= 0).all() and (s.points[:, 0] <= sl.width).all()
        assert (s.points[:, 1] >= 0).all() and (s.points[:, 1] <= sl.height).all()


def test_painted_strokes_parse():
    sl = painted_strokes("chelsea")
    assert len(sl.strokes) > 50
    assert all(0 <= c <= 255 for s in sl.strokes for c in s.color)


def test_compare_drawing_sees_strays_gaps_and_repeats():
    from bench.bench_devices import cosimulate
    from brushgraph.commands.plot import simulator_for
    from devices.gcode import to_gcode
    from devices.plan import build_plan
    from devices.profiles import load_profile
    from devices.run import PlotRun
    from simulators.grbl_sim import Segment

    prof = load_profile("pen-z")
    plan = build_plan(painted_strokes("chelsea"), prof)
    sim = simulator_for(prof)
    cosimulate(PlotRun(plan, to_gcode(plan)), sim)
    good = compare_drawing(plan, sim)
    assert good["stray"] <= 0.1 and good["missing"] <= 0.1 and np.allclose(good["ratios"], 1)
    # drop the first drawn XY segment: something planned is now missing
    k = next(i for i, s in enumerate(sim.segments) if s.touch and s.start[:2] != s.end[:2])
    seg = sim.segments.pop(k)
    assert compare_drawing(plan, sim)["missing"] > 0.1
    sim.segments.insert(k, seg)
    # draw a stray line and repeat a stroke
    sim.segments.append(Segment((1.0, 1.0, 0.0), (5.0, 1.0, 0.0), 0, 0, True, 0))
    run = [s for s in sim.segments if s.line in (seg.line - 1, seg.line, seg.line + 1)]
    sim.segments += run
    bad = compare_drawing(plan, sim)
    assert bad["stray"] > 0.1 and (bad["ratios"] > 1.5).any()
