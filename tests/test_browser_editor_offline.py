"""A lost connection in the real page: the hub on loopback stops while a document is open, the
page says so in one line, an edit made meanwhile waits, and when a hub is back on the same port
and database the page reconnects, sends the edit once and shows the State the log holds."""

from __future__ import annotations

import asyncio
import os

import pytest

from tests.browser_support import (
    TIMEOUT,
    body,
    browser,
    brush,
    coffee_png,
    create_document,
    open_document,
    shot,
)
from tests.hub_support import ServerThread

pytestmark = pytest.mark.browser
__all__ = ["browser"]  # fixtures

OFFLINE = "Connection lost, reconnecting: your edits are kept and sent when it is back"


class HubOnPort(ServerThread):
    """A :class:`ServerThread` on a given port (0: a free one), to restart a hub where the
    page's websocket reconnects; it serves ``$BRUSHGRAPH_WEB_DIR`` if set, as the ``server``
    fixture does."""

    def __init__(self, db, port: int = 0):
        web = os.environ.get("BRUSHGRAPH_WEB_DIR")
        super().__init__(db, **({"static_dir": web} if web else {}))
        self.port = port

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        self.loop.run_until_complete(self.hub.start("127.0.0.1", self.port))
        self._ready.set()
        self.loop.run_forever()


def test_a_lost_connection_says_so_and_loses_no_edit(browser, tmp_path):
    db = tmp_path / "hub.db"
    first = HubOnPort(db).__enter__()
    port = first.hub.port
    try:
        doc = create_document(first, image=coffee_png(160), max_side=160)
        page, errors = open_document(browser, first, doc)
        assert not page.is_visible("#offline")
    finally:
        first.__exit__(None, None, None)
    page.wait_for_function("document.body.dataset.status === 'reconnecting'", timeout=TIMEOUT)
    assert page.is_visible("#offline")
    assert page.inner_text("#offline") == OFFLINE
    seq = int(body(page, "seq"))
    brush(page, [[30, 60], [80, 60], [130, 60]], "a")
    assert page.evaluate("window.brushgraph.pending.size") == 1
    shot(page, "editor-offline")
    with HubOnPort(db, port) as second:
        page.wait_for_function("document.body.dataset.status === 'live'", timeout=30_000)
        page.wait_for_function("window.brushgraph.pending.size === 0", timeout=TIMEOUT)
        assert not page.is_visible("#offline")
        assert int(body(page, "seq")) == seq + 1
        assert second.store.event_count(doc["doc_id"]) == seq + 1
        (last,) = second.store.read(doc["doc_id"], seq)
        assert last.type == "split.stroke"
        assert body(page, "hash") == last.state_hash
        shot(page, "editor-offline-back")
    assert errors == []
    page.context.close()
