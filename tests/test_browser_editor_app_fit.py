"""At the fit zoom no part of the picture is under the stage's toolbar (the view buttons, the
drawing style and the note), in the real page against the real hub: a portrait picture (the
shapes, 160x200) and a square one (skimage's camera), each whole on the stage and below the
toolbar's bottom edge, on load and after F (fit) again."""

from __future__ import annotations

import io

import pytest
from PIL import Image
from skimage import data

from tests.browser_support import browser, create_document, open_document, server, shot
from tests.hub_support import shapes_png

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures

#: Where the picture and the toolbar are on screen (CSS px), at the page's current zoom.
LAYOUT = """() => { const v = window.brushgraph.view; const b = window.brushgraph.base;
  const c = v.canvas.getBoundingClientRect();
  const t = document.getElementById('views').getBoundingClientRect();
  const [x0, y0] = window.brushgraph.toScreen(0, 0);
  const [x1, y1] = window.brushgraph.toScreen(b.width, b.height);
  return {picture: [x0, y0, x1, y1], stage: [c.left, c.top, c.right, c.bottom],
          toolbar: [t.left, t.top, t.right, t.bottom]}; }"""


def camera_png(side: int = 128) -> bytes:
    """skimage's camera (square, grey), ``side`` px a side, as PNG."""
    img = Image.fromarray(data.camera()).resize((side, side))
    buf = io.BytesIO()
    img.save(buf, "PNG")
    return buf.getvalue()


def assert_clear_of_toolbar(layout: dict) -> None:
    px0, py0, px1, py1 = layout["picture"]
    sx0, sy0, sx1, sy1 = layout["stage"]
    tx0, ty0, tx1, ty1 = layout["toolbar"]
    assert ty1 > ty0 > sy0 - 1, layout  # the toolbar is there, over the stage
    assert py0 >= ty1, f"the picture's top {py0:.1f} is under the toolbar (bottom {ty1:.1f})"
    assert sx0 <= px0 < px1 <= sx1 and py1 <= sy1, layout  # and the picture is whole


@pytest.mark.parametrize(("name", "image"), [("portrait", shapes_png), ("square", camera_png)])
def test_the_fitted_picture_is_clear_of_the_toolbar(server, browser, name, image):
    doc = create_document(server, image=image())
    page, errors = open_document(browser, server, doc)
    assert_clear_of_toolbar(page.evaluate(LAYOUT))
    page.mouse.move(800, 400)
    page.mouse.wheel(0, -400)  # zoom in, then fit again
    page.keyboard.press("f")
    layout = page.evaluate(LAYOUT)
    shot(page, f"editor-fit-{name}")
    assert_clear_of_toolbar(layout)
    assert errors == []
    page.context.close()
