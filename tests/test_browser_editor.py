"""The editor's defects of issue 28, each driven in the real page (headless Chromium) against the
real hub on loopback; each test is named after the defect it covers."""

from __future__ import annotations

import io
import json
import re
import uuid

import numpy as np
import pytest
from PIL import Image

from engine.core import render_svg
from events.replay import replay
from tests.browser_support import (
    TIMEOUT,
    body,
    browser,
    brush,
    create_document,
    disc_pixel,
    open_document,
    open_page,
    server,
    shot,
    wait_seq,
)
from tests.hub_support import shapes_png

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures


def add_lambda_events(page, values) -> int:
    """Commit one threshold.set per value from the page; returns the head seq."""
    for lam in values:
        seq = int(body(page, "seq"))
        page.evaluate(f"window.brushgraph.sendEvent('threshold.set', {{lambda: {lam}}})")
        wait_seq(page, seq + 1)
    return int(body(page, "seq"))


def scrub(page, seq: int) -> None:
    """Move the History slider to ``seq`` (an input event, as while dragging)."""
    page.eval_on_selector(
        "#timeline",
        "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input', {bubbles: 1})); }",
        seq,
    )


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


#: The share of the drawn edges' interior turning corners that their drawn stroke (0.2 px wide)
#: passes through (1 for crack-grid stairs, near 0 for curves fitted through the midpoints), and
#: of their crack midpoints within half a pixel of it (near 1 when the edges are drawn at all).
CORNERS_ON_STROKE = """() => {
  const v = window.brushgraph.view, b = v.base, vis = window.brushgraph.shown.visible;
  const ctx = v.ctx;
  ctx.save(); ctx.setTransform(1, 0, 0, 1, 0, 0); ctx.lineWidth = 0.2;
  let on = 0, n = 0, near = 0, mids = 0;
  for (let k = 0; k < b.nEdges; k++) {
    if (!vis[k]) continue;
    for (let i = b.offsets[k] + 1; i < b.offsets[k + 1] - 1; i++) {
      const [x0, y0, x, y, x1, y1] = b.points.slice(2 * i - 2, 2 * i + 4);
      // Every crack midpoint is within half a pixel of the drawn curve...
      ctx.lineWidth = 1.0;
      mids += 1;
      if (ctx.isPointInStroke(v.path, (x + x1) / 2, (y + y1) / 2)) near += 1;
      ctx.lineWidth = 0.2;
      if ((x - x0) * (y1 - y) === (y - y0) * (x1 - x)) continue;  // not a turn
      // ... and no turning corner of the crack grid is on it.
      n += 1;
      if (ctx.isPointInStroke(v.path, x, y)) on += 1;
    }
  }
  ctx.restore();
  return [on, n, near, mids];
}"""


def test_4_three_views_result_is_the_export_and_edges_are_fitted_curves(server, browser):
    doc = create_document(server)
    page, errors = open_document(browser, server, doc)
    on, n, near, mids = page.evaluate(CORNERS_ON_STROKE)
    assert n > 50 and on / n < 0.05, (on, n)  # no crack-grid stairs, at any zoom
    assert near / mids > 0.9, (near, mids)  # the edges are drawn where they are
    page.evaluate("window.brushgraph.view.zoomAt(...window.brushgraph.toScreen(92, 55), 8)")
    shot(page, "4-outlines-zoomed")
    page.keyboard.press("f")

    # Outlines: the faded photo; Result: the SVG export's fill colour of the disc.
    faded = disc_pixel(page)
    assert faded[1] > 150  # the photo at 35 % over white
    page.click("button.viewmode[data-view='result']")
    page.wait_for_function("document.body.dataset.resultSeq === '1'", timeout=TIMEOUT)
    page.wait_for_timeout(100)
    r = replay(server.store, doc["doc_id"])
    svg = render_svg(r.base, r.state)
    fills = {m.group(1) for m in re.finditer(r'fill="(#[0-9a-f]{6})"', svg)}
    shown = "#{:02x}{:02x}{:02x}".format(*disc_pixel(page))
    assert shown in fills  # exactly a colour of the export, not a blend with the photo
    assert abs(int(shown[1:3], 16) - 200) < 15 and abs(int(shown[3:5], 16) - 60) < 15
    shot(page, "4-result")

    # The result view follows the shown seq: an edit, then the history.
    add_lambda_events(page, [0.99])
    page.wait_for_function("document.body.dataset.resultSeq === '2'", timeout=TIMEOUT)
    scrub(page, 1)
    page.wait_for_function("document.body.dataset.resultSeq === '1'", timeout=TIMEOUT)
    assert errors == []
    page.context.close()


