"""Plotter inputs and checks for the device benches and tests: the painting engine's strokes for
a downscaled ``skimage.data`` image, and how a simulator's drawing compares with its plan. Both
bench and tests import this module (tests through ``tests/devices_support.py``), so neither
imports the other's."""

from __future__ import annotations

import functools

import numpy as np
import skimage.data
from skimage import transform

from devices.plan import Plan
from devices.strokes import StrokeList, parse_strokes
from simulators.grbl import GrblSim


def data_image(name: str, scale: float) -> np.ndarray:
    """An ``skimage.data`` image rescaled by ``scale``, as (H, W, 3) uint8 RGB."""
    img = getattr(skimage.data, name)()
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    img = transform.rescale(img[:, :, :3], scale, channel_axis=2, anti_aliasing=True)
    return (img * 255).round().astype(np.uint8)


@functools.lru_cache(maxsize=8)
def painted_strokes(name: str = "chelsea", scale: float = 0.15) -> StrokeList:
    """The painting engine's stroke list for a downscaled ``skimage.data`` image."""
    from engine.painting import PaintConfig, paint

    return parse_strokes(paint(data_image(name, scale), PaintConfig()).to_json())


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
