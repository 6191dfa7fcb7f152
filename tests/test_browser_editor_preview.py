"""The Detail slider's preview shows what the release will give: while the slider is dragged
the page draws, from its own mirror, exactly the edges the hub then shows at that λ (the
engine's visibility: forced, or strength above λ compared in float32, less the orphans), on
skimage's coffee, unedited and after brush strokes that force edges visible and hidden, and on
the polar bear of tests/freehand_support.py after a Freehand cut (edges of its own)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.browser_support import (
    TIMEOUT,
    body,
    browser,
    brush,
    coffee_png,
    create_document,
    open_document,
    server,
    shot,
    wait_seq,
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

#: Slider positions: the coarse end (few regions, where many edges share the top levels) to
#: the fine end.
POSITIONS = (0.1, 0.3, 0.6, 0.9)

#: The edges the view draws now, as ids.
DRAWN = "Array.from(window.brushgraph.view.shownEdges[1]).flatMap((x, k) => (x ? [k] : []))"


def drag_to(page, position: float) -> None:
    """Move the Detail slider to ``position`` without releasing it (input events only)."""
    page.eval_on_selector(
        "#lambda",
        "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input', {bubbles: 1})); }",
        position,
    )


def release(page) -> None:
    page.eval_on_selector("#lambda", "el => el.dispatchEvent(new Event('change', {bubbles: 1}))")


def preview_and_result(page, position: float) -> tuple[list[int], list[int]]:
    """The edges the page draws while dragged to ``position``, and after the release."""
    seq = int(body(page, "seq"))
    drag_to(page, position)
    previewed = page.evaluate(DRAWN)
    release(page)
    wait_seq(page, seq + 1)
    page.wait_for_function("window.brushgraph.pending.size === 0", timeout=TIMEOUT)
    return previewed, page.evaluate(DRAWN)


@pytest.fixture(scope="module")
def coffee(server, browser):
    doc = create_document(server, image=coffee_png(256), max_side=256)
    page, errors = open_document(browser, server, doc)
    yield page, errors
    page.context.close()


@pytest.mark.parametrize("position", POSITIONS)
def test_preview_of_an_unedited_document_is_the_result(coffee, position):
    page, errors = coffee
    previewed, result = preview_and_result(page, position)
    assert previewed == result, (len(previewed), len(result))
    assert errors == []


def test_preview_after_brush_strokes_is_the_result(coffee):
    page, errors = coffee
    preview_and_result(page, 0.6)  # about 100 regions
    seq = int(body(page, "seq"))
    # edges forced visible across the cup and hidden on the saucer
    brush(page, [[60, 100], [120, 100], [180, 100]], "a")
    brush(page, [[100, 130], [130, 140], [160, 130]], "r")
    wait_seq(page, seq + 2)
    forced = page.evaluate("window.brushgraph.live.forced.filter((m) => m !== 0).length")
    assert forced > 0
    for position in POSITIONS:
        previewed, result = preview_and_result(page, position)
        shot(page, f"editor-preview-{position}")
        assert previewed == result, (position, len(previewed), len(result))
    assert errors == []


def test_preview_after_a_freehand_cut_is_the_result(server, browser):
    doc = create_document(server, image=polar_bear_png(), max_side=W)
    page, errors = open_document(browser, server, doc)
    x = 30.0
    smooth_along(page, x, horizon_y(x))
    freehand(page, [[x, y] for y in np.linspace(horizon_y(x) + 2, H - 1, 43).tolist()])
    assert settle(page, 3)["toast"] == "Add edges: 1 outline added, regions 6 → 7"
    assert page.evaluate("window.brushgraph.live.added.n") > 0
    for position in POSITIONS:
        previewed, result = preview_and_result(page, position)
        assert previewed == result, (position, len(previewed), len(result))
    assert errors == []
    page.context.close()
