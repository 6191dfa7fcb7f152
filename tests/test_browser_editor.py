"""The editor's defects of issue 28, each driven in the real page (headless Chromium) against the
real hub on loopback; each test is named after the defect it covers."""

from __future__ import annotations

import pytest
from browser_support import (
    TIMEOUT,
    body,
    browser,
    create_document,
    open_document,
    server,
    shot,
    wait_seq,
)

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures


def add_lambda_events(page, values) -> int:
    """Commit one threshold.set per value from the page; returns the head seq."""
    for lam in values:
        seq = int(body(page, "seq"))
        page.evaluate(f"window.brushgraph.sendEvent('threshold.set', {{lambda: {lam}}})")
        wait_seq(page, seq + 1)
    return int(body(page, "seq"))


def test_3_history_slider_drag_to_right_end_returns_to_live(server, browser):
    doc = create_document(server)
    page, errors = open_document(browser, server, doc)
    head = add_lambda_events(page, [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8])
    live_box = page.locator("#timeline").bounding_box()
    y = live_box["y"] + live_box["height"] / 2
    right = live_box["x"] + live_box["width"] - 2
    page.mouse.move(right, y)
    page.mouse.down()
    page.mouse.move(live_box["x"] + live_box["width"] * 0.3, y, steps=4)
    page.wait_for_function("document.body.dataset.mode === 'history'", timeout=TIMEOUT)
    page.wait_for_timeout(300)  # the hub's history_state names the event in the label
    hist_box = page.locator("#timeline").bounding_box()
    shot(page, "3-history-drag")
    # The hand goes to the slider's right end as it is drawn now, and a little further.
    target = hist_box["x"] + hist_box["width"] - 2
    page.mouse.move(target, y, steps=6)
    page.mouse.move(target + 1, y)
    page.mouse.up()
    assert hist_box["width"] == live_box["width"]  # the slider never resizes under the pointer
    page.wait_for_function("document.body.dataset.mode === 'live'", timeout=TIMEOUT)
    assert body(page, "shownSeq") == str(head)
    # The next edit is accepted.
    add_lambda_events(page, [0.25])
    assert server.store.event_count(doc["doc_id"]) == head + 1
    assert errors == []
    page.context.close()
