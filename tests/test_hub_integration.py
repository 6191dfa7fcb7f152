"""The hub end to end: a real server on loopback, the Python client, a real SQLite file."""

from __future__ import annotations

import asyncio
import json
import socket
import sqlite3
import uuid

import numpy as np
import pytest
import svgelements
from websockets.asyncio.client import connect
from websockets.exceptions import InvalidStatus

from clients.python.client import (
    HubClient,
    HubError,
    create_document,
    download,
    http_request,
)
from engine.core import state_faces
from events.live.session import Limits
from events.replay import replay, verify
from tests.hub_support import (
    ACROSS_TOP,
    BACKENDS,
    SQUARE_LOOP,
    ServerThread,
    astronaut_png,
    database_url,
    shapes_png,
)


@pytest.fixture(scope="module", params=BACKENDS)
def server(request, tmp_path_factory):
    with (
        database_url(request.param, tmp_path_factory.mktemp("hub")) as url,
        ServerThread(url) as s,
    ):
        yield s


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 120))


async def new_doc(server, image: bytes | None = None, max_side: int = 200) -> dict:
    return await create_document(server.url, image or shapes_png(), title="t", max_side=max_side)


def replayed(server, doc_id):
    return replay(server.store, doc_id)


def test_two_clients_see_one_order_and_end_at_the_replayed_hash(server):
    async def go():
        doc = await new_doc(server)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"], name="ann")
        b = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"], name="bob")
        lams = [0.05, 0.3, 0.6, 0.2, 0.45, 0.99, 0.15, 0.7]
        # Fired without waiting, interleaved: the hub decides the order.
        ids = []
        for i, lam in enumerate(lams):
            c = a if i % 2 else b
            ids.append(await c.send_event("threshold.set", {"lambda": lam}))
        ids.append(await a.send_event("undo", {}))
        ids.append(await b.send_event("redo", {}))
        await a.until(lambda: len(a.events) >= len(ids))
        # Then a known λ and the brushes in a known order: the merge removes a side of the
        # square the split closed.
        ids.append((await a.submit("threshold.set", {"lambda": 0.99}))["event"]["event_id"])
        split = await b.submit("split.stroke", {"points": SQUARE_LOOP, "radius": 4.0})
        merge = await a.submit("merge.stroke", {"points": ACROSS_TOP, "radius": 4.0})
        ids += [split["event"]["event_id"], merge["event"]["event_id"]]
        n = len(ids)
        for c in (a, b):
            await c.until(lambda c=c: len(c.events) >= n, 60)
        order_a = [m["event"]["event_id"] for m in a.events]
        order_b = [m["event"]["event_id"] for m in b.events]
        assert order_a == order_b
        assert sorted(order_a) == sorted(ids)
        assert [m["event"]["seq"] for m in a.events] == list(range(2, 2 + n))
        r = replayed(server, doc["doc_id"])
        assert a.state.state_hash == b.state.state_hash == r.state_hash
        # The mirrors hold the same visibility the engine computes from the log.
        vis = state_faces(r.base, r.state).visible
        assert np.array_equal(a.state.visible, vis) and np.array_equal(b.state.visible, vis)
        # The split closed the square (regions went up), the merge then removed its top side.
        assert split["diff"]["regions_after"] > split["diff"]["regions_before"]
        assert split["diff"]["shown"]
        assert merge["diff"]["hidden"]
        assert merge["diff"]["regions_after"] < merge["diff"]["regions_before"]
        await a.close()
        await b.close()

    run(go())


def test_reconnect_after_missing_50_events_gets_exactly_those(server):
    async def go():
        doc = await new_doc(server)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"], name="a")
        c = await HubClient.connect(server.url, doc["doc_id"], doc["view_token"], name="c")
        await a.submit("threshold.set", {"lambda": 0.2})
        await c.until(lambda: c.seq >= 2)
        base, state, last = c.base, c.state, c.seq
        await c.close()
        sent = []
        for i in range(50):
            lam = round(0.05 + 0.9 * ((i * 37) % 50) / 50, 3)
            sent.append((await a.submit("threshold.set", {"lambda": lam}))["event"]["event_id"])
        c2 = await HubClient.connect(
            server.url, doc["doc_id"], doc["view_token"], last_seq=last, base=base
        )
        assert c2.welcome["resumed"] is True
        assert "base" not in c2.welcome and "state" not in c2.welcome
        c2.state = state  # the mirror kept from before; the missed events complete it
        await c2.until(lambda: len(c2.events) >= 50)
        await asyncio.sleep(0.2)  # nothing more may arrive
        got = [m["event"]["event_id"] for m in c2.events]
        assert got == sent
        assert [m["event"]["seq"] for m in c2.events] == list(range(last + 1, last + 51))
        assert c2.state.state_hash == replayed(server, doc["doc_id"]).state_hash
        await a.close()
        await c2.close()

    run(go())


