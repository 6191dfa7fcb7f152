"""The web editor's photo SVG follows its Detail slider (events/live/exports.py): at the
position that shows the State's λ it is the drawing ``vectorize --detail`` makes there, the
leaves merged by fit, with the document's edits held."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.core import apply_event, initial_state, prepare, render_svg, state_faces
from engine.presets import DEFAULT_PRESET, PRESETS, detail_keep, detail_lambda, svg_options
from engine.regions import FORCED_HIDDEN, FORCED_VISIBLE
from events.live import exports
from events.live.detail import detail_scale, position_index, scale_lambdas, slider_position
from tests.conftest import small

COMPACT = "photo"  # the preset whose drawing follows the slider


def fills(svg: str) -> int:
    """Filled paths (regions and texture blobs), as bench_vector counts them."""
    return len(re.findall(r'<path[^>]* fill="(?:#|url)', svg))


def at(base, lam: float):
    state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam})
    return state


@pytest.fixture(scope="module", params=["coffee", "rocket"])
def base(request):
    return prepare(small(request.param, 256))


def test_the_compact_preset_is_the_default_and_merges():
    assert DEFAULT_PRESET == COMPACT and PRESETS[COMPACT].keep < 1.0


def test_scale_lambdas_are_detail_lambda_at_every_position(base):
    h = base.hierarchy
    merges = h.altitudes[h.n_leaves :]
    want = [detail_lambda(h.n_leaves, merges, i / 200) for i in range(201)]
    assert scale_lambdas(base).tolist() == want
    assert detail_scale(base)["lambda"] == want


@settings(max_examples=80, deadline=None)
@given(lam=st.floats(0.0, 1.0))
def test_the_position_of_a_lambda_is_the_coarsest_step_at_or_below_it(base, lam):
    lams = scale_lambdas(base)
    i = position_index(lams, lam)
    assert lams[i] <= lam and (i == 0 or lams[i - 1] > lam)
    assert slider_position(base, lam) == i / 200


def test_the_photo_download_at_a_position_is_vectorize_detail_there(base):
    table = detail_scale(base)
    n = base.n_leaves
    at_zero = at(base, 0.0)
    drawn = []
    for i in (120, 150, 180, 190, 200):
        state = at(base, table["lambda"][i])
        assert position_index(table["lambda"], state.content.lam) <= i
        d = slider_position(base, state.content.lam)
        got = exports.svg(base, state, COMPACT)
        # the command line's --detail d: λ 0, the preset's options, the leaves kept at d
        want = render_svg(
            base, at_zero, **{**svg_options(PRESETS[COMPACT]), "keep": detail_keep(n, d)}
        )
        assert got == want, i
        assert fills(got) <= table["paths"][round(d * 200)]
        drawn.append(fills(got))
    assert drawn == sorted(drawn) and drawn[-1] == n  # the fine end: every leaf region
    # finer positions than the photo preset's fixed share of the leaves: more paths than it
    preset = render_svg(base, at(base, PRESETS[COMPACT].lam), **svg_options(PRESETS[COMPACT]))
    assert drawn[-2] > 2 * fills(preset) and drawn[0] < fills(preset)


def test_other_presets_draw_the_states_own_cut(base):
    state = at(base, detail_scale(base)["lambda"][150])
    for name in ("detailed", "poster", "outline"):
        assert exports.svg(base, state, name) == render_svg(
            base, state, **svg_options(PRESETS[name])
        )
    assert exports.svg(base, state, None) == render_svg(base, state)


def test_the_same_document_and_position_give_the_same_bytes():
    image = small("chelsea", 200)
    svgs = []
    for _ in range(2):
        b = prepare(image)
        svgs.append(exports.svg(b, at(b, detail_scale(b)["lambda"][170]), COMPACT))
    assert svgs[0] == svgs[1]


def test_a_merge_stroke_stays_one_region_of_the_photo_drawing():
    base = prepare(small("astronaut", 192))
    lam = float(scale_lambdas(base)[130])
    before = at(base, lam)
    after, _, report = apply_event(
        base, before, "merge.stroke", {"points": [[60, 40], [120, 60]], "radius": 8}
    )
    assert report["applied"]
    cut = state_faces(base, after)
    f = after.content.forced
    g = base.graph
    # the regions the stroke made: they hold an edge it hid that λ would show
    hid = np.flatnonzero((f == FORCED_HIDDEN) & (g.edge_strength > lam))
    made = np.unique(cut.leaf_region[g.edge_regions[hid, 1]])
    assert made.shape[0] >= 1
    drawn = state_faces(base, exports.detail_state(base, after))
    free = state_faces(base, exports.detail_state(base, before))
    assert drawn.n_regions < free.n_regions == base.n_leaves
    for r in made:
        leaves = np.flatnonzero(cut.leaf_region == r)
        assert np.unique(drawn.leaf_region[leaves]).shape[0] == 1
        assert np.unique(free.leaf_region[leaves]).shape[0] > 1
    # everywhere else the drawing merges from the leaves, as without the stroke
    elsewhere = ~np.isin(cut.leaf_region, made)
    assert np.unique(drawn.leaf_region[elsewhere]).shape[0] == int(elsewhere.sum())
    assert exports.svg(base, after, COMPACT) != exports.svg(base, before, COMPACT)


def test_split_marks_and_reshaped_edges_stay_in_the_photo_drawing():
    base = prepare(small("astronaut", 192))
    lam = float(scale_lambdas(base)[130])
    state = at(base, lam)
    split, _, rep = apply_event(
        base, state, "split.stroke", {"points": [[40, 120], [90, 150]], "radius": 6}
    )
    smooth, _, rep2 = apply_event(
        base, split, "smooth.stroke", {"points": [[x, 96] for x in range(0, 192, 3)], "radius": 6}
    )
    assert rep["applied"] and rep2["applied"]
    drawn = exports.detail_state(base, smooth).content
    marks = smooth.content.forced
    assert np.all(drawn.forced[marks == FORCED_VISIBLE] == FORCED_VISIBLE)
    assert np.all(drawn.forced[marks == FORCED_HIDDEN] == FORCED_HIDDEN)
    shown = state_faces(base, smooth).visible
    reshaped = np.array([k for k in smooth.content.geometry if shown[k]])
    assert reshaped.shape[0] > 0 and np.all(drawn.forced[reshaped] == FORCED_VISIBLE)
    assert drawn.lam == 0.0 and drawn.geometry is smooth.content.geometry


def test_a_freehand_line_stays_in_the_photo_drawing():
    base = prepare(small("astronaut", 192))
    state = at(base, float(scale_lambdas(base)[150]))
    line = [[20, 100], [100, 110], [170, 90]]
    drawn_in, _, rep = apply_event(
        base, state, "freehand.stroke", {"points": line, "radius": 4, "mode": "manual"}
    )
    assert rep["applied"] and rep["edges_retired"]
    on_path = np.flatnonzero(drawn_in.content.forced == FORCED_VISIBLE)
    drawn = exports.detail_state(base, drawn_in)
    assert on_path.shape[0] > 0 and np.all(drawn.content.forced[on_path] == FORCED_VISIBLE)
    # each that parts two regions of the document parts two at λ 0 (none is merged across)
    parts = state_faces(base, drawn_in).visible[on_path]
    assert parts.any() and np.all(state_faces(base, drawn).visible[on_path][parts])
    assert drawn.content.topology is drawn_in.content.topology
    assert exports.svg(base, drawn_in, COMPACT) != exports.svg(base, state, COMPACT)