def test_7_your_documents_list_on_the_start_page(server, browser):
    doc = create_document(server, title="harbour")
    page, errors = open_document(browser, server, doc)
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    add_lambda_events(page, [0.3])
    page.wait_for_function(
        f"(JSON.parse(localStorage.getItem('bg:documents'))['{doc['doc_id']}'] || {{}}).thumb",
        timeout=TIMEOUT,
    )
    # A new tab of this browser on the start page lists it, with thumbnail and last edit.
    page2 = page.context.new_page()
    page2.on("request", lambda r: requests.append(r.url))
    page2.goto(server.url + "/")
    item = page2.locator(f"#doc-list .doc[data-doc='{doc['doc_id']}']")
    item.wait_for(timeout=TIMEOUT)
    assert "harbour" in item.inner_text() and "edited just now" in item.inner_text()
    assert item.locator("img").get_attribute("src").startswith("data:image/jpeg")
    shot(page2, "7-your-documents")
    item.locator("a").click()
    page2.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    assert body(page2, "access") == "edit" and body(page2, "seq") == "2"
    assert page2.title().startswith("harbour")
    # The keys never travel in a URL.
    assert requests and not any(doc["edit_token"] in u for u in requests)
    assert errors == []
    page.context.close()


def test_9_others_edits_are_attributed_and_names_can_be_set(server, browser, tmp_path):
    image = tmp_path / "shapes.png"
    image.write_bytes(shapes_png())
    page, errors = open_page(browser, server.url + "/#name=ann")
    page.set_input_files("#upload", str(image))
    page.select_option("#max-side", "256")
    page.click("#create")
    page.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    doc_id = page.url.split("#doc=")[1]
    edit = json.loads(page.evaluate("localStorage.getItem('bg:documents')"))[doc_id]["edit"]
    page2, errors2 = open_page(browser, f"{server.url}/#doc={doc_id}&token={edit}&name=bob")
    page2.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)

    # Bob's edit reaches Ann as a toast naming him and what changed.
    add_lambda_events(page2, [0.99])
    page.wait_for_selector(".toast.peer:has-text('bob · Detail (λ)')", timeout=TIMEOUT)
    shot(page, "9-peer-toast")

    # Ann renames herself; Bob sees the new name, and her next edit is stored under it.
    page.fill("#my-name", "Ann Lee")
    page.press("#my-name", "Enter")
    page2.wait_for_selector("#peers .peer:has-text('Ann Lee')", timeout=TIMEOUT)
    page.wait_for_function("document.body.dataset.status === 'live'", timeout=TIMEOUT)
    add_lambda_events(page, [0.3])
    page2.wait_for_selector(".toast.peer:has-text('Ann Lee')", timeout=TIMEOUT)
    events = list(server.store.read(doc_id))
    assert events[-1].author == "Ann Lee"

    # The history names the document's creator.
    scrub(page2, 1)
    page2.wait_for_selector("#timeline-out:has-text('Document created by ann')", timeout=TIMEOUT)
    assert errors == [] and errors2 == []
    page2.context.close()
    page.context.close()


def test_11_slow_export_shows_progress_until_done(server, browser):
    doc = create_document(server)
    page, errors = open_document(browser, server, doc)
    with page.expect_download(timeout=60_000):
        page.click("button.export[data-what='gcode']")
        page.wait_for_selector("button.export[data-what='gcode'][aria-busy='true']")
    page.wait_for_selector(".toast:has-text('Exported')", timeout=TIMEOUT)
    kinds = [(f["kind"], f["text"]) for f in page.evaluate("window.brushgraph.feedback")]
    started = [i for i, (k, t) in enumerate(kinds) if k == "progress" and "G-code" in t]
    finished = [i for i, (k, t) in enumerate(kinds) if t.startswith("Exported")]
    assert started and finished and started[0] < finished[0]
    assert page.get_attribute("button.export[data-what='gcode']", "aria-busy") is None
    assert errors == []
    page.context.close()