def test_reconnect_beyond_the_replay_buffer_gets_a_full_state(tmp_path):
    async def go(server):
        doc = await new_doc(server)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"])
        for i in range(12):
            await a.submit("threshold.set", {"lambda": 0.1 + i * 0.05})
        c = await HubClient.connect(server.url, doc["doc_id"], doc["view_token"], last_seq=1)
        assert c.welcome["resumed"] is False
        assert c.state.seq == 13
        assert c.state.state_hash == replayed(server, doc["doc_id"]).state_hash
        await a.close()
        await c.close()

    with ServerThread(tmp_path / "b.db", limits=Limits(replay_buffer=5)) as server:
        run(go(server))


def test_bad_messages_get_typed_errors_and_store_nothing(server):
    async def go():
        doc = await new_doc(server)
        doc_id = doc["doc_id"]
        before = server.store.event_count(doc_id)
        v = await HubClient.connect(server.url, doc_id, doc["view_token"], name="viewer")
        e = await HubClient.connect(server.url, doc_id, doc["edit_token"], name="editor")

        async def expect(client, raw, code):
            waiter = asyncio.create_task(client.wait_for(lambda m: m.get("type") == "error", 10))
            await asyncio.sleep(0)
            await client.send(raw)
            msg = await waiter
            assert msg["code"] == code, msg
            return msg

        await expect(e, "{not json", "bad_json")
        await expect(e, "[1, 2]", "bad_message")
        await expect(e, json.dumps({"type": "shout"}), "bad_message")
        bad_lambda = {
            "type": "threshold.set",
            "payload": {"lambda": "high"},
            "event_id": str(uuid.uuid4()),
        }
        msg = await expect(e, json.dumps({"type": "intent", "event": bad_lambda}), "invalid_event")
        assert msg["field"] == "payload.lambda"
        no_id = {"type": "threshold.set", "payload": {"lambda": 0.5}}
        msg = await expect(e, json.dumps({"type": "intent", "event": no_id}), "invalid_event")
        assert msg["field"] == "event_id"
        huge = {"type": "cursor", "x": 1, "y": 2, "pad": "x" * (300 * 1024)}
        await expect(e, json.dumps(huge), "too_large")
        ok = {"type": "threshold.set", "payload": {"lambda": 0.5}, "event_id": str(uuid.uuid4())}
        await expect(v, json.dumps({"type": "intent", "event": ok}), "forbidden")
        # Both connections are still open and answer.
        for c in (v, e):
            assert (await c.request({"type": "ping"}))["type"] == "pong"
        assert server.store.event_count(doc_id) == before
        # A wrong token: the typed error, then the connection is refused.
        with pytest.raises(HubError) as err:
            await HubClient.connect(server.url, doc_id, "not-a-token")
        assert err.value.code == "unauthorized"
        # Another document's token does not open this one.
        other = await new_doc(server, astronaut_png(64))
        with pytest.raises(HubError) as err:
            await HubClient.connect(server.url, doc_id, other["edit_token"])
        assert err.value.code == "unauthorized"
        # An intent before hello.
        async with connect(f"ws://127.0.0.1:{server.hub.port}/ws/{doc_id}") as ws:
            await ws.send(json.dumps({"type": "intent", "event": ok}))
            assert json.loads(await ws.recv())["code"] == "not_joined"
        assert server.store.event_count(doc_id) == before
        await v.close()
        await e.close()

    run(go())


def test_rate_limit_answers_without_dropping(tmp_path):
    async def go(server):
        doc = await new_doc(server)
        c = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"])
        for _ in range(30):
            await c.send({"type": "ping"})
        await c.wait_for(lambda m: m.get("code") == "rate_limited", 10)
        await asyncio.sleep(0.3)  # the bucket refills
        assert (await c.request({"type": "ping"}))["type"] == "pong"
        await c.close()

    with ServerThread(tmp_path / "r.db", limits=Limits(rate=5, burst=10)) as server:
        run(go(server))


