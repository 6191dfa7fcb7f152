"""What the editor's views show is what its downloads hold, in the real page against the real
hub: the Result view's SVG is the SVG export's, byte for byte, at each drawing style; the As
plotted view's preview is drawn for the profile the G-code download is for (the plan behind
both is devices.hardcopy's, one per profile, so a preview of one profile beside G-code of
another shows the user a plot the file will not make)."""

from __future__ import annotations

import json
import urllib.request

import pytest

from events.live.exports import DEFAULT_PROFILE
from tests.browser_support import (
    TIMEOUT,
    body,
    browser,
    coffee_png,
    create_document,
    open_document,
    server,
    set_range,
    shot,
)

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures

#: The bytes of the image the Result view draws (a blob: URL of the fetched SVG).
RESULT_BYTES = """async () => {
  const r = await fetch(window.brushgraph.view.result.src);
  return await r.text();
}"""


def download(page, what: str) -> str:
    """Click the Export button for ``what`` and return the downloaded file's text."""
    with page.expect_download(timeout=120_000) as d:
        page.click(f"button.export[data-what='{what}']")
    return open(d.value.path(), encoding="utf-8").read()


def fetch(server, doc: dict, path: str) -> str:
    """GET ``path`` of ``doc``'s API with its edit token."""
    req = urllib.request.Request(
        f"{server.url}/api/documents/{doc['doc_id']}/{path}",
        headers={"Authorization": f"Bearer {doc['edit_token']}"},
    )
    with urllib.request.urlopen(req, timeout=120) as r:
        return r.read().decode()


@pytest.fixture(scope="module")
def coffee(server, browser):
    """A coarse coffee (λ 0.9: few regions, so a plot's plan takes little time), open."""
    doc = create_document(server, image=coffee_png(), max_side=120)
    page, errors = open_document(browser, server, doc)
    set_range(page, "#lambda", 0.05)
    page.wait_for_function("document.body.dataset.seq === '2'", timeout=TIMEOUT)
    yield server, doc, page, errors
    page.context.close()


@pytest.mark.parametrize("preset", ["poster", "photo", "outline"])
def test_result_view_is_the_svg_download(coffee, preset):
    server, doc, page, errors = coffee
    page.select_option("#svg-preset", preset)
    page.wait_for_function(
        "p => document.body.dataset.resultPreset === p && document.body.dataset.resultSeq === '2'",
        arg=preset,
        timeout=60_000,
    )
    shown = page.evaluate(RESULT_BYTES)
    shot(page, f"editor-views-result-{preset}")
    assert shown.startswith("<?xml") or shown.startswith("<svg"), shown[:80]
    assert download(page, "svg") == shown
    assert shown == fetch(server, doc, f"svg?seq=2&preset={preset}")
    assert errors == []


def plotted(page, profile: str | None = None) -> str:
    """Show the As plotted view (at ``profile`` if given); returns the profile it shows."""
    page.click("button.viewmode[data-view='plotted']")
    if profile:
        page.select_option("#plot-profile", profile)
    shown = page.eval_on_selector("#plot-profile", "el => el.value")
    page.wait_for_function(
        "seq => document.body.dataset.plottedSeq === seq", arg=body(page, "seq"), timeout=120_000
    )
    return shown


def test_as_plotted_view_shows_the_profile_the_gcode_download_is_for(coffee):
    server, doc, page, errors = coffee
    profile = plotted(page)
    shot(page, "editor-views-plotted")
    gcode = download(page, "gcode")
    assert gcode == fetch(server, doc, f"gcode?seq=2&profile={profile}")
    assert errors == []


def test_gcode_download_follows_the_profile_chosen_for_the_as_plotted_view(coffee):
    server, doc, page, errors = coffee
    profile = plotted(page, "brush-z")
    gcode = download(page, "gcode")
    page.click("button.viewmode[data-view='outlines']")
    assert gcode == fetch(server, doc, f"gcode?seq=2&profile={profile}")


def test_preview_without_a_profile_is_the_gcode_exports_default_profile(coffee):
    """The hub's one default profile serves both the preview and the G-code download."""
    server, doc, page, errors = coffee
    figures = json.loads(fetch(server, doc, "plot.json?seq=2"))
    assert figures["profile"] == DEFAULT_PROFILE
    gcode = fetch(server, doc, "gcode?seq=2")
    assert gcode == fetch(server, doc, f"gcode?seq=2&profile={DEFAULT_PROFILE}")
