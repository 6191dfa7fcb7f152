"""The web editor's drawing presets and its even Detail slider, in the real page (headless
Chromium) against the real hub on loopback."""

from __future__ import annotations

import re
from urllib.parse import parse_qs, urlsplit

import numpy as np
import pytest

from engine.core import state_faces
from events.live.detail import detail_scale
from events.replay import replay
from tests.browser_support import (
    TIMEOUT,
    body,
    browser,
    create_document,
    disc_pixel,
    open_document,
    open_page,
    server,
    set_range,
    shot,
    wait_lambda,
    wait_seq,
)
from tests.hub_support import astronaut_png, shapes_png

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures


def svg_requests(requests: list[str]) -> list[dict]:
    """The query of every SVG request the page made (Result view and export)."""
    out = []
    for url in requests:
        parts = urlsplit(url)
        if parts.path.endswith("/svg"):
            out.append({k: v[0] for k, v in parse_qs(parts.query).items()})
    return out


def show_result(page, preset: str) -> None:
    """Choose ``preset`` in the selector and wait for the Result view drawn at it."""
    page.select_option("#svg-preset", preset)
    page.wait_for_function(
        "p => document.body.dataset.view === 'result' && document.body.dataset.resultPreset === p",
        arg=preset,
        timeout=TIMEOUT,
    )
    page.wait_for_timeout(100)  # the frame after the image arrived


def test_a_documents_preset_is_the_editors_drawing_and_choosing_another_redraws(
    server, browser, tmp_path
):
    # created from the start page with a preset: the hub keeps it with the document
    image = tmp_path / "shapes.png"
    image.write_bytes(shapes_png())
    page, errors = open_page(browser, server.url + "/")
    page.set_input_files("#upload", str(image))
    page.select_option("#max-side", "256")
    page.select_option("#new-preset", "outline")
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.click("#create")
    page.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    doc_id = page.url.split("#doc=")[1]
    assert server.store.read(doc_id, 0, to_seq=1)[0].payload["preset"] == "outline"
    page.wait_for_function("document.body.dataset.preset === 'outline'", timeout=TIMEOUT)

    # outline: the disc is paper white inside its black edge; poster: its fill colour
    show_result(page, "outline")
    outline = disc_pixel(page)
    shot(page, "preset-outline")
    assert min(outline) > 240, outline
    show_result(page, "poster")
    poster = disc_pixel(page)
    shot(page, "preset-poster")
    assert abs(poster[0] - 200) < 15 and abs(poster[1] - 60) < 15, poster
    assert [q.get("preset") for q in svg_requests(requests)][-2:] == ["outline", "poster"]

    # the export carries the chosen preset, and the file is drawn as it
    for preset, inked in (("poster", False), ("lineart", True)):
        page.select_option("#svg-preset", preset)
        with page.expect_download(timeout=TIMEOUT) as dl:
            page.click("button.export[data-what='svg']")
        path = tmp_path / f"{preset}.svg"
        dl.value.save_as(str(path))
        svg = path.read_text()
        assert svg_requests(requests)[-1]["preset"] == preset
        fills = set(re.findall(r'fill="(#[0-9a-f]{3,6})"', svg))
        assert (fills <= {"#fff"}) == inked, fills
    assert errors == []
    page.context.close()


def test_a_document_without_a_preset_starts_at_poster_and_keeps_a_choice(server, browser):
    doc = create_document(server)
    page, errors = open_document(browser, server, doc)
    assert body(page, "preset") == "poster"
    show_result(page, "detailed")
    page.reload()  # a fresh page starts again at the document's own
    page.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    assert body(page, "preset") == "poster"
    assert errors == []
    page.context.close()


def _regions(server, doc_id: str) -> int:
    r = replay(server.store, doc_id)
    return state_faces(r.base, r.state).n_regions


def test_equal_steps_of_the_detail_slider_change_lambda_by_the_scale(server, browser):
    doc = create_document(server, astronaut_png(200), max_side=200)
    page, errors = open_document(browser, server, doc)
    base = replay(server.store, doc["doc_id"]).base
    table = detail_scale(base)
    assert page.evaluate("Array.from(window.brushgraph.scale.lambdas)") == table["lambda"]
    # a position's λ is shown at that position (where λ differs from its neighbours')
    back = page.evaluate(
        """() => { const s = window.brushgraph.scale, out = [];
                   for (let i = 0; i <= s.steps; i++)
                     out.push(s.index(s.positionOf(s.lambdaAt(i / s.steps))));
                   return out; }"""
    )
    lam = table["lambda"]
    for i, j in enumerate(back):
        assert lam[j] == lam[i], (i, j)

    # dragged to five equal positions: each sends the λ the scale names there, and each step
    # multiplies the regions by a similar factor
    positions = [0.2, 0.4, 0.6, 0.8, 1.0]
    regions = []
    for i, pos in enumerate(positions):
        set_range(page, "#lambda", pos)
        wait_seq(page, 2 + i)
        lam = table["lambda"][round(pos * table["steps"])]
        wait_lambda(page, lam)
        assert server.store.read(doc["doc_id"])[-1].payload["lambda"] == lam
        regions.append(_regions(server, doc["doc_id"]))
    factors = np.diff(np.log(regions))
    assert np.all(factors > 0) and factors.max() <= 2.5 * factors.min(), regions
    shot(page, "detail-slider")

    # the λ a slider shows for a state set elsewhere is where that λ lies on the scale
    page.evaluate("window.brushgraph.sendEvent('threshold.set', {lambda: 0.3})")
    wait_seq(page, 2 + len(positions))
    pos = float(page.eval_on_selector("#lambda", "el => el.value"))
    i = round(pos * table["steps"])
    assert table["lambda"][i - 1] >= 0.3 >= table["lambda"][i + 1]
    assert f"About {table['regions'][i]} regions" in page.inner_text("#lambda-hint")

    # ten arrow-key presses: ten steps of the scale, one intent
    page.focus("#lambda")
    for _ in range(10):
        page.keyboard.press("ArrowLeft")
    wait_seq(page, 3 + len(positions))
    wait_lambda(page, table["lambda"][i - 10])
    assert errors == []
    page.context.close()