def test_12_stray_regions_keep_context_disclose_the_cap_and_follow_history(server, browser):
    doc = create_document(server)
    page, errors = open_document(browser, server, doc)
    add_lambda_events(page, [0.02])
    page.click("#find-strays")
    page.wait_for_function("window.brushgraph.strayIndex === 0", timeout=TIMEOUT)
    n = page.evaluate("window.brushgraph.strays.length")
    zoom = page.evaluate(
        """() => { const v = window.brushgraph.view, r = v.canvas.getBoundingClientRect();
                   const fit = Math.min(r.width / v.base.width, r.height / v.base.height);
                   return v.zoom / (fit * 0.95); }"""
    )
    assert n > 0 and zoom <= 4.001  # a tiny region is shown with its surroundings
    if n >= 50:
        assert "the 50 smallest" in page.inner_text("#strays-out")
    shot(page, "12-stray")
    # History mode: the live list is gone and the search is for the live drawing only.
    scrub(page, 1)
    page.wait_for_function("document.body.dataset.mode === 'history'", timeout=TIMEOUT)
    assert page.is_disabled("#find-strays") and page.is_disabled("#next-stray")
    assert page.evaluate("window.brushgraph.strays.length") == 0
    assert errors == []
    page.context.close()


def test_13_finish(server, browser, tmp_path):
    image = tmp_path / "shapes.png"
    image.write_bytes(shapes_png())
    page, errors = open_page(browser, server.url + "/", intro=True)
    page.set_input_files("#upload", str(image))
    page.fill("#new-title", "shapes")
    page.select_option("#max-side", "256")
    page.click("#create")
    # The progress message is not styled as an error.
    status = page.locator("#start-status")
    assert "Preparing" in status.inner_text() and page.inner_text("#start-error") == ""
    assert status.evaluate("e => getComputedStyle(e).color") != page.locator(
        "#start-error"
    ).evaluate("e => getComputedStyle(e).color")
    page.wait_for_selector("body[data-ready='1'][data-scale='1']", timeout=TIMEOUT)
    assert page.title() == "shapes · brushgraph"
    # A first-visit hint explains the idea, once.
    page.wait_for_selector("#intro:has-text('region by region')")
    shot(page, "13-first-visit")
    page.click("#intro-ok")
    assert page.is_hidden("#intro")

    # The brush buttons share one row; the λ readout stays on one line.
    tops = {round(b.bounding_box()["y"]) for b in page.locator("button.brush").all()}
    assert len(tops) == 1
    page.eval_on_selector(
        "#lambda", "el => { el.value = '0.345'; el.dispatchEvent(new Event('input')); }"
    )
    out = page.locator("#lambda-out")
    assert "preview" in out.inner_text()
    line = out.evaluate("e => parseFloat(getComputedStyle(e).lineHeight)")
    assert out.bounding_box()["height"] < 1.5 * line
    # The photo is sampled smoothly at the fit zoom.
    assert page.evaluate("window.brushgraph.view.photoSmoothed")

    # Undo is off in history mode.
    add_lambda_events(page, [0.4, 0.6])
    assert page.is_enabled("#undo")
    scrub(page, 2)
    page.wait_for_function("document.body.dataset.mode === 'history'", timeout=TIMEOUT)
    assert page.is_disabled("#undo") and page.is_disabled("#redo")
    page.click("#live")

    # A peer's cursor at the drawing's top-right corner keeps its whole name tag in view.
    doc_id = page.url.split("#doc=")[1]
    edit = json.loads(page.evaluate("localStorage.getItem('bg:documents')"))[doc_id]["edit"]
    page2, errors2 = open_page(browser, f"{server.url}/#doc={doc_id}&token={edit}&name=bartholomew")
    page2.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    page.evaluate("window.brushgraph.view.zoomAt(innerWidth - 100, 100, 3)")
    corner = page2.evaluate("window.brushgraph.toScreen(199, 1)")
    page2.mouse.move(*corner)
    page.wait_for_function("(window.brushgraph.view.tagBoxes || []).length === 1", timeout=TIMEOUT)
    # The cursor 10 px from the canvas's top-right corner: a tag drawn up-right would be cut.
    page.evaluate(
        """() => { const v = window.brushgraph.view, r = v.canvas.getBoundingClientRect();
                   v.panX = r.width - 10 - 199 * v.zoom; v.panY = 10 - v.zoom; v.draw(); }"""
    )
    x, y, w, h = page.evaluate("window.brushgraph.view.tagBoxes[0]")
    canvas = page.locator("#view").bounding_box()
    assert 0 <= x and x + w <= canvas["width"] and 0 <= y and y + h <= canvas["height"]
    shot(page, "13-peer-cursor")
    page.reload()
    page.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    assert page.is_hidden("#intro")
    assert errors == [] and errors2 == []
    page2.context.close()
    page.context.close()


