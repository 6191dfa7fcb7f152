"""The photo drawing the web editor shows and downloads follows its Detail slider, in the real
page (headless Chromium) against the real hub on loopback: at each position it is the engine's
drawing for that position (events/live/exports.py, ``vectorize --detail`` there)."""

from __future__ import annotations

import re

import pytest

from engine.core import apply_event, initial_state, render_svg
from engine.presets import PRESETS, detail_keep, svg_options
from events.live import exports
from events.live.detail import detail_scale, slider_position
from events.replay import replay
from tests.browser_support import (
    TIMEOUT,
    browser,
    create_document,
    open_document,
    server,
    set_range,
    shot,
    wait_lambda,
    wait_seq,
)
from tests.hub_support import astronaut_png

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures


def fills(svg: str) -> int:
    """Filled paths (regions and texture blobs), as bench_vector counts them."""
    return len(re.findall(r'<path[^>]* fill="(?:#|url)', svg))


def download_svg(page, path) -> str:
    with page.expect_download(timeout=TIMEOUT) as dl:
        page.click("button.export[data-what='svg']")
    dl.value.save_as(str(path))
    return path.read_text()


def result_svg(page, seq: int) -> str:
    """The SVG the Result view shows for ``seq`` (its image's own bytes)."""
    page.wait_for_function(
        "s => document.body.dataset.resultSeq === String(s)", arg=seq, timeout=TIMEOUT
    )
    return page.evaluate("async () => (await fetch(window.brushgraph.view.result.src)).text()")


def move_to(page, position: float, seq: int, lam: float) -> None:
    set_range(page, "#lambda", position)
    wait_seq(page, seq)
    wait_lambda(page, lam)


def test_the_photo_result_and_download_follow_the_detail_slider(server, browser, tmp_path):
    doc = create_document(server, astronaut_png(200), max_side=200, preset="photo")
    page, errors = open_document(browser, server, doc)
    page.wait_for_function("document.body.dataset.preset === 'photo'", timeout=TIMEOUT)
    page.click("button.viewmode[data-view='result']")
    base = replay(server.store, doc["doc_id"]).base
    table = detail_scale(base)
    n = base.n_leaves
    at_zero, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": 0.0})
    photo = render_svg(base, at_zero, **svg_options(PRESETS["photo"]))  # the preset alone

    start = download_svg(page, tmp_path / "start.svg")
    assert start == result_svg(page, 1)

    # the fine end: every leaf region, many more paths than the photo preset's own drawing
    move_to(page, 1.0, 2, 0.0)
    fine = download_svg(page, tmp_path / "fine.svg")
    state = replay(server.store, doc["doc_id"]).state
    assert fine == exports.svg(base, state, "photo") == result_svg(page, 2)
    assert fills(fine) == n > 3 * fills(photo) and fills(fine) > fills(start)
    assert f"about {n} paths" in page.inner_text("#lambda-hint")
    shot(page, "detail-export-fine")

    # near the fine end: vectorize --detail at the position the slider shows
    move_to(page, 0.9, 3, table["lambda"][180])
    shown = float(page.eval_on_selector("#lambda", "el => el.value"))
    state = replay(server.store, doc["doc_id"]).state
    d = slider_position(base, state.content.lam)
    assert d == shown
    near = download_svg(page, tmp_path / "near.svg")
    keep = detail_keep(n, d)
    assert near == render_svg(base, at_zero, **{**svg_options(PRESETS["photo"]), "keep": keep})
    assert near == result_svg(page, 3)
    assert fills(photo) < fills(near) <= table["paths"][round(d * 200)] < fills(fine)
    assert f"about {table['paths'][round(d * 200)]} paths" in page.inner_text("#lambda-hint")
    assert errors == []
    page.context.close()
