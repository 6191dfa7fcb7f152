"""Add edges (Split) puts the outline where the stroke is (issue 28 item 10): on maps whose
answer is known, the edges it shows lie along the stroke, never an edge that merely crosses
the brush, and when the edges under the stroke close no region it says so in outlines and
regions, or draws the outline freehand along the stroke."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from engine.brushes.brush_stroke import resample
from engine.brushes.split import ALONG_STROKE, DEFAULT
from engine.brushes.synthetic import base_from_labels
from engine.core import apply_event, content_graph, initial_state, state_faces

LAM = 0.1
RADIUS = 6.0


def _image(labels: np.ndarray, greys: list[int]) -> np.ndarray:
    g = np.array(greys, dtype=np.uint8)[labels]
    return np.repeat(g[:, :, None], 3, axis=2)


@pytest.fixture(scope="module")
def cross_map():
    """Four faint quarters meeting at (30, 32): a horizontal boundary at y = 32 and a vertical
    one at x = 30 (both hidden at λ 0.1, equally faint), a strong region right of x = 64."""
    labels = np.zeros((64, 96), np.int32)
    labels[:32, 30:64] = 1
    labels[32:, :30] = 2
    labels[32:, 30:64] = 3
    labels[:, 64:] = 4
    s = {(0, 1): 0.06, (2, 3): 0.06, (0, 2): 0.06, (1, 3): 0.06}
    s.update({(k, 4): 0.8 for k in range(4)})
    return base_from_labels(_image(labels, [100, 102, 104, 106, 200]), labels, s)


def _rules(base, version: int):
    b = replace(base, engine_version=str(version))
    return b, replace(initial_state(b, LAM), base_id=b.base_id)


def _farthest(base, state, edges, stroke) -> float:
    """The largest distance (px) from a point of ``edges`` to the stroke polyline."""
    graph = content_graph(base, state.content)
    tree = cKDTree(resample(np.asarray(stroke, float), 0.25))
    far = 0.0
    for e in edges:
        pts = graph.points[graph.offsets[e] : graph.offsets[e + 1]].astype(float)
        far = max(far, float(tree.query(pts)[0].max()))
    return far


STROKE = [[8, 31], [20, 33], [32, 32], [44, 31], [56, 32]]


def test_add_edges_shows_the_outline_along_the_stroke_not_the_one_crossing_it(cross_map):
    base, st = _rules(cross_map, ALONG_STROKE)
    st1, diff, rep = apply_event(base, st, "split.stroke", {"points": STROKE, "radius": RADIUS})
    assert rep["applied"] and rep["behaviour"] == "paint"
    assert diff["shown"]
    # every point of every edge it shows lies within a few px of the brush
    assert _farthest(base, st1, diff["shown"], STROKE) <= RADIUS + DEFAULT.paint_slack
    # the horizontal boundary is whole and the vertical one still hidden: one region more
    vis = state_faces(base, st1).visible
    pairs = [tuple(p) for p in base.graph.edge_regions.tolist()]
    horizontal = [k for k, p in enumerate(pairs) if p in ((0, 2), (1, 3))]
    vertical = [k for k, p in enumerate(pairs) if p in ((0, 1), (2, 3))]
    assert vis[horizontal].all() and not vis[vertical].any()
    assert state_faces(base, st1).n_regions == state_faces(base, st).n_regions + 1


def test_a_stroke_over_part_of_an_outline_shows_it_continuing_along_its_line(cross_map):
    """Stroked from x = 8 to 40 only: the horizontal outline is shown to the strong edge at
    x = 64 (it continues the stroke's line), the crossing one is not."""
    base, st = _rules(cross_map, ALONG_STROKE)
    stroke = [[8, 31], [24, 33], [40, 32]]
    st1, diff, rep = apply_event(base, st, "split.stroke", {"points": stroke, "radius": RADIUS})
    assert rep["applied"]
    graph = content_graph(base, st1.content)
    ys = np.concatenate([graph.edge_points(e)[:, 1] for e in diff["shown"]])
    assert np.abs(ys - 32).max() <= DEFAULT.paint_slack
    assert state_faces(base, st1).n_regions == state_faces(base, st).n_regions + 1


def test_version_10_rules_painted_the_crossing_outline_far_from_the_stroke(cross_map):
    """The defect, kept for the documents made before version 11 (their logs replay as made)."""
    base, st = _rules(cross_map, ALONG_STROKE - 1)
    st1, diff, rep = apply_event(base, st, "split.stroke", {"points": STROKE, "radius": RADIUS})
    assert rep["behaviour"] == "paint" and rep["applied"]
    assert _farthest(base, st1, diff["shown"], STROKE) > 25


def test_a_stroke_whose_outlines_close_nothing_falls_back_and_says_so_in_user_terms(cross_map):
    """A short stroke in the top-left quarter along the vertical boundary's upper half: that
    half alone closes nothing (the quarters stay joined below), Cut finds no path, so Add
    edges draws the outline freehand along the stroke or refuses in outlines and regions."""
    base, st = _rules(cross_map, ALONG_STROKE)
    stroke = [[30, 6], [31, 14], [30, 22]]
    st1, diff, rep = apply_event(base, st, "split.stroke", {"points": stroke, "radius": 4.0})
    words = " ".join(str(rep.get(k, "")) for k in ("reason", "because"))
    for jargon in ("candidates", "dangle", "Paint", "Cut", "score"):
        assert jargon not in words, words
    if rep["applied"]:
        assert rep["action"] == "freehand"
        assert _farthest(base, st1, diff["shown"], stroke) <= 4.0 + DEFAULT.paint_slack
    else:
        assert "outline" in words or "region" in words
        assert diff["shown"] == [] and diff["hidden"] == []
