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


def _seg_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) distance from each point to the nearest of the segments a[i]→b[i] (2-D)."""
    ab = b - a
    L2 = np.maximum((ab**2).sum(axis=1), 1e-18)
    best = np.full(len(points), np.inf)
    for k in range(0, len(points), 2048):
        p = points[k : k + 2048, None, :]
        t = np.clip(((p - a) * ab).sum(axis=2) / L2, 0, 1)
        d = np.linalg.norm(p - (a + t[..., None] * ab), axis=2)
        best[k : k + 2048] = d.min(axis=1)
    return best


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


def _samples(a, b, step=0.5):
    pts = []
    for p, q in zip(a, b, strict=True):
        n = max(2, int(np.ceil(np.linalg.norm(q - p) / step)) + 1)
        t = np.linspace(0, 1, n)[:, None]
        pts.append(p + t * (q - p))
    return np.vstack(pts) if pts else np.zeros((0, 2))


def compare_drawing(plan: Plan, sim: GrblSim, tol: float = 0.1) -> dict:
    """How the simulator's drawing compares with the plan.

    Returns ``stray``: the largest distance (mm) of a drawn point from the planned segments;
    ``missing``: the largest distance of a planned point from the drawn segments; ``ratios``:
    drawn length / planned length per planned path (a path drawn twice is near 2, or between 1
    and 2 when its first pass was cut short).
    """
    pa, pb, owner, _ = planned_segments(plan)
    da, db = drawn_segments(sim)
    drawn_pts = _samples(da, db)
    planned_pts = _samples(pa, pb)
    stray = float(_seg_distances(drawn_pts, pa, pb).max()) if len(drawn_pts) else 0.0
    missing = float(_seg_distances(planned_pts, da, db).max()) if len(da) else np.inf
    # drawn length per planned path: each drawn segment belongs to the path nearest its middle
    mid = (da + db) / 2
    nearest = np.empty(len(mid), int)
    for k in range(len(mid)):
        ab = pb - pa
        t = np.clip(((mid[k] - pa) * ab).sum(1) / np.maximum((ab**2).sum(1), 1e-18), 0, 1)
        nearest[k] = owner[np.argmin(np.linalg.norm(mid[k] - (pa + t[:, None] * ab), axis=1))]
    drawn_len = np.bincount(nearest, np.linalg.norm(db - da, axis=1), minlength=len(plan.paths))
    planned_len = np.array([max(p.length, 1e-9) for p in plan.paths])
    return {"stray": stray, "missing": missing, "ratios": drawn_len / planned_len}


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
