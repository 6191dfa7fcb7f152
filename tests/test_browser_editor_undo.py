"""Undo and redo in the real page tell the truth: after an undo the page shows the State from
before the edit (the hub's state_hash, the page's own mirror of visible edges and curves, and
the SVG export), and each toast names what the undo or redo did, in outlines and regions, as
the edit's own toast did. Driven on the synthetic polar bear of tests/freehand_support.py, whose
answer is known: a Freehand line from the smoothed horizon to the bottom frame cuts the snow in
two (6 -> 7 regions)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.browser_support import (
    MIRROR,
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
    freehand,
    horizon_y,
    polar_bear_png,
    settle,
    smooth_along,
)

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures


def test_undo_and_redo_of_a_freehand_cut_say_what_they_did_and_restore_the_view(server, browser):
    doc = create_document(server, image=polar_bear_png(), max_side=W)
    page, errors = open_document(browser, server, doc)
    head = int(body(page, "seq"))
    x = 30.0
    smooth_along(page, x, horizon_y(x))
    assert settle(page, head + 1)["toast"] == "Smooth: 1 outline smoothed"
    before = page.evaluate(MIRROR)
    freehand(page, [[x, y] for y in np.linspace(horizon_y(x) + 2, H - 1, 43).tolist()])
    cut = settle(page, head + 2)
    assert cut["toast"] == "Add edges: 1 outline added, regions 6 → 7", cut["toast"]
    after = page.evaluate(MIRROR)
    page.keyboard.press("Control+z")
    undone = settle(page, head + 3)
    shot(page, "editor-undo-freehand")
    assert undone["toast"] == "Undo: 1 outline removed, regions 7 → 6", undone["toast"]
    assert page.evaluate(MIRROR) == before
    page.keyboard.press("Control+Shift+z")
    redone = settle(page, head + 4)
    assert redone["toast"] == "Redo: 1 outline added, regions 6 → 7", redone["toast"]
    assert page.evaluate(MIRROR) == after
    assert errors == []
    page.context.close()
