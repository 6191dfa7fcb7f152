"""The browser client in Debian's Chromium (headless, driven by Playwright) against the real hub
on 127.0.0.1. Screenshots go to tests/artifacts/."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
import svgelements

from engine.core import state_faces
from events.replay import replay
from tests.browser_support import (
    ARTIFACTS,
    TIMEOUT,
    body,
    browser,
    brush,
    create_document,
    open_page,
    server,
    set_detail,
    set_range,
    shot,
    wait_lambda,
    wait_seq,
)
from tests.hub_support import ACROSS_TOP, SQUARE_LOOP, shapes_png

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures


@pytest.fixture(scope="module")
def image_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("img") / "shapes.png"
    path.write_bytes(shapes_png())
    return path


def test_create_edit_collaborate_scrub_and_export(server, browser, image_file):
    page, errors = open_page(browser, server.url + "/")
    page.set_input_files("#upload", str(image_file))
    page.fill("#new-title", "shapes")
    page.select_option("#max-side", "256")
    page.click("#create")
    page.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    assert "token" not in page.url  # the token never sits in the address bar
    doc_id = page.url.split("#doc=")[1]
    shot(page, "1-created")

    # λ: the preview and then the hub's answer change the edges drawn.
    v0 = int(body(page, "visible"))
    lam1 = set_detail(page, 0.75)
    wait_seq(page, 2)
    wait_lambda(page, lam1)
    v1 = int(body(page, "visible"))
    assert v1 < v0
    shot(page, "2-lambda")

    # Add edges (Split) around the square hidden at the slider's left end (one region), then
    # Remove edges (Merge).
    lam2 = set_detail(page, 0.99)
    wait_seq(page, 3)
    brush(page, SQUARE_LOOP, "a")
    wait_seq(page, 4)
    rep = page.evaluate("window.brushgraph.lastReport")
    assert rep["event"]["type"] == "split.stroke"
    assert rep["diff"]["regions_after"] > rep["diff"]["regions_before"]
    assert rep["diff"]["shown"]
    page.wait_for_selector(".toast:has-text('Add edges:')", timeout=TIMEOUT)
    shot(page, "3-split")
    brush(page, ACROSS_TOP, "r")
    wait_seq(page, 5)
    rep = page.evaluate("window.brushgraph.lastReport")
    assert rep["event"]["type"] == "merge.stroke" and rep["diff"]["hidden"]
    page.wait_for_selector(".toast:has-text('Remove edges:')", timeout=TIMEOUT)
    shot(page, "4-merge")

    # A second person opens the edit share link in another browser context.
    tokens = json.loads(page.evaluate("localStorage.getItem('bg:documents')"))[doc_id]
    page2, errors2 = open_page(
        browser, f"{server.url}/#doc={doc_id}&token={tokens['edit']}&name=bob"
    )
    page2.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    assert body(page2, "seq") == "5" and body(page2, "hash") == body(page, "hash")
    page.wait_for_function("document.body.dataset.peers === '1'", timeout=TIMEOUT)
    pos = page2.evaluate("window.brushgraph.toScreen(100, 80)")
    page2.mouse.move(*pos)  # a cursor the first person sees
    page.wait_for_function(
        "[...window.brushgraph.view.cursors.values()].some(c => c.name === 'bob')",
        timeout=TIMEOUT,
    )
    lam3 = set_detail(page2, 0.3)
    wait_seq(page, 6)  # bob's edit arrives live
    wait_lambda(page, lam3)
    assert body(page, "hash") == body(page2, "hash")
    shot(page, "5-second-person")
    shot(page2, "5-second-person-bob")

    # Scrub the timeline back to seq 2 (λ near 0.75, before the brushes) and back to live.
    set_range(page, "#timeline", 2)
    page.wait_for_function(
        "document.body.dataset.mode === 'history' && document.body.dataset.shownSeq === '2'",
        timeout=TIMEOUT,
    )
    assert float(body(page, "lambda")) == lam1 and int(body(page, "visible")) == v1
    shot(page, "6-history")
    page.click("#live")
    page.wait_for_function(
        "document.body.dataset.mode === 'live' && document.body.dataset.shownSeq === '6'",
        timeout=TIMEOUT,
    )

    # Undo and redo from the keyboard undo bob's λ change and bring it back.
    page.keyboard.press("Control+z")
    wait_seq(page, 7)
    wait_lambda(page, lam2)
    page.keyboard.press("Control+Shift+z")
    wait_seq(page, 8)
    wait_lambda(page, lam3)

    # Shift turns Add edges into freehand: a new edge from frame to frame between the shapes.
    page.keyboard.down("Shift")
    brush(page, [[100, 1], [100, 80], [100, 159]], "a")
    page.keyboard.up("Shift")
    wait_seq(page, 9)
    rep = page.evaluate("window.brushgraph.lastReport")
    assert rep["event"]["payload"]["shift"] is True
    assert (
        rep["diff"]["topology_changed"] and rep["diff"]["n_edges"] > rep["diff"]["added"]["first"]
    )
    r = replay(server.store, doc_id)
    assert int(body(page, "visible")) == int(state_faces(r.base, r.state).visible.sum())
    wait_seq(page2, 9)
    assert int(body(page2, "visible")) == int(body(page, "visible"))
    shot(page, "7-freehand")

    # Stray regions: found, and the view jumps to the first.
    page.click("#find-strays")
    page.wait_for_function("window.brushgraph.strayIndex === 0", timeout=TIMEOUT)

    # The connection drops; bob edits meanwhile; the page reconnects with its last seq and
    # catches up (the hub sends what it missed), then an edit made offline is delivered.
    page.evaluate("window.brushgraph.channel.ws.close()")
    page.wait_for_function("document.body.dataset.status !== 'live'", timeout=TIMEOUT)
    page2.keyboard.press("Control+z")
    wait_seq(page2, 10)
    wait_seq(page, 10)
    page.wait_for_function("document.body.dataset.status === 'live'", timeout=TIMEOUT)
    assert body(page, "hash") == body(page2, "hash")
    page.evaluate(
        """() => { const b = window.brushgraph; b.channel.ws.close();
                   b.sendEvent('threshold.set', {lambda: 0.45}); }"""
    )
    wait_seq(page, 11)  # the intent made while offline was resent after the reconnect
    page.wait_for_function("document.body.dataset.lambda === '0.45'", timeout=TIMEOUT)
    assert server.store.event_count(doc_id) == 11

    # Export the SVG; it parses and has filled paths.
    with page.expect_download(timeout=TIMEOUT) as dl:
        page.click("button.export[data-what='svg']")
    target = ARTIFACTS / "browser-export.svg"
    dl.value.save_as(str(target))
    svg = svgelements.SVG.parse(io.BytesIO(target.read_bytes()))
    assert sum(isinstance(e, svgelements.Path) for e in svg.elements()) >= 2

    # What the browsers show is what the log replays to.
    assert body(page, "hash") == replay(server.store, doc_id).state_hash
    assert errors == [] and errors2 == []
    page2.context.close()
    page.context.close()


def test_view_only_link_watches_but_cannot_edit(server, browser):
    doc = create_document(server)
    page, errors = open_page(
        browser, f"{server.url}/#doc={doc['doc_id']}&token={doc['view_token']}"
    )
    page.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    assert body(page, "access") == "view"
    assert page.is_disabled("#lambda") and page.is_disabled(
        "button.brush[data-brush='split.stroke']"
    )
    brush(page, SQUARE_LOOP, "a")
    page.wait_for_selector(".toast:has-text('view-only')", timeout=TIMEOUT)
    assert server.store.event_count(doc["doc_id"]) == 1
    assert errors == []
    page.context.close()
