"""The hub's downloads: a document State as SVG at a preset, as a stroke list (JSON) and as
G-code.

The SVG of a compact preset (one that merges regions by fit, ``keep`` below 1: photo) follows
the Detail slider: at the slider position that shows the State's λ
(:func:`events.live.detail.slider_position`) it keeps ``engine.presets.detail_keep`` of the
leaf regions, merged by fit from the leaves with texture blobs, the drawing the command line's
``vectorize --detail`` makes at that level (the same ``render_svg`` call with the same keep),
with the document's edits kept (:func:`detail_state`). Other presets draw the State's own cut.

The hub composes the engine's painting view (``engine.core.stroke_list``: the State's
``paint.configured`` settings, defaults before one, then its enhancements) with the devices'
planner only here. Both load on first use (``engine.core.stroke_list`` imports the painting
engine when called, :func:`gcode` the devices), so the hub starts without them.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from engine.contour_graph import OUTSIDE
from engine.core import Base, State, content_graph, render_svg, state_faces, stroke_list
from engine.errors import InputError
from engine.presets import PRESETS, detail_keep, svg_options
from engine.regions import FOLLOW, FORCED_HIDDEN, FORCED_VISIBLE
from events.live.detail import slider_position

DEFAULT_PROFILE = "pen-servo"


def svg(base: Base, state: State, preset: str | None = None) -> str:
    """The State's SVG drawing at ``preset`` (a name of :data:`engine.presets.PRESETS`; None:
    every region of the cut, flat). A compact preset keeps as many paths as the Detail slider
    names at the State's λ (see the module's docstring); any other draws the State's cut."""
    if preset is None:
        return render_svg(base, state)
    if preset not in PRESETS:
        raise InputError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    options = svg_options(PRESETS[preset])
    if options["keep"] >= 1.0:
        return render_svg(base, state, **options)
    options["keep"] = detail_keep(base.n_leaves, slider_position(base, state.content.lam))
    return render_svg(base, detail_state(base, state), **options)


def detail_state(base: Base, state: State) -> State:
    """The State the slider's compact drawing merges from: at λ 0 (every leaf region, so the
    merge by fit chooses the boundaries), with the edits the State's cut shows held.

    A mark a brush set stays (forced visible edges are never merged across; forced hidden ones
    stay hidden). Besides: a region of the cut that a Merge stroke made (it holds an edge forced
    hidden that λ would show) stays one region, its inner edges hidden, so no boundary comes
    back inside it one leaf over; an edge a brush reshaped that the cut shows stays, so its new
    shape is drawn. Without edits this is the State at λ 0, as ``vectorize --detail`` draws.
    """
    c = state.content
    graph = content_graph(base, c)
    cut = state_faces(base, state)
    n = int(c.forced.shape[0])  # the marks cover the graph's edges
    forced = np.array(c.forced, dtype=np.int8)
    side_a, side_b = graph.edge_regions[:n, 0], graph.edge_regions[:n, 1]
    inner = side_a != OUTSIDE
    region_b = cut.leaf_region[side_b]
    region_a = np.where(inner, cut.leaf_region[np.maximum(side_a, 0)], -1)
    within = inner & (region_a == region_b)  # an edge inside one region of the cut
    merged = (forced == FORCED_HIDDEN) & (graph.edge_strength[:n] > c.lam) & within
    if c.topology is not None:  # an edge Freehand retired is hidden by no one's Merge
        merged &= ~np.asarray(c.topology.retired[:n], dtype=bool)
    held = np.zeros(cut.n_regions, dtype=bool)
    held[region_b[merged]] = True
    forced[within & held[region_b] & (forced == FOLLOW)] = FORCED_HIDDEN
    reshaped = np.zeros(n, dtype=bool)
    reshaped[[k for k in c.geometry if k < n]] = True
    forced[reshaped & cut.visible[:n] & (forced == FOLLOW)] = FORCED_VISIBLE
    if c.lam == 0.0 and np.array_equal(forced, c.forced):
        return state
    return replace(state, content=replace(c, lam=0.0, forced=forced))


def strokes_json(base: Base, state: State) -> bytes:
    """The State's painting (:func:`engine.core.stroke_list`) in the ``brushgraph-strokes``
    JSON format, compact."""
    return json.dumps(stroke_list(base, state).to_json(), separators=(",", ":")).encode()


def gcode(base: Base, state: State, profile: str | None = None, drawing: str = "tool") -> str:
    """G-code for plotting the document on ``profile`` (a shipped profile's name): the same
    plan the as-plotted preview shows (``devices.hardcopy.document_hard_copy``), drawn for the
    tool (``drawing="tool"``) or from the State's on-screen painting (``"painting"``)."""
    from devices.hardcopy import document_hard_copy  # loads the planner: not at hub start
    from devices.profiles import load_profile, profile_names

    name = profile or DEFAULT_PROFILE
    if name not in profile_names():  # names only: a path would read the server's files
        raise InputError(f"unknown profile {name!r} (known: {', '.join(profile_names())})")
    if drawing not in ("tool", "painting"):
        raise InputError(f"drawing must be tool or painting, got {drawing!r}")
    copy = document_hard_copy(base, state, load_profile(name), drawing)
    return "\n".join(copy.program.lines) + "\n"
