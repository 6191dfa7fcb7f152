"""Issue 28's Freehand defects (items 1, 2 and 5) in the real page, on a synthetic polar bear
whose right answer is known: a sky band over a gently waving horizon, three dark rocks on it
(their corners end the horizon's pieces, which a Smooth stroke follows from junction to
junction), snow below and a bear in the snow, clear of the frame, so that the snow joins around
it: 6 regions at λ 0.5, the page's start. A Freehand line from the horizon down to the bear's
back separates nothing; one from the horizon down to the bottom frame, beside the bear, cuts
the snow in two. The engine's side of each is shown on a bear made from labels in
tests/test_brushes_freehand_report.py; these tests drive the whole path: upload, prepare, the
page's brushes, the hub and its toasts."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import state_faces
from engine.regions import region_label_image
from events.replay import replay
from tests.browser_support import (
    body,
    browser,
    create_document,
    open_document,
    server,
    shot,
)
from tests.freehand_support import (
    H,
    W,
    bear_top_y,
    freehand,
    horizon_y,
    polar_bear_png,
    settle,
    smooth_along,
)

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures


@pytest.fixture(scope="module")
def photo() -> bytes:
    return polar_bear_png()


def n_regions(server, doc_id: str, seq: int) -> int:
    """How many regions the document has at ``seq`` (the server's account)."""
    r = replay(server.store, doc_id, seq)
    return state_faces(r.base, r.state).n_regions


def small_regions(server, doc_id: str, seq: int) -> int:
    """How many regions of at most 3 px the document has at ``seq`` (the server's account)."""
    r = replay(server.store, doc_id, seq)
    t = r.state.content.topology
    leaves = r.base.hierarchy.labels if t is None else t.labels
    areas = np.bincount(region_label_image(leaves, state_faces(r.base, r.state)).ravel())
    return int(((areas > 0) & (areas <= 3)).sum())


def test_1_a_freehand_line_that_separates_nothing_says_so_and_changes_nothing(
    server, browser, photo
):
    doc = create_document(server, image=photo, max_side=W)
    page, errors = open_document(browser, server, doc)
    head = int(body(page, "seq"))
    x = 124.0  # the bear's back; the horizon's piece between two rocks
    smooth_along(page, x, horizon_y(x))
    assert settle(page, head + 1)["toast"] == "Smooth: 1 outline smoothed"
    smooth_along(page, x, bear_top_y(x))
    before = settle(page, head + 2)
    assert n_regions(server, doc["doc_id"], head + 2) == 6  # sky, three rocks, snow, bear
    curves = page.evaluate("window.brushgraph.live.geometry.size")
    # the stroke: from the horizon straight down to 3 px into the bear's back
    top, back = horizon_y(x), bear_top_y(x) + 3
    freehand(page, [[x, y] for y in np.linspace(top, back, 19).tolist()])
    after = settle(page, head + 3)
    shot(page, "1-freehand-separates-nothing")
    assert after["toast"].startswith("Add edges changed nothing: the line separates nothing")
    assert after["hash"] == before["hash"]  # nothing changed, the smoothing included
    assert page.evaluate("window.brushgraph.live.geometry.size") == curves == 2
    assert errors == []
    page.context.close()


@pytest.fixture(scope="module")
def cut(server, browser, photo) -> dict:
    """The horizon smoothed left of the first rock, then a Freehand line from just below it down
    to the bottom frame, which cuts the snow in two: what the page said and the server holds."""
    doc = create_document(server, image=photo, max_side=W)
    page, errors = open_document(browser, server, doc)
    head = int(body(page, "seq"))
    x = 30.0  # left of the bear, which spans x 84..180, and of the first rock
    smooth_along(page, x, horizon_y(x))  # the horizon where the line will start
    smoothed = settle(page, head + 1)["toast"]
    curves = page.evaluate("window.brushgraph.live.geometry.size")
    freehand(page, [[x, y] for y in np.linspace(horizon_y(x) + 2, H - 1, 43).tolist()])
    said = settle(page, head + 2)["toast"]
    shot(page, "2-5-freehand-cut")
    out = {
        "smoothed": smoothed,
        "said": said,
        "curves": (curves, page.evaluate("window.brushgraph.live.geometry.size")),
        "slivers": tuple(small_regions(server, doc["doc_id"], head + k) for k in (1, 2)),
        "regions": tuple(n_regions(server, doc["doc_id"], head + k) for k in (1, 2)),
        "geometry": tuple(
            replay(server.store, doc["doc_id"], head + k).state.content.geometry for k in (1, 2)
        ),
        "errors": errors,
    }
    page.context.close()
    return out


def test_2_and_5_a_freehand_cut_leaves_no_slivers_and_keeps_the_smoothing_it_meets(cut):
    assert cut["smoothed"] == "Smooth: 1 outline smoothed"
    assert cut["regions"] == (6, 7)  # the snow cut in two
    assert cut["said"].startswith("Add edges: 1 outline added, "), cut["said"]
    assert cut["said"].endswith(", regions 6 → 7"), cut["said"]
    assert cut["slivers"][1] == cut["slivers"][0]  # no new 1-3 px region
    # the horizon keeps its smoothing: the line's junction splits it into pieces that keep
    # every point of its smoothed curve and add only the junction, on that curve
    before, after = cut["geometry"]
    assert cut["curves"][1] > cut["curves"][0] == len(before) == 1
    assert len(after) == 2
    old = curve_points(before)
    assert old <= curve_points(after)
    (curve,) = before.values()
    added = curve_points(after) - old
    assert len(added) <= 1 and all(off_curve(p, curve) < 0.05 for p in added), added
    assert cut["errors"] == []


def test_5_the_toast_does_not_call_the_cut_horizon_reshaped(cut):
    assert cut["said"] == "Add edges: 1 outline added, regions 6 → 7", cut["said"]


def curve_points(geometry: dict) -> set[tuple[float, float]]:
    return {(float(x), float(y)) for poly in geometry.values() for x, y in poly}


def off_curve(point: tuple[float, float], curve) -> float:
    """Distance (px) from ``point`` to the polyline ``curve``, (N, 2) points."""
    c = np.asarray(curve, dtype=np.float64)
    a, d = c[:-1], np.diff(c, axis=0)
    t = np.clip(((np.asarray(point) - a) * d).sum(1) / np.maximum((d * d).sum(1), 1e-12), 0, 1)
    return float(np.hypot(*(a + t[:, None] * d - np.asarray(point)).T).min())