def test_4_as_plotted_view_shows_the_preview_and_its_figures(server, browser):
    # A small, coarse drawing: the plan behind the preview takes seconds on a busy machine.
    doc = create_document(server, max_side=120)
    page, errors = open_document(browser, server, doc)
    add_lambda_events(page, [0.95])
    page.click("button.viewmode[data-view='plotted']")
    page.wait_for_function("document.body.dataset.plottedSeq === '2'", timeout=120_000)
    note = page.inner_text("#view-note")
    assert "to plot" in note and "m drawn" in note
    size = page.evaluate("(i => [i.naturalWidth, i.naturalHeight])(window.brushgraph.view.plotted)")
    assert size[0] > 100 and size[1] > 100
    shot(page, "4-as-plotted")
    brush_points = page.evaluate("window.brushgraph.toScreen(60, 48)")
    page.mouse.click(*brush_points)  # editing needs a view in image coordinates
    page.wait_for_selector(".toast:has-text('Switch to Outlines or Result')", timeout=TIMEOUT)
    assert errors == []
    page.context.close()


def band_png() -> bytes:
    """200×160: a dark top half in eight 25-px stripes of two faint shades over a light bottom
    half. The boundary at y = 80 is one outline to the eye, eight edges in the graph (the
    stripes' boundaries meet it in T-junctions)."""
    img = np.full((160, 200, 3), 170, np.uint8)
    for i, x in enumerate(range(0, 200, 25)):
        img[:80, x : x + 25] = 70 + (i % 2) * 30
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, "PNG")
    return buf.getvalue()


def last_toast(page, seq: int) -> str:
    wait_seq(page, seq)
    page.wait_for_function("window.brushgraph.pending.size === 0", timeout=TIMEOUT)
    return page.evaluate("window.brushgraph.feedback.at(-1).text")


def test_10_add_edges_says_what_it_did_in_outlines_and_regions(server, browser):
    doc = create_document(server, image=band_png())
    page, errors = open_document(browser, server, doc)
    head = add_lambda_events(page, [0.99])  # only the frame left: one region
    line = [[x, 80] for x in range(2, 199, 8)]
    brush(page, line, "a")
    said = last_toast(page, head + 1)
    shot(page, "10-add-edges")
    assert said == "Add edges: 1 outline added, regions 1 → 2", said
    assert page.evaluate("window.brushgraph.lastReport.diff.shown.length") == 8
    brush(page, line, "r")
    said = last_toast(page, head + 2)
    assert said == "Remove edges: 1 outline removed, regions 2 → 1", said
    # Part of the boundary only, ending in the open: nothing added, said without engine jargon.
    brush(page, [[30, 80], [50, 80], [70, 80]], "a")
    said = last_toast(page, head + 3)
    assert said.startswith("Add edges changed nothing: "), said
    for jargon in ("candidate", "dangle", "paint", "cut ", "score", "hidden edge"):
        assert jargon not in said.lower(), said
    assert errors == []
    page.context.close()


