"""The hub says the same bytes across refactors of its code.

A scripted session on a small document (two editors and a viewer, a resume, another writer's
append, every kind of reply) records every message each client receives, as text. What may
differ between two runs of the same session is replaced first: the document id, the events'
``created_at`` and the ``timing`` figures (wall-clock values). The rest is compared byte for
byte, as a sha1 per message.

The golden values come from the hub as it stood before its commit path and message building
were reorganised (its code at commit 8fe49f6), run on the engine of :data:`GOLDEN_ENGINE`. The
messages carry the engine's results (base ids, state hashes, diffs), so a change of the
engine's results changes them too: such a change (a new ``ENGINE_VERSION``) prints the new
values with ``PYTHONPATH=tests .venv/bin/python -m tests.test_hub_messages`` and says so in
its commit, as for ``tests/test_engine_identity.py``. A change of the protocol itself (the
refusal of an editor's ``plot.*`` intent) re-made them the same way.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import re
import tempfile
from pathlib import Path

from websockets.asyncio.client import connect

from clients.python.client import create_document
from engine.versions import ENGINE_VERSION
from events.live_document import LiveDocument
from events.replay import derived_event_id
from events.store import Store
from tests.hub_support import SQUARE_LOOP, ServerThread, shapes_png

_CREATED_AT = re.compile(r'"created_at":("[^"]*"|[-0-9.e+]+)')
_TIMING = re.compile(r'"timing":\{[^}]*\}')
_TIMING_NUMBER = re.compile(r'("(?:compute|queued|batch|server)_ms"):[-0-9.e+]+')


def normalized(text: str, doc_id: str) -> str:
    """``text`` with what a run cannot repeat (ids, wall-clock values) made constant."""
    text = text.replace(doc_id, "DOC")
    text = _CREATED_AT.sub('"created_at":"T"', text)
    return _TIMING.sub(lambda m: _TIMING_NUMBER.sub(r"\1:0", m.group(0)), text)


def fingerprint(texts: list[str], doc_id: str) -> list[str]:
    """One ``type:length:sha1`` per message."""
    out = []
    for text in texts:
        norm = normalized(text, doc_id)
        kind = json.loads(norm).get("type")
        out.append(f"{kind}:{len(norm)}:{hashlib.sha1(norm.encode()).hexdigest()[:16]}")
    return out


class Peer:
    """A raw websocket to the hub that keeps every text it receives."""

    def __init__(self, ws):
        self.ws = ws
        self.texts: list[str] = []
        self._new = asyncio.Event()
        self._reader = asyncio.create_task(self._read())

    @classmethod
    async def join(cls, url: str, doc_id: str, hello: dict) -> Peer:
        ws = await connect(f"ws://{url.split('//')[1]}/ws/{doc_id}", max_size=2**26)
        peer = cls(ws)
        await peer.send({"type": "hello", **hello})
        await peer.expect(lambda m: m["type"] == "welcome")
        return peer

    async def _read(self) -> None:
        async for text in self.ws:
            self.texts.append(text)
            self._new.set()

    async def send(self, msg: dict) -> None:
        await self.ws.send(json.dumps(msg))

    async def expect(self, pred, count: int = 1) -> None:
        """Wait until ``count`` received messages (in all) satisfy ``pred``."""
        while sum(bool(pred(json.loads(t))) for t in self.texts) < count:
            self._new.clear()
            try:
                await asyncio.wait_for(self._new.wait(), 30)
            except TimeoutError:
                raise AssertionError(f"waited in vain; last received: {self.texts[-3:]}") from None

    async def close(self) -> None:
        await self.ws.close()
        await self._reader


def _intent(kind: str, payload: dict, n: int, **extra) -> dict:
    event = {"type": kind, "payload": payload, "event_id": derived_event_id("golden", str(n))}
    return {"type": "intent", "event": event, **extra}


def is_event(m: dict) -> bool:
    return m["type"] == "event" and not m.get("duplicate")


async def scripted_session(server: ServerThread, db) -> tuple[str, dict[str, list[str]]]:
    """Run the session; every client's received texts, by client."""
    doc = await create_document(server.url, shapes_png(), title="golden", max_side=200)
    doc_id, url = doc["doc_id"], server.url
    ann = await Peer.join(url, doc_id, {"token": doc["edit_token"], "name": "ann"})
    base_id = json.loads(ann.texts[0])["base_id"]
    bob = await Peer.join(
        url, doc_id, {"token": doc["edit_token"], "name": "bob", "colour": "#123456"}
    )
    eve = await Peer.join(
        url, doc_id, {"token": doc["view_token"], "name": "eve", "have_base": base_id}
    )

    await ann.send(_intent("threshold.set", {"lambda": 0.45}, 1, ref="a1"))
    await eve.expect(is_event, 1)
    await bob.send(_intent("split.stroke", {"points": SQUARE_LOOP, "radius": 4}, 2, ref=7))
    await eve.expect(is_event, 2)
    line = [[100.0, 1.0], [100.0, 80.0], [100.0, 159.0]]
    await ann.send(_intent("freehand.stroke", {"points": line, "radius": 3, "mode": "snap"}, 3))
    await eve.expect(is_event, 3)
    await ann.send(_intent("merge.stroke", {"points": [[40, 100], [40, 110]], "radius": 5}, 4))
    await eve.expect(is_event, 4)
    await ann.send(_intent("undo", {}, 5))
    await eve.expect(is_event, 5)
    # plot job records are the plotter's: an editor's is refused, nothing stored
    plot = {"job_id": "job-1", "profile": "pen-z", "total_lines": 10}
    await bob.send(_intent("plot.started", plot, 10, ref="plot"))
    await bob.expect(lambda m: m.get("ref") == "plot")

    # a retry, a stale pin, a view-only edit, a bad event, an engine refusal
    await ann.send(_intent("threshold.set", {"lambda": 0.45}, 1, ref="again"))
    await ann.expect(lambda m: m.get("duplicate"))
    await bob.send(_intent("threshold.set", {"lambda": 0.3}, 6, expected_seq=2, ref="pin"))
    await bob.expect(lambda m: m.get("code") == "stale")
    await eve.send(_intent("threshold.set", {"lambda": 0.3}, 7))
    await eve.expect(lambda m: m.get("code") == "forbidden")
    await ann.send(_intent("threshold.set", {"lambda": 7}, 8, ref="bad"))
    await ann.expect(lambda m: m.get("code") == "invalid_event")
    far = {"points": [[-900, -900], [-901, -901]], "radius": 1}
    await ann.send(_intent("split.stroke", far, 9, ref="far"))
    await ann.expect(lambda m: m.get("ref") == "far")

    # time travel, the region summary, a cursor, a ping, a malformed message
    await ann.send({"type": "history", "seq": 3, "ref": "h"})
    await ann.expect(lambda m: m["type"] == "history_state")
    await ann.send({"type": "history", "seq": 99})
    await ann.expect(lambda m: m.get("code") == "bad_seq")
    await ann.send({"type": "regions", "ref": 3})
    await ann.expect(lambda m: m["type"] == "regions")
    await ann.send({"type": "cursor", "x": 12.5, "y": 40})
    await eve.expect(lambda m: m["type"] == "presence" and m["state"] == "cursor")
    await ann.send({"type": "ping", "ref": "p"})
    await ann.expect(lambda m: m["type"] == "pong")
    await ann.send({"type": "nonsense"})
    await ann.expect(lambda m: m.get("code") == "bad_message")

    # other writers (the plotter, then a CLI, through their own Store) append; the hub follows
    # and broadcasts
    other = Store(db)
    try:
        live = await asyncio.to_thread(LiveDocument, other, doc_id)
        # a plot.started as devices.jobs.StoreJobLog writes it, with an id that does not
        # depend on the (random) document id
        started = {"type": "plot.started", "payload": plot, "author": "plotter"}
        started["event_id"] = derived_event_id("golden", "plot")
        await asyncio.to_thread(live.submit, [started])
        await eve.expect(is_event, 6)
        ev = {"type": "threshold.set", "payload": {"lambda": 0.6}, "author": "cli"}
        ev["event_id"] = derived_event_id("golden", "other")
        await asyncio.to_thread(live.submit, [ev])
    finally:
        other.close()
    await eve.expect(is_event, 7)

    # bob leaves; he comes back resuming from seq 3 with the Base cached
    await bob.close()
    await ann.expect(lambda m: m["type"] == "presence" and m["state"] == "left")
    back = await Peer.join(
        url,
        doc_id,
        {"token": doc["edit_token"], "name": "bob", "last_seq": 3, "have_base": base_id},
    )
    await back.send({"type": "ping"})
    await back.expect(lambda m: m["type"] == "pong")

    def joined(m: dict) -> bool:
        return m["type"] == "presence" and m["state"] == "joined"

    await eve.expect(joined)
    await ann.expect(joined, 3)
    texts = {"ann": ann.texts, "bob": bob.texts, "eve": eve.texts, "back": back.texts}
    texts = {who: list(t) for who, t in texts.items()}  # before the closes' presence messages
    for p in (ann, eve, back):
        await p.close()
    return doc_id, texts


