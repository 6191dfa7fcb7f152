"""Which event types an editor may send as an intent: only edits (the State event types). The
log's other records, ``document.created`` and the ``plot.*`` job records, are refused over the
websocket and nothing is stored; the plotting path still appends plot records through the store,
and the hub broadcasts them."""

from __future__ import annotations

import asyncio
import json
import uuid

import pytest

from clients.python.client import HubClient, create_document
from devices.jobs import StoreJobLog
from engine.core import STATE_EVENT_TYPES
from events.live import core
from events.live.session import Limits, Session
from events.store import Store
from tests.hub_support import ServerThread, shapes_png

PLOT_RECORDS = {
    "plot.started": {"job_id": "job-1", "profile": "pen-z", "total_lines": 3},
    "plot.progress": {"job_id": "job-1", "line": 1, "stroke": 0},
    "plot.finished": {"job_id": "job-1", "status": "finished"},
}


def joined_session() -> Session:
    s = Session("d", "p1", Limits(rate=1e9, burst=1e9))
    s.join("edit", "ann", "#000000")
    return s


def intent(event_type: str, payload: dict, ref: int | None = None) -> dict:
    event = {"type": event_type, "payload": payload, "event_id": str(uuid.uuid4())}
    msg = {"type": "intent", "event": event}
    return msg if ref is None else {**msg, "ref": ref}


@pytest.mark.parametrize("event_type", sorted(PLOT_RECORDS))
def test_core_refuses_plot_records_from_an_editor(event_type):
    msg = intent(event_type, PLOT_RECORDS[event_type], ref=4)
    effects, (err,) = core.handle(json.dumps(msg), joined_session())
    assert effects == []
    assert (err["type"], err["code"], err["field"], err["ref"]) == (
        "error",
        "invalid_event",
        "type",
        4,
    )
    assert err["message"] == f"{event_type} is written by the plotter, not by editors"
    assert err["event_id"] == msg["event"]["event_id"]


def test_core_accepts_every_edit_type_and_refuses_the_rest():
    assert core.not_an_edit("document.created") == (
        "document.created is made by the server, not by editors"
    )
    assert all(core.not_an_edit(t) is None for t in STATE_EVENT_TYPES)
    (sub,), replies = core.handle(
        json.dumps(intent("threshold.set", {"lambda": 0.4})), joined_session()
    )
    assert replies == [] and isinstance(sub, core.Submit) and sub.event.type == "threshold.set"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    db = tmp_path_factory.mktemp("intents") / "hub.db"
    with ServerThread(db, poll_interval=0.05) as s:
        s.db = f"sqlite:///{db}"
        yield s


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 120))


def test_a_plot_intent_over_the_websocket_is_refused_and_stores_nothing(server):
    async def go():
        doc = await create_document(server.url, shapes_png(), title="t", max_side=200)
        doc_id = doc["doc_id"]
        a = await HubClient.connect(server.url, doc_id, doc["edit_token"], name="a")
        for ref, (event_type, payload) in enumerate(PLOT_RECORDS.items(), 1):
            await a.send(intent(event_type, payload, ref=ref))
            err = await a.wait_for(lambda m, r=ref: m.get("ref") == r)
            assert (err["type"], err["code"]) == ("error", "invalid_event")
            assert event_type in err["message"]
            assert server.store.head(doc_id) == 1
        edit = await a.submit("threshold.set", {"lambda": 0.3})
        assert edit["event"]["seq"] == 2 and server.store.head(doc_id) == 2
        assert [e.type for e in server.store.read(doc_id)] == ["document.created", "threshold.set"]
        await a.close()

    run(go())


def test_plot_records_from_the_plotting_path_are_broadcast_without_a_resync(server):
    async def go():
        doc = await create_document(server.url, shapes_png(), title="t", max_side=200)
        doc_id = doc["doc_id"]
        a = await HubClient.connect(server.url, doc_id, doc["edit_token"], name="a")
        await a.submit("threshold.set", {"lambda": 0.3})
        plotter = Store(server.db)
        try:
            log = StoreJobLog(plotter, doc_id)
            await asyncio.to_thread(log.started, "job-1", "pen-z", 3, "0" * 64)
            await asyncio.to_thread(log.finished, "job-1", "finished")
        finally:
            plotter.close()
        await a.until(lambda: a.seq >= 4)
        plots = [m for m in a.events if m["event"]["type"].startswith("plot.")]
        assert [(m["event"]["seq"], m["event"]["type"]) for m in plots] == [
            (3, "plot.started"),
            (4, "plot.finished"),
        ]
        assert all(m["diff"] is None for m in plots) and a.resyncs == 0
        await a.close()

    run(go())
