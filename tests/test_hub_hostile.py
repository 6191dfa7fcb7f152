"""Hostile input against a real hub on loopback (real SQLite file): every bad message gets a
typed error, no client can break another's connection, and the log stays gapless."""

from __future__ import annotations

import asyncio
import json
import uuid

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from clients.python.client import HubClient, create_document
from devices.jobs import StoreJobLog
from events.live import core, messages
from events.live.session import Limits, Session
from events.replay import verify
from events.store import Store
from tests.hub_support import ServerThread, shapes_png


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with ServerThread(tmp_path_factory.mktemp("hostile") / "hub.db") as s:
        yield s


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 120))


async def raw(server, doc_id: str):
    return await connect(f"ws://127.0.0.1:{server.hub.port}/ws/{doc_id}")


async def recv_json(ws, timeout: float = 10.0) -> dict:
    return json.loads(await asyncio.wait_for(ws.recv(), timeout))


def intent(event_type: str, payload: dict) -> dict:
    return {
        "type": "intent",
        "event": {"type": event_type, "payload": payload, "event_id": str(uuid.uuid4())},
    }


# --- core.handle alone --------------------------------------------------------------------------


def joined_session() -> Session:
    s = Session("d", "p1", Limits(rate=1e9, burst=1e9))
    s.join("edit", "ann", "#000000")
    return s


def nested(depth: int) -> dict:
    d: dict = {}
    for _ in range(depth):
        d = {"a": d}
    return d


@pytest.mark.parametrize(
    "text",
    [
        '{"type":"cursor","x":1' + "0" * 310 + ',"y":1}',
        '{"type":"cursor","x":-1' + "0" * 400 + ',"y":1}',
        json.dumps(intent("paint.configured", {"config": nested(300)})),
        json.dumps(intent("plot.started", {"job_id": "j", "profile": "p", "options": nested(255)})),
        json.dumps({"type": "hello", "token": "t", "name": nested(900)}),
    ],
)
def test_handle_answers_huge_numbers_and_deep_nesting_with_a_typed_error(text):
    effects, replies = core.handle(text, joined_session())
    assert effects == []
    assert [r["code"] for r in replies] == ["bad_message"]


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('{"type":"hello","token":"abc","name":"\\ud800"}', "name"),
        ('{"type":"hello","token":"\\udfff"}', "token"),
        ('{"type":"ping","ref":"x\\ud800"}', "ref"),
        ('{"type":"ping","\\ud800":1}', "message"),
    ],
)
def test_handle_refuses_lone_surrogates_in_any_field(text, field):
    effects, replies = core.handle(text, Session("d", "p1"))
    assert effects == []
    assert replies[0]["code"] == "bad_message" and replies[0]["field"] == field


def test_handle_refuses_a_lone_surrogate_in_a_payload_key_and_value():
    for payload in (
        '{"job_id":"j","profile":"p","options":{"\\ud83d":1}}',
        '{"job_id":"j","profile":"p\\udc00"}',
    ):
        ev = f'{{"type":"plot.started","event_id":"{uuid.uuid4()}","payload":{payload}}}'
        effects, replies = core.handle(f'{{"type":"intent","event":{ev}}}', joined_session())
        assert effects == [] and replies[0]["code"] == "bad_message", replies


def test_handle_keeps_valid_surrogate_pairs():
    # "\ud83d\ude00" is one code point (an emoji): valid Unicode.
    effects, replies = core.handle(
        '{"type":"hello","token":"abc","name":"\\ud83d\\ude00"}', Session("d", "p1")
    )
    assert replies == [] and effects[0].name == "\U0001f600"


def test_a_malformed_token_is_refused_with_a_close():
    effects, replies = core.handle('{"type":"hello","token":""}', Session("d", "p1"))
    assert replies == [] and effects == [
        core.Refuse("unauthorized", effects[0].message, core.CLOSE_UNAUTHORIZED)
    ]


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**400), max_value=10**400)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner),
    max_leaves=40,
)


@settings(max_examples=300, deadline=None)
@given(
    kind=st.sampled_from([*core.CLIENT_MESSAGE_TYPES, "nope"]),
    fields=st.dictionaries(
        st.sampled_from(["token", "name", "x", "y", "seq", "ref", "event", "last_seq", "colour"]),
        json_values,
    ),
)
def test_handle_never_raises_on_any_json_message(kind, fields):
    text = json.dumps({"type": kind, **fields})
    for session in (Session("d", "p1"), joined_session()):
        effects, replies = core.handle(text, session)
        for r in replies:
            assert r["type"] in ("error", "pong")
            assert r.get("code") != "internal", r  # handle's own failure, not the message's
            messages.dumps(r).encode("utf-8")  # every reply is sendable


# --- the live server ------------------------------------------------------------------------------


