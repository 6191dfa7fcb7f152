"""A file the hub cannot read, chosen on the start page: the error names the file the user
picked (not the hub's word "image"), and the page stays ready for another try."""

from __future__ import annotations

import pytest

from tests.browser_support import TIMEOUT, browser, coffee_png, open_page, server

pytestmark = pytest.mark.browser
__all__ = ["browser", "server"]  # fixtures


@pytest.mark.parametrize(
    "name, content, said",
    [
        ("notes.png", b"not an image\n", "not an image file (unrecognised format)"),
        ("cut.png", coffee_png(160)[:600], "not a readable image"),
    ],
)
def test_an_unreadable_upload_is_named_by_its_file(server, browser, tmp_path, name, content, said):
    bad = tmp_path / name
    bad.write_bytes(content)
    docs_before = len(server.store.list_documents())
    page, errors = open_page(browser, server.url + "/")
    page.set_input_files("#upload", str(bad))
    page.click("#create")
    page.wait_for_function(
        "document.getElementById('start-error').textContent !== ''", timeout=TIMEOUT
    )
    shown = page.text_content("#start-error")
    assert shown.startswith(f"Could not create the document: {name}: {said}"), shown
    assert page.is_enabled("#create") and errors == []
    assert len(server.store.list_documents()) == docs_before
    page.context.close()