def test_8_history_shows_only_what_changed_the_drawing(server, browser):
    doc = create_document(server)
    page, errors = open_document(browser, server, doc)
    add_lambda_events(page, [0.3])  # seq 2
    # A stroke that changes nothing: stored (audit sees it), but no History step of its own.
    brush(page, [[95, 75], [100, 77], [105, 80]], "r")
    wait_seq(page, 3)
    page.wait_for_selector(".toast:has-text('Remove edges changed nothing')", timeout=TIMEOUT)
    # A redo with nothing to redo is not sent at all.
    page.keyboard.press("Control+y")
    page.wait_for_selector(".toast:has-text('Nothing to redo')", timeout=TIMEOUT)
    # Five arrow-key presses on the Detail slider are one intent, sent when the keys rest:
    # the λ five steps of its scale to the right of λ 0.3's position.
    want = page.evaluate(
        """() => { const s = window.brushgraph.scale;
                   const i = Math.round(Number(document.getElementById('lambda').value) * s.steps);
                   return s.lambdas[i + 5]; }"""
    )
    page.focus("#lambda")
    for _ in range(5):
        page.keyboard.press("ArrowRight")
    wait_seq(page, 4)
    page.wait_for_timeout(1200)  # long enough for any further λ intent to arrive
    page.locator("#view").focus()
    events = list(server.store.read(doc["doc_id"]))
    assert [e.type for e in events] == [
        "document.created",
        "threshold.set",
        "merge.stroke",
        "threshold.set",
    ]
    assert events[-1].payload["lambda"] == want < 0.3

    def entries(p) -> list:
        return p.evaluate(
            "[Number(document.getElementById('timeline').max), window.brushgraph.timeline.entries]"
        )

    # The slider steps through created, λ 0.3, λ 0.325: the quiet stroke is folded into λ 0.3.
    assert entries(page) == [3, [1, 2, 4]]
    scrub(page, 2)
    page.wait_for_selector("#timeline-out:has-text('2/4')", timeout=TIMEOUT)
    assert "+1 that changed nothing" in page.inner_text("#timeline-out")
    shot(page, "8-history-folded")
    # A page opened later gets the same entries from the hub's account of the log.
    page2, errors2 = open_document(browser, server, doc, name="bob")
    page2.wait_for_function("window.brushgraph.timeline.length === 3", timeout=TIMEOUT)
    assert entries(page2) == [3, [1, 2, 4]]
    assert errors == [] and errors2 == []
    page2.context.close()
    page.context.close()


#: The edges the page draws (EdgeBands: bands whole, and single edges) against those flagged,
#: for a λ preview (Mirror.previewVisible) at several λ and for the State itself: [the edges
#: only one of them has, how many are flagged].
BANDS_MATCH = """async (lams) => {
  const b = window.brushgraph, m = b.live, bands = b.view.bands;
  const compare = (flags) => {
    const { whole, some } = bands.split(flags, m);
    const drawn = new Set(some);
    for (const i of whole) for (const k of bands.bands[i].ids) drawn.add(k);
    let differ = 0, n = 0;
    for (let k = 0; k < flags.length; k++) {
      n += flags[k];
      differ += (flags[k] === 1) !== drawn.has(k);
    }
    // a band with a smoothed edge is never drawn whole (its curve is the override)
    for (const i of whole) for (const k of bands.bands[i].ids) differ += m.geometry.has(k);
    return [differ + [...drawn].filter((k) => k >= flags.length).length, n];
  };
  return [...lams.map((lam) => compare(m.previewVisible(lam))), compare(m.visible)];
}"""


def test_edges_drawn_from_bands_are_exactly_the_visible_ones(server, browser):
    doc = create_document(server)
    page, errors = open_document(browser, server, doc)
    # marks of every kind: forced visible (Add edges), forced hidden (Remove), smoothing
    add_lambda_events(page, [0.99])
    brush(page, [[20, 105], [40, 105], [60, 105], [60, 135], [20, 135], [20, 105]], "a")
    wait_seq(page, 3)
    add_lambda_events(page, [0.2])
    brush(page, [[40, 100], [40, 110]], "r")
    wait_seq(page, 5)
    arc = [[76.5, 27.8], [85, 34.9], [90.6, 44.6], [92.5, 55.5], [90.6, 66.4], [85, 76.1]]
    brush(page, arc, "o")  # along the red disc's right side
    wait_seq(page, 6)
    assert page.evaluate("window.brushgraph.live.geometry.size") > 0
    got = page.evaluate(BANDS_MATCH, [0.0, 0.05, 0.2, 0.35, 0.5, 0.8, 1.0])
    assert all(n > 0 for _, n in got) and got[0][1] > got[-2][1], got
    assert all(differ == 0 for differ, _ in got), got
    assert errors == []
    page.context.close()
