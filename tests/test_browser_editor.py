"""The editor's defects of issue 28, each driven in the real page (headless Chromium) against the
real hub on loopback; each test is named after the defect it covers."""

from __future__ import annotations

import uuid

import pytest
from browser_support import (
    TIMEOUT,
    body,
    browser,
    create_document,
    open_document,
    open_page,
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


def test_6_share_link_pasted_on_start_page_opens_it(server, browser):
    doc = create_document(server)
    page, errors = open_page(browser, server.url + "/")
    page.wait_for_selector("#start:not([hidden])")
    # Pasting a link into the address bar of this tab changes only the part after '#'.
    page.goto(f"{server.url}/#doc={doc['doc_id']}&token={doc['edit_token']}")
    page.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    assert "token" not in page.url
    assert page.is_enabled("button.brush[data-brush='split.stroke']")
    assert errors == []
    page.context.close()


@pytest.mark.parametrize(
    ("link", "says"),
    [
        (f"#doc={uuid.UUID(int=7)}&token=not-a-real-token", "Unknown document"),
        ("#doc=nonsense&token=abc", "does not name a document"),
        ("#doc={doc}&token=wrong-token", "key does not open"),
    ],
    ids=["unknown-document", "malformed-link", "wrong-token"],
)
def test_6_bad_or_unknown_link_says_so_and_offers_the_way_back(server, browser, link, says):
    doc = create_document(server)
    page, errors = open_page(browser, f"{server.url}/{link.format(doc=doc['doc_id'])}")
    page.wait_for_selector(f"#problem:has-text('{says}')", timeout=TIMEOUT)
    assert page.is_hidden("#editor")  # no empty editor with live controls
    shot(page, f"6-bad-link-{says.split()[0].lower()}")
    page.click("#problem-back")
    page.wait_for_selector("#start:not([hidden])", timeout=TIMEOUT)
    assert page.is_visible("#create")
    assert errors == []
    page.context.close()