def test_a_lone_surrogate_name_is_refused_and_other_clients_stay_connected(server):
    async def go():
        doc = await create_document(server.url, shapes_png(), title="t", max_side=200)
        victim = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"], name="v")
        for _ in range(5):
            ws = await raw(server, doc["doc_id"])
            token = doc["view_token"]
            await ws.send(f'{{"type":"hello","token":"{token}","name":"\\ud800"}}')
            err = await recv_json(ws)
            assert err["code"] == "bad_message" and err["field"] == "name"
            await ws.close()
        # A surrogate in ref used to kill the sender's own connection: it is answered instead.
        ws = await raw(server, doc["doc_id"])
        await ws.send('{"type":"ping","ref":"\\ud800"}')
        assert (await recv_json(ws))["field"] == "ref"
        await ws.send('{"type":"ping","ref":7}')
        assert await recv_json(ws) == {"type": "pong", "ref": 7}
        await ws.close()
        got = await victim.submit("threshold.set", {"lambda": 0.4})
        assert got["event"]["seq"] == 2 and not victim.closed.is_set()
        await victim.close()

    run(go())


def test_surrogates_in_token_and_payload_never_reach_the_store(server):
    async def go():
        doc = await create_document(server.url, shapes_png(), title="t", max_side=200)
        ws = await raw(server, doc["doc_id"])
        await ws.send('{"type":"hello","token":"\\ud800"}')
        assert (await recv_json(ws))["code"] == "bad_message"
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"], name="a")
        eid = str(uuid.uuid4())
        payload = '{"job_id":"j","profile":"pen-servo","options":{"\\udbff":1}}'
        await a.send(
            f'{{"type":"intent","ref":1,"event":{{"type":"plot.started","event_id":"{eid}",'
            f'"payload":{payload}}}}}'
        )
        err = await a.wait_for(lambda m: m.get("ref") == 1)
        assert err["code"] == "bad_message"
        assert server.store.head(doc["doc_id"]) == 1
        await a.close()

    run(go())


def test_deep_nesting_and_huge_cursor_get_errors_not_a_1011(server):
    async def go():
        doc = await create_document(server.url, shapes_png(), title="t", max_side=200)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"], name="a")
        await a.send('{"type":"cursor","ref":1,"x":1' + "0" * 320 + ',"y":2}')
        assert (await a.wait_for(lambda m: m.get("ref") == 1))["code"] == "bad_message"
        await a.send({**intent("paint.configured", {"config": nested(260)}), "ref": 2})
        assert (await a.wait_for(lambda m: m.get("ref") == 2))["code"] == "bad_message"
        pong = await a.request({"type": "ping", "ref": 3})
        assert pong["type"] == "pong" and not a.closed.is_set()
        await a.close()

    run(go())


def test_a_malformed_token_is_answered_and_closed_and_unknown_document_is_4404(server):
    async def go():
        doc = await create_document(server.url, shapes_png(), title="t", max_side=200)
        ws = await raw(server, doc["doc_id"])
        await ws.send(json.dumps({"type": "hello", "token": "x" * 500}))
        assert (await recv_json(ws))["code"] == "unauthorized"
        with pytest.raises(ConnectionClosed):
            await asyncio.wait_for(ws.recv(), 10)
        assert ws.close_code == 4401
        ws = await raw(server, str(uuid.uuid4()))
        await ws.send(json.dumps({"type": "hello", "token": "some-token"}))
        assert (await recv_json(ws))["code"] == "not_found"
        with pytest.raises(ConnectionClosed):
            await asyncio.wait_for(ws.recv(), 10)
        assert ws.close_code == 4404

    run(go())


def test_plot_records_are_broadcast_as_events_without_a_resync(server):
    async def go():
        doc = await create_document(server.url, shapes_png(), title="t", max_side=200)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"], name="a")
        b = await HubClient.connect(server.url, doc["doc_id"], doc["view_token"], name="b")
        await a.submit("threshold.set", {"lambda": 0.3})
        # plot records come from the plotter, through its own Store (editors may not send them)
        plotter = Store(server.store.url)
        try:
            log = StoreJobLog(plotter, doc["doc_id"])
            await asyncio.to_thread(log.started, "job-1", "pen-servo", 3, "0" * 64)
            for line in range(3):
                await asyncio.to_thread(log.progress, "job-1", line, 0)
            await asyncio.to_thread(log.finished, "job-1", "finished")
        finally:
            plotter.close()
        await a.until(lambda: a.seq >= 7)
        started = next(m for m in a.events if m["event"]["type"] == "plot.started")
        assert started["event"]["seq"] == 3 and started["diff"] is None
        await a.submit("threshold.set", {"lambda": 0.5})
        await b.until(lambda: b.seq >= 8)
        for c in (a, b):
            assert [m["event"]["seq"] for m in c.events] == list(range(2, 9))
            assert c.resyncs == 0
        assert a.state.state_hash == b.state.state_hash
        # The reconnect buffer still holds them: a client resuming from seq 2 gets 3..8.
        c = await HubClient.connect(
            server.url, doc["doc_id"], doc["view_token"], last_seq=2, base=b.base
        )
        assert c.welcome["resumed"] is True
        await c.until(lambda: len(c.events) >= 6)
        assert [m["event"]["seq"] for m in c.events] == list(range(3, 9))
        assert verify(server.store, doc["doc_id"]).head_seq == 8
        for x in (a, b, c):
            await x.close()

    run(go())
