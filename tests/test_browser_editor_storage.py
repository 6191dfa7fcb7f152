"""A browser that cannot keep the documents list (localStorage full, or refusing the write)
still opens the document it just created: the upload through the start page is not reported
as failed when the hub made the document, and its edit link can be copied from the editor."""

from __future__ import annotations

import pytest

from tests.browser_support import TIMEOUT, browser, coffee_png, server

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures

#: Every write of the documents list fails as a full storage's does.
FULL = """(() => {
  const set = Storage.prototype.setItem;
  Storage.prototype.setItem = function (key, value) {
    if (key === "bg:documents") throw new DOMException("quota", "QuotaExceededError");
    return set.call(this, key, value);
  };
  localStorage.setItem("bg:intro-seen", "1");
})()"""


def test_a_created_document_opens_when_the_list_cannot_be_kept(server, browser, tmp_path):
    photo = tmp_path / "coffee.png"
    photo.write_bytes(coffee_png(160))
    ctx = browser.new_context(viewport={"width": 1280, "height": 820})
    ctx.add_init_script(FULL)
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(server.url)
    docs_before = len(server.store.list_documents())
    page.set_input_files("#upload", str(photo))
    page.select_option("#max-side", "256")
    page.click("#create")
    page.wait_for_function(
        "document.body.dataset.ready === '1' || document.getElementById('start-error').textContent",
        timeout=120_000,
    )
    assert page.text_content("#start-error") == ""
    assert len(server.store.list_documents()) == docs_before + 1
    doc_id = page.evaluate("window.brushgraph.docId")
    page.click("#share-edit")
    link = page.input_value("#share-out")
    assert link.startswith(f"{server.url}/#doc={doc_id}&token="), link
    page.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
    assert errors == []
    ctx.close()