def test_idempotent_retry_and_stale_expected_seq(server):
    async def go():
        doc = await new_doc(server)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"])
        eid = str(uuid.uuid4())
        first = await a.submit("threshold.set", {"lambda": 0.4}, event_id=eid)
        waiter = asyncio.create_task(a.wait_for(lambda m: m.get("duplicate"), 10))
        await asyncio.sleep(0)
        await a.send_event("threshold.set", {"lambda": 0.4}, event_id=eid)
        dup = await waiter
        assert dup["event"]["seq"] == first["event"]["seq"]
        assert server.store.event_count(doc["doc_id"]) == 2
        with pytest.raises(HubError) as err:
            await a.submit("threshold.set", {"lambda": 0.7}, event_id=eid)
        assert err.value.code == "event_id_conflict"
        with pytest.raises(HubError) as err:
            await a.submit("threshold.set", {"lambda": 0.7}, expected_seq=1)
        assert err.value.code == "stale" and err.value.msg["head"] == 2
        assert server.store.event_count(doc["doc_id"]) == 2
        await a.close()

    run(go())


def test_history_presence_and_regions(server):
    async def go():
        doc = await new_doc(server)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"], name="ann")
        b = await HubClient.connect(server.url, doc["doc_id"], doc["view_token"], name="bob")
        hashes = {}
        for lam in (0.3, 0.6, 0.9):
            m = await a.submit("threshold.set", {"lambda": lam})
            hashes[m["event"]["seq"]] = m["event"]["state_hash"]
        for seq, h in hashes.items():
            hs = await b.history(seq)
            assert hs["state"]["state_hash"] == h and hs["event"]["seq"] == seq
        with pytest.raises(HubError) as err:
            await b.history(99)
        assert err.value.code == "bad_seq"
        count = server.store.event_count(doc["doc_id"])
        waiter = asyncio.create_task(b.wait_for(lambda m: m.get("state") == "cursor", 10))
        await asyncio.sleep(0)
        await a.cursor(12.5, 40.0)
        p = await waiter
        assert p["name"] == "ann" and p["cursor"] == [12.5, 40.0]
        assert server.store.event_count(doc["doc_id"]) == count  # presence is never stored
        regions = (await b.regions())["regions"]
        r = replayed(server, doc["doc_id"])
        n = state_faces(r.base, r.state).n_regions
        assert all(0 <= x["region"] < n for x in regions)
        assert all(x["tiny"] or x["isolated"] for x in regions)
        await a.close()
        await b.close()

    run(go())


def test_stalled_client_does_not_delay_others_and_is_resynced_or_dropped(tmp_path):
    # Tight enough that 40 big diffs overflow a stalled reader, loose enough that a reader in a
    # busy test process keeps up.
    limits = Limits(send_queue_bytes=128 * 1024, stall_timeout=2.0, socket_send_buffer=8192)

    async def stalled_client(server, doc, token):
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.connect(("127.0.0.1", server.hub.port))
        return await HubClient.connect(server.url, doc["doc_id"], token, sock=sock)

    async def go(server):
        doc = await new_doc(server, astronaut_png(192), max_side=192)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"], name="a")
        b = await HubClient.connect(server.url, doc["doc_id"], doc["view_token"], name="b")
        s1 = await stalled_client(server, doc, doc["view_token"])
        s2 = await stalled_client(server, doc, doc["view_token"])
        s1.pause_reading()
        s2.pause_reading()

        def lagging():
            clients = server.hub.channels[doc["doc_id"]].clients.values()
            return sum(c.lagging for c in clients)

        # Big diffs (λ swings across most edges) until both stalled readers overflow. Each is
        # sent once b has read the one before: b's queue then never holds more than one diff,
        # however busy the machine (without that, a loaded CI machine once let b fall 128 KB
        # behind too), while the stalled readers' queues only grow.
        n = 0
        while n < 600 and server.call(lagging) < 2:
            await a.submit("threshold.set", {"lambda": 0.02 if n % 2 else 0.9})
            n += 1
            await b.until(lambda k=n: len(b.events) >= k, 20)
        assert server.call(lagging) == 2
        await b.until(lambda: len(b.events) >= n, 20)
        # b, reading normally, got every event at once and in order, none through a resync.
        assert [m["event"]["seq"] for m in b.events] == list(range(2, 2 + n))
        assert b.resyncs == 0
        assert len(s1.events) == 0 and len(s2.events) == 0
        # s1 comes back in time: it gets a resync at the head instead of what it missed.
        s1.resume_reading()
        await s1.until(lambda: s1.resyncs == 1, 10)
        head = replayed(server, doc["doc_id"])
        await asyncio.sleep(0.1)
        assert s1.state.seq == head.seq and s1.state.state_hash == head.state_hash
        # s2 does not read again: the hub drops it after stall_timeout (seen once it looks).
        peers = lambda: sorted(server.hub.channels[doc["doc_id"]].clients)  # noqa: E731
        for _ in range(100):
            if len(server.call(peers)) == 3:
                break
            await asyncio.sleep(0.1)
        assert len(server.call(peers)) == 3
        s2.resume_reading()
        await asyncio.wait_for(s2.closed.wait(), 10)
        assert s2.state.seq < head.seq
        m = await a.submit("threshold.set", {"lambda": 0.5})
        await s1.until(lambda: s1.seq == m["event"]["seq"], 10)
        assert s1.state.state_hash == m["event"]["state_hash"]
        for c in (a, b, s1):
            await c.close()

    with ServerThread(tmp_path / "s.db", limits=limits) as server:
        run(go(server))


