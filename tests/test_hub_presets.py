"""Hub documents created with a preset (``POST /api/documents?preset=NAME``): kept with the
document, the default of its SVG export, a view choice that leaves its Base and States alone;
and the Detail slider's scale (``GET /api/documents/<id>/detail``)."""

from __future__ import annotations

import asyncio
import json

import numpy as np
import pytest

from clients.python.client import HubError, create_document, download, http_request
from engine.core import apply_event, initial_state, state_faces
from events.replay import import_bundle
from events.store import Store
from events.store.bundle import bundle_to_bytes
from tests.hub_support import ServerThread, astronaut_png, database_url

SIDE = 128


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with database_url("sqlite", tmp_path_factory.mktemp("hub")) as url, ServerThread(url) as s:
        yield s


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 120))


async def _get_json(server, doc, what=""):
    status, _, body = await http_request(
        f"{server.url}/api/documents/{doc['doc_id']}{what}",
        headers={"Authorization": f"Bearer {doc['view_token']}"},
    )
    assert status == 200, body
    return json.loads(body)


def test_a_preset_is_the_documents_default_drawing_and_changes_no_hash(server):
    async def go():
        png = astronaut_png(SIDE)
        plain = await create_document(server.url, png, title="plain", max_side=SIDE)
        outline = await create_document(
            server.url, png, title="outline", max_side=SIDE, preset="outline"
        )

        def svg(doc, **q):
            return download(server.url, doc["doc_id"], "svg", doc["view_token"], **q)

        got = {
            "outline": await svg(outline),
            "outline as outline": await svg(outline, preset="outline"),
            "outline as poster": await svg(outline, preset="poster"),
            "plain": await svg(plain),
        }
        metas = [await _get_json(server, d) for d in (plain, outline)]
        return plain, outline, got, metas

    plain, outline, got, (meta_plain, meta_outline) = run(go())
    assert outline["preset"] == "outline" and plain["preset"] is None
    assert meta_outline["preset"] == "outline" and meta_plain["preset"] is None
    # its export without ?preset= is the preset's drawing; ?preset= still chooses another
    assert got["outline"] == got["outline as outline"]
    assert b'fill="#' not in got["outline"] and b'stroke="#000"' in got["outline"]
    assert b'fill="#' in got["outline as poster"] and b'fill="#' in got["plain"]
    # a view choice: the same Base and the same State hash as the document without one
    assert outline["base_id"] == plain["base_id"]
    first = [server.store.read(d["doc_id"], 0, to_seq=1)[0] for d in (plain, outline)]
    assert first[0].state_hash == first[1].state_hash
    assert first[1].payload["preset"] == "outline"
    # a document created without a preset stores the payload it stored before presets were
    assert set(first[0].payload) == {"image_sha256", "params", "title"}


def test_an_unknown_preset_is_a_400_and_stores_nothing(server):
    before = len(server.store.list_documents())
    with pytest.raises(HubError) as err:
        run(create_document(server.url, astronaut_png(SIDE), max_side=SIDE, preset="sketch"))
    assert err.value.code == "bad_preset"
    message = str(err.value)
    assert "unknown preset 'sketch'; choose one of photo" in message and "\n" not in message
    assert len(server.store.list_documents()) == before


def test_the_detail_scale_names_the_lambda_of_each_slider_position(server):
    doc = run(create_document(server.url, astronaut_png(SIDE), max_side=SIDE))
    scale = run(_get_json(server, doc, "/detail"))
    ch = server.call(lambda: server.hub.documents.channels[doc["doc_id"]])
    base = ch.base
    lam, regions = np.array(scale["lambda"]), np.array(scale["regions"])
    assert scale["steps"] == 200 and scale["n_leaves"] == base.n_leaves
    assert np.all(np.diff(lam) <= 0) and lam[-1] == 0.0 and regions[-1] == base.n_leaves
    # a threshold.set at a position's λ (as the JSON carried it) draws the regions it says
    for i in (0, 40, 100, 160):
        state, _, _ = apply_event(base, initial_state(base), "threshold.set", {"lambda": lam[i]})
        assert state_faces(base, state).n_regions == regions[i], i


def test_a_documents_preset_travels_in_its_exported_file(server, tmp_path):
    doc = run(create_document(server.url, astronaut_png(SIDE), max_side=SIDE, preset="lineart"))
    data = bundle_to_bytes(server.store.export_document(doc["doc_id"]))
    other = Store(f"sqlite:///{tmp_path / 'other.db'}")
    try:
        import_bundle(other, data)  # the log replays to every stored hash
        assert other.read(doc["doc_id"], 0, to_seq=1)[0].payload["preset"] == "lineart"
    finally:
        other.close()