#: The engine version the golden values were made with.
GOLDEN_ENGINE = "12"
#: The fingerprints of the session's messages, per client (see the module's docstring).
GOLDEN: dict[str, list[str]] = {
    "ann": [
        "welcome:10438:11259e7c1112d594",
        "presence:110:d6e242eca55586c8",
        "presence:110:dce4ac8fa1f4ddff",
        "event:711:5c6439c8c13ac432",
        "event:1039:572ec50beb2bf1b1",
        "event:14408:3d2ac92058daa257",
        "event:972:fcb57581f2fe79d1",
        "event:744:23d1beebcbe68706",
        "event:336:e7b9838d56a76534",
        "error:212:d32aba04f5076d03",
        "error:170:88823d8967d96aac",
        "history_state:702:62892b05c573182f",
        "error:74:a09993bff2d155f0",
        "regions:351:fbc334c8c7fc812e",
        "pong:25:d595354f32dc852a",
        "error:151:7e6fdea0d2c22845",
        "event:476:f35975fb6f96955f",
        "event:633:2793a490d2c458a6",
        "presence:46:ef819662c5eaa22c",
        "presence:110:a9eae2ebc99ed41a",
    ],
    "bob": [
        "welcome:10513:6fc7c02785374acf",
        "presence:110:dce4ac8fa1f4ddff",
        "event:711:5c6439c8c13ac432",
        "event:1039:572ec50beb2bf1b1",
        "event:14408:3d2ac92058daa257",
        "event:972:fcb57581f2fe79d1",
        "event:744:23d1beebcbe68706",
        "error:184:4b95bd222baa2828",
        "error:157:724286032c009802",
        "presence:117:debeea173115498a",
        "event:476:f35975fb6f96955f",
        "event:633:2793a490d2c458a6",
    ],
    "eve": [
        "welcome:698:b6ce0a828cf0d423",
        "event:711:5c6439c8c13ac432",
        "event:1039:572ec50beb2bf1b1",
        "event:14408:3d2ac92058daa257",
        "event:972:fcb57581f2fe79d1",
        "event:744:23d1beebcbe68706",
        "error:133:af7f1debcac6773c",
        "presence:117:debeea173115498a",
        "event:476:f35975fb6f96955f",
        "event:633:2793a490d2c458a6",
        "presence:46:ef819662c5eaa22c",
        "presence:110:a9eae2ebc99ed41a",
    ],
    "back": [
        "welcome:463:e8e60a9af9df2c34",
        "event:14408:3d2ac92058daa257",
        "event:972:fcb57581f2fe79d1",
        "event:744:23d1beebcbe68706",
        "event:476:f35975fb6f96955f",
        "event:633:2793a490d2c458a6",
        "pong:15:a04b57b8716a8892",
    ],
}


def session_fingerprints(tmp_path: Path) -> dict[str, list[str]]:
    db = f"sqlite:///{tmp_path / 'golden.db'}"
    with ServerThread(db, poll_interval=0.05) as server:
        doc_id, texts = asyncio.run(asyncio.wait_for(scripted_session(server, db), 180))
    return {who: fingerprint(t, doc_id) for who, t in texts.items()}


def test_the_hub_sends_the_same_bytes_for_a_scripted_session(tmp_path):
    assert ENGINE_VERSION == GOLDEN_ENGINE, "the engine changed: make the golden values again"
    assert session_fingerprints(tmp_path) == GOLDEN


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        print(f"GOLDEN_ENGINE = {ENGINE_VERSION!r}")
        print("GOLDEN = " + json.dumps(session_fingerprints(Path(tmp)), indent=4))