def test_http_create_download_and_refusals(server):
    async def go():
        n_docs = len(server.store.list_documents())
        status, _, body = await http_request(
            f"{server.url}/api/documents", "POST", b"this is not an image"
        )
        assert status == 400 and "image" in json.loads(body)["message"]
        assert len(server.store.list_documents()) == n_docs
        form = b"--b\r\nContent-Disposition: form-data; name=file\r\n\r\n" + shapes_png()
        status, _, body = await http_request(
            f"{server.url}/api/documents",
            "POST",
            form + b"\r\n--b--\r\n",
            {"Content-Type": "multipart/form-data; boundary=b"},
        )
        assert status == 415 and "--data-binary" in json.loads(body)["message"]
        assert len(server.store.list_documents()) == n_docs
        status, _, _ = await http_request(
            f"{server.url}/api/documents", "POST", shapes_png(), {"Origin": "http://evil.example"}
        )
        assert status == 403
        assert len(server.store.list_documents()) == n_docs
        doc = await new_doc(server)
        svg = await download(server.url, doc["doc_id"], "svg", doc["view_token"])
        parsed = svgelements.SVG.parse(__import__("io").BytesIO(svg))
        paths = [e for e in parsed.elements() if isinstance(e, svgelements.Path)]
        assert len(paths) >= 2
        strokes = json.loads(
            await download(server.url, doc["doc_id"], "strokes.json", doc["view_token"])
        )
        assert strokes["format"] == "brushgraph-strokes" and strokes["strokes"]
        assert (strokes["width"], strokes["height"]) == (200, 160)
        gcode = (await download(server.url, doc["doc_id"], "gcode", doc["view_token"])).decode()
        assert gcode.startswith("G21") and gcode.count("\nG1") > 10
        with pytest.raises(HubError) as err:
            await download(
                server.url, doc["doc_id"], "gcode", doc["view_token"], profile="/etc/passwd"
            )
        assert err.value.code == "bad_request"
        status, _, _ = await http_request(f"{server.url}/api/documents/{doc['doc_id']}/svg")
        assert status == 401
        status, _, _ = await http_request(
            f"{server.url}/api/documents/{doc['doc_id']}/svg",
            headers={"Authorization": "Bearer nope"},
        )
        assert status == 401
        status, hdrs, body = await http_request(f"{server.url}/schema.json")
        assert status == 200 and "threshold.set" in json.loads(body)["x-current-versions"]
        status, _, body = await http_request(f"{server.url}/")
        assert status == 200 and b"app.js" in body
        status, _, _ = await http_request(f"{server.url}/../events/store/store.py")
        assert status == 404
        # A browser from a foreign Origin cannot open the websocket.
        with pytest.raises(InvalidStatus) as err:
            async with connect(
                f"ws://127.0.0.1:{server.hub.port}/ws/{doc['doc_id']}",
                origin="http://evil.example",
            ):
                pass
        assert err.value.response.status_code == 403
        async with connect(
            f"ws://127.0.0.1:{server.hub.port}/ws/{doc['doc_id']}",
            origin=f"http://localhost:{server.hub.port}",
        ) as ws:
            await ws.send(json.dumps({"type": "ping"}))
            assert json.loads(await ws.recv())["type"] == "pong"

    run(go())


