"""Fixtures and helpers for the browser tests: Debian's Chromium (headless, driven by Playwright)
against a real hub on 127.0.0.1. Screenshots go to tests/artifacts/."""

from __future__ import annotations

import io
import json
import os
import urllib.request
from pathlib import Path

import pytest
from PIL import Image
from playwright.sync_api import Page, sync_playwright
from skimage import data

from bench.chromium import ARGS, CHROMIUM
from tests.hub_support import ServerThread, shapes_png

ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
TIMEOUT = 20_000


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A hub serving clients/web, or the client in ``$BRUSHGRAPH_WEB_DIR`` (to check that a
    test fails on an older client: ``git archive REV clients/web | tar -x -C DIR``)."""
    web = os.environ.get("BRUSHGRAPH_WEB_DIR")
    kwargs = {"static_dir": web} if web else {}
    with ServerThread(tmp_path_factory.mktemp("browser") / "hub.db", **kwargs) as s:
        yield s


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        yield b
        b.close()


def shot(page: Page, name: str) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"browser-{name}.png"))


def body(page: Page, key: str) -> str:
    return page.evaluate(f"document.body.dataset.{key}")


def disc_pixel(page: Page) -> tuple[int, int, int]:
    """The canvas colour at the centre of the shapes picture's red disc (60.5, 55.5)."""
    x, y = page.evaluate("window.brushgraph.toScreen(60.5, 55.5)")
    png = page.screenshot(clip={"x": x - 1, "y": y - 1, "width": 3, "height": 3})
    return Image.open(io.BytesIO(png)).convert("RGB").getpixel((1, 1))


def wait_seq(page: Page, seq: int) -> None:
    page.wait_for_function(f"Number(document.body.dataset.seq) >= {seq}", timeout=TIMEOUT)


def set_range(page: Page, selector: str, value: float) -> None:
    """Move a slider as a user does: input events while dragging, change on release."""
    page.eval_on_selector(
        selector,
        """(el, v) => { el.value = String(v);
            el.dispatchEvent(new Event('input', {bubbles: true}));
            el.dispatchEvent(new Event('change', {bubbles: true})); }""",
        value,
    )


def set_detail(page: Page, lam: float) -> float:
    """Move the Detail slider as a user does (:func:`set_range`) to the position whose λ is
    nearest ``lam`` on the document's scale (clients/web/detail.js); returns the λ that
    position sends."""
    page.wait_for_function("document.body.dataset.scale === '1'", timeout=TIMEOUT)
    pos = page.evaluate(
        "lam => { const s = window.brushgraph.scale; "
        "return s.index(s.positionOf(lam)) / s.steps; }",
        lam,
    )
    set_range(page, "#lambda", pos)
    return page.evaluate("pos => window.brushgraph.scale.lambdaAt(pos)", pos)


def wait_lambda(page: Page, lam: float) -> None:
    """Wait until the page shows the State at λ ``lam``."""
    page.wait_for_function(
        "lam => Number(document.body.dataset.lambda) === lam", arg=lam, timeout=TIMEOUT
    )


def brush(page: Page, points: list[list[float]], key: str, shift: bool = False) -> None:
    """Select a brush by its shortcut and drag it through image-pixel ``points``; ``shift``:
    with Shift held (Add edges draws a Freehand line)."""
    page.keyboard.press(key)
    screen = [page.evaluate("([x, y]) => window.brushgraph.toScreen(x, y)", p) for p in points]
    if shift:
        page.keyboard.down("Shift")
    page.mouse.move(*screen[0])
    page.mouse.down()
    for (x0, y0), (x1, y1) in zip(screen, screen[1:], strict=False):
        for t in (0.25, 0.5, 0.75, 1.0):
            page.mouse.move(x0 + (x1 - x0) * t, y0 + (y1 - y0) * t)
    page.mouse.up()
    if shift:
        page.keyboard.up("Shift")


def open_page(
    browser, url: str, width: int = 1280, height: int = 820, intro: bool = False
) -> tuple[Page, list[str]]:
    """A page in a fresh browser context; ``intro``: show the first-visit hint (else it is
    marked seen, so that it covers nothing a test clicks)."""
    ctx = browser.new_context(viewport={"width": width, "height": height}, accept_downloads=True)
    if not intro:
        ctx.add_init_script("localStorage.setItem('bg:intro-seen', '1')")
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    return page, errors


def create_document(
    server, image: bytes | None = None, max_side: int = 200, title: str = "", preset: str = ""
):
    """A new document made over HTTP (urllib: Playwright's sync API owns this thread's loop);
    ``preset``: the drawing it defaults to."""
    q = f"max_side={max_side}" + (f"&title={title}" if title else "")
    q += f"&preset={preset}" if preset else ""
    req = urllib.request.Request(
        f"{server.url}/api/documents?{q}", data=image or shapes_png(), method="POST"
    )
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read())


def open_document(browser, server, doc: dict, token: str = "edit_token", name: str = "ann"):
    """A page on ``doc``'s share link, waited until the editor is ready."""
    page, errors = open_page(
        browser, f"{server.url}/#doc={doc['doc_id']}&token={doc[token]}&name={name}"
    )
    page.wait_for_selector("body[data-ready='1'][data-scale='1']", timeout=TIMEOUT)
    return page, errors


#: The page's mirror of the State: what it draws (visible edges, curves, Freehand's edges) and
#: what its λ preview starts from (λ, the brushes' forced marks).
MIRROR = """() => { const m = window.brushgraph.live;
  return {hash: m.stateHash, visible: Array.from(m.visible).join(''),
          geometry: JSON.stringify([...m.geometry.entries()].sort((a, b) => a[0] - b[0])),
          added: m.added ? m.added.n : 0, regions: m.regions, lambda: m.lambda,
          forced: Array.from(m.forced).join(',')}; }"""


def coffee_png(side: int = 120) -> bytes:
    """skimage's coffee, scaled so its longer side is ``side`` px, as PNG."""
    img = Image.fromarray(data.coffee())
    img.thumbnail((side, side))
    buf = io.BytesIO()
    img.save(buf, "PNG")
    return buf.getvalue()
