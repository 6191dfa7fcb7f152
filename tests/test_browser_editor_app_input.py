"""What the editor's input does in the real page against the real hub, on the shapes picture
(160x200): a stroke drawn wholly in the grey margin makes no edit, an undo while our own edits
are on their way says to wait (they change the stack once confirmed), and a brush the event
schema refuses is told in words, naming the brush and the field, with the schema's own text in
the console."""

from __future__ import annotations

import pytest

from engine.limits import MAX_RADIUS
from tests.browser_support import (
    TIMEOUT,
    body,
    browser,
    create_document,
    open_document,
    server,
    set_range,
    wait_seq,
)

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures

#: The texts of the page's notices so far (toasts, in order).
FEEDBACK = "() => window.brushgraph.feedback.map((f) => f.text)"

#: Hold every intent the page sends (in window.heldIntents) until RELEASE sends them.
HOLD = """() => { const ch = window.brushgraph.channel; window.heldIntents = [];
  window.sendDirect = ch.send.bind(ch);
  ch.send = (msg) => msg.type === 'intent' ? window.heldIntents.push(msg) : window.sendDirect(msg);
}"""
RELEASE = """() => { const ch = window.brushgraph.channel; ch.send = window.sendDirect;
  for (const msg of window.heldIntents) ch.send(msg); window.heldIntents = []; }"""


@pytest.fixture()
def shapes(server, browser):
    """A fresh shapes document, open in the editor; its console lines are collected."""
    doc = create_document(server)
    page, errors = open_document(browser, server, doc)
    console: list[str] = []
    page.on("console", lambda m: console.append(m.text))
    yield page, errors, console
    page.context.close()


def drag(page, points: list[list[float]]) -> None:
    """Drag the selected brush through image-pixel ``points`` (screen points between them)."""
    screen = [page.evaluate("([x, y]) => window.brushgraph.toScreen(x, y)", p) for p in points]
    page.mouse.move(*screen[0])
    page.mouse.down()
    for x, y in screen[1:]:
        page.mouse.move(x, y)
    page.mouse.up()


def new_notice(page, before: int) -> str:
    """Wait for a notice after the first ``before`` ones and return the first such."""
    page.wait_for_function(f"window.brushgraph.feedback.length > {before}", timeout=TIMEOUT)
    return page.evaluate(FEEDBACK)[before]


def test_a_stroke_wholly_in_the_margin_makes_no_edit(shapes):
    page, errors, _ = shapes
    head = int(body(page, "seq"))
    radius = page.evaluate("window.brushgraph.radius")
    page.keyboard.press("a")
    # left of the picture, further than the brush reaches (clamped, it ran along x = 0)
    x = -(radius + 4)
    assert page.evaluate("([x, y]) => window.brushgraph.toScreen(x, y)[0]", [x, 20]) > 0
    seen = len(page.evaluate(FEEDBACK))
    drag(page, [[x, 20 + 10 * i] for i in range(9)])
    assert new_notice(page, seen) == "The stroke is outside the picture"
    # an edit after it: had the stroke gone out, it would be committed before this one
    set_range(page, "#lambda", 0.3)
    wait_seq(page, head + 1)
    assert int(body(page, "seq")) == head + 1
    assert errors == []


def test_undo_while_an_edit_is_unconfirmed_says_to_wait(shapes):
    page, errors, _ = shapes
    head = int(body(page, "seq"))
    assert page.evaluate("window.brushgraph.live.undo") == 0
    page.evaluate(HOLD)
    set_range(page, "#lambda", 0.3)
    seen = len(page.evaluate(FEEDBACK))
    page.keyboard.press("Control+z")
    assert new_notice(page, seen) == "Wait: 1 edit not yet confirmed"
    page.evaluate(RELEASE)
    wait_seq(page, head + 1)
    page.wait_for_function("window.brushgraph.live.undo === 1", timeout=TIMEOUT)
    page.keyboard.press("Control+z")
    wait_seq(page, head + 2)
    assert errors == []


def test_a_brush_the_schema_refuses_is_told_in_words(shapes):
    page, errors, console = shapes
    too_big = MAX_RADIUS + 88
    said = f"Add edges was not applied: the brush size must be at most {MAX_RADIUS:g} px"
    stroke = {"points": [[30, 120], [50, 120]], "radius": too_big, "shift": False}
    # this page's own check, before anything is sent
    seen = len(page.evaluate(FEEDBACK))
    page.evaluate("p => window.brushgraph.sendEvent('split.stroke', p)", stroke)
    assert new_notice(page, seen) == said
    # the hub's check, for a page whose schema let it through
    seen = len(page.evaluate(FEEDBACK))
    page.evaluate(
        """p => { const s = window.brushgraph.schema; const check = s.check;
        s.check = () => []; window.brushgraph.sendEvent('split.stroke', p); s.check = check; }""",
        stroke,
    )
    assert new_notice(page, seen) == said
    assert page.evaluate("window.brushgraph.lastError.field") == "payload.radius"
    hub_text = page.evaluate("window.brushgraph.lastError.message")
    assert "payload.radius" in hub_text
    assert any(hub_text.split(": ", 1)[1] in line for line in console), console
    assert errors == []