def test_freehand_edges_reach_every_mirror_and_undo_takes_them_back(server):
    async def go():
        doc = await new_doc(server)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"])
        b = await HubClient.connect(server.url, doc["doc_id"], doc["view_token"])
        n0 = a.base.n_edges
        # A manual line from frame to frame through the background between the shapes.
        line = [[100.0, 1.0], [100.0, 80.0], [100.0, 159.0]]
        m = await a.submit("freehand.stroke", {"points": line, "radius": 3.0, "mode": "manual"})
        d = m["diff"]
        assert d["topology_changed"] and d["n_edges"] > n0 and d["added"]["first"] == n0
        await b.until(lambda: b.seq == m["event"]["seq"])
        r = replayed(server, doc["doc_id"])
        vis = state_faces(r.base, r.state).visible
        for c in (a, b):
            assert c.state.visible.shape == vis.shape and np.array_equal(c.state.visible, vis)
            assert c.state.added["n"] == d["n_edges"] - n0
        # A client joining now gets the added edges in its snapshot.
        c = await HubClient.connect(server.url, doc["doc_id"], doc["view_token"])
        assert np.array_equal(c.state.visible, vis) and c.state.added == a.state.added
        u = await a.submit("undo", {})
        assert u["diff"]["n_edges"] == n0 and u["diff"]["added"] is None
        await b.until(lambda: b.seq == u["event"]["seq"])
        r = replayed(server, doc["doc_id"])
        assert b.state.state_hash == r.state_hash
        assert np.array_equal(b.state.visible, state_faces(r.base, r.state).visible)
        for x in (a, b, c):
            await x.close()

    run(go())


def test_a_full_document_queue_answers_busy_and_stores_nothing_for_it(tmp_path):
    async def go(server):
        doc = await new_doc(server)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"])
        ids = [await a.send_event("threshold.set", {"lambda": 0.05 + 0.02 * i}) for i in range(40)]
        done = lambda: len(a.events) + sum(e["code"] == "busy" for e in a.errors) >= 40  # noqa: E731
        await a.until(done)
        busy = {e["event_id"] for e in a.errors if e["code"] == "busy"}
        stored = {m["event"]["event_id"] for m in a.events}
        assert busy and not busy & stored and busy | stored == set(ids)
        assert server.store.event_count(doc["doc_id"]) == 1 + len(stored)
        await a.close()

    with ServerThread(tmp_path / "q.db", max_pending=2) as server:
        run(go(server))


def test_a_document_whose_log_does_not_replay_is_refused_with_its_reason(tmp_path):
    """A log that no longer reproduces its stored hashes (as one made by another engine version
    would; simulated by editing a stored hash in the SQLite file) is refused, with the reason,
    on the websocket and over HTTP: never a dropped connection or a bare 500."""
    db = tmp_path / "u.db"
    with ServerThread(db) as server:
        doc = run(new_doc(server))
    raw = sqlite3.connect(db)
    raw.execute(
        "UPDATE events SET state_hash = 'f00d' WHERE doc_id = ? AND seq = 1", (doc["doc_id"],)
    )
    raw.commit()
    raw.close()

    async def go(server):
        with pytest.raises(HubError) as err:
            await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"])
        assert err.value.code == "unreplayable" and "HASH MISMATCH" in str(err.value)
        status, _, body = await http_request(
            server.url + f"/api/documents/{doc['doc_id']}/svg",
            headers={"Authorization": f"Bearer {doc['view_token']}"},
        )
        assert status == 409 and json.loads(body)["error"] == "unreplayable"

    with ServerThread(db) as server:
        run(go(server))


def test_the_hub_writes_snapshots_when_the_document_is_idle(tmp_path):
    """Snapshots due during a burst of edits are written once the burst is over (they wait for
    an idle moment), each one decoding to its event's stored hash."""

    async def go(server):
        doc = await new_doc(server)
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"])
        for i in range(12):
            await a.submit("threshold.set", {"lambda": 0.1 + 0.03 * i})
        for _ in range(200):
            if server.store.snapshot_seqs(doc["doc_id"]) == [5, 10]:
                break
            await asyncio.sleep(0.05)
        assert server.store.snapshot_seqs(doc["doc_id"]) == [5, 10]
        await a.close()
        return doc

    with ServerThread(tmp_path / "s.db", snapshot_every=5) as server:
        doc = run(go(server))
        report = verify(server.store, doc["doc_id"])
        assert report.snapshots == 2 and report.events == 13
