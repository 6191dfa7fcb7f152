"""Two people on one document, each in a browser context of their own, against the real hub:
every edit one makes (Smooth, a Freehand cut, Remove, undo; an Add edges stroke off every
outline changes nothing) reaches the other with
the same state_hash and the same drawing (the page's mirror of visible edges, curves and
Freehand's edges), and the other's toast says what the author's said, under the author's name.
Then the History slider: each step shows the drawing the live page showed at that seq. On the
synthetic polar bear of tests/freehand_support.py (6 regions at λ 0.5; the cut makes 7)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.browser_support import (
    MIRROR,
    TIMEOUT,
    browser,
    brush,
    create_document,
    open_document,
    server,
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


def peer_sees(page, seq: int) -> dict:
    """The page's mirror and its toasts once it has applied ``seq``."""
    page.wait_for_function(f"window.brushgraph.live.seq >= {seq}", timeout=TIMEOUT)
    toasts = page.evaluate("window.brushgraph.feedback.map((f) => f.text)")
    return {"mirror": page.evaluate(MIRROR), "toasts": toasts}


def scrub(page, position: int) -> dict:
    """Move the History slider to ``position``; the mirror the page then shows."""
    seq = page.evaluate(f"window.brushgraph.timeline.seqAt({position})")
    page.eval_on_selector(
        "#timeline",
        "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input', {bubbles: 1})); }",
        position,
    )
    page.wait_for_function(
        "s => window.brushgraph.shown && window.brushgraph.shown.seq === s",
        arg=seq,
        timeout=TIMEOUT,
    )
    return seq, page.evaluate(MIRROR.replace(".live;", ".shown;"))


def test_two_people_see_the_same_edits_and_history_shows_each_as_it_was(server, browser):
    doc = create_document(server, image=polar_bear_png(), max_side=W)
    ann, ann_errors = open_document(browser, server, doc, name="ann")
    bob, bob_errors = open_document(browser, server, doc, name="bob")
    bob.wait_for_function("document.body.dataset.peers === '1'", timeout=TIMEOUT)
    live = {1: ann.evaluate(MIRROR)}
    x = 30.0
    edits = [
        lambda: smooth_along(ann, x, horizon_y(x)),
        lambda: freehand(ann, [[x, y] for y in np.linspace(horizon_y(x) + 2, H - 1, 43).tolist()]),
        lambda: brush(ann, [[180, 60], [200, 100], [220, 140]], "a"),
        lambda: brush(ann, [[x, 80], [x, 110], [x, 140]], "r"),
        lambda: ann.keyboard.press("Control+z"),
    ]
    said = {}
    heard = len(peer_sees(bob, 1)["toasts"])
    for seq, edit in enumerate(edits, start=2):
        edit()
        said[seq] = settle(ann, seq)["toast"]
        live[seq] = ann.evaluate(MIRROR)
        seen = peer_sees(bob, seq)
        assert seen["mirror"] == live[seq], seq
        # the author's words under the author's name; an edit that changed nothing, unsaid
        told = seen["toasts"][heard:]
        heard = len(seen["toasts"])
        assert told == ([] if " changed nothing" in said[seq] else [f"ann · {said[seq]}"])
    assert said == {
        2: "Smooth: 1 outline smoothed",
        3: "Add edges: 1 outline added, regions 6 → 7",
        4: said[4],
        5: "Remove edges: 1 outline removed, regions 7 → 6",
        6: "Undo: 1 outline added, regions 6 → 7",
    }
    assert said[4].startswith("Add edges changed nothing: "), said[4]
    assert live[6] == live[4]
    steps = bob.evaluate("window.brushgraph.timeline.length")
    for position in range(1, steps):
        seq, shown = scrub(bob, position)
        assert shown == live[seq], seq
    assert ann_errors == [] and bob_errors == []
    ann.context.close()
    bob.context.close()
