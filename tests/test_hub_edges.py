"""The hub's HTTP edges and resource bounds, against a real server on loopback (real SQLite
file): malformed requests get a 4xx, oversized ones a 413 the client can read, slow or idle
connections are closed, connection caps hold, idle documents are closed and reopen intact."""

from __future__ import annotations

import asyncio
import io
import json
import socket
import time

import numpy as np
import pytest
from PIL import Image
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from clients.python.client import HubClient, HubError, create_document
from events.live.core import NAME_CHARS
from events.replay import verify
from tests.conftest import png_header
from tests.hub_support import ServerThread

SMALL_BODY = 64 * 1024


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with ServerThread(
        tmp_path_factory.mktemp("edges") / "hub.db",
        max_upload_bytes=SMALL_BODY,
        max_upload_pixels=40_000,
        max_connections_per_ip=12,
        max_clients_per_document=3,
        hello_timeout=1.0,
        head_timeout=1.0,
        min_body_rate=64 * 1024,
    ) as s:
        yield s


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 120))


def exchange(server, data: bytes, *, pause_after: int | None = None, timeout: float = 20) -> bytes:
    """Send raw bytes on a fresh connection and read until the server closes it."""
    with socket.create_connection(("127.0.0.1", server.hub.port), timeout=timeout) as s:
        if pause_after is None:
            s.sendall(data)
        else:
            s.sendall(data[:pause_after])
        chunks = []
        while True:
            try:
                chunk = s.recv(65536)
            except ConnectionResetError:
                break
            if not chunk:
                break
            chunks.append(chunk)
    return b"".join(chunks)


def status_of(reply: bytes) -> int:
    assert reply.startswith(b"HTTP/1.1 "), reply[:200]
    return int(reply.split(b" ", 2)[1])


def body_of(reply: bytes) -> dict:
    return json.loads(reply.partition(b"\r\n\r\n")[2])


def post(path: str, body: bytes, *headers: str) -> bytes:
    head = [f"POST {path} HTTP/1.1", "Host: x", *headers]
    return ("\r\n".join(head) + "\r\n\r\n").encode("latin-1") + body


def png(width: int, height: int) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.zeros((height, width, 3), np.uint8)).save(buf, "PNG")
    return buf.getvalue()


@pytest.mark.parametrize(
    "request_bytes",
    [
        b"GET /\xff\xfe HTTP/1.1\r\nHost: x\r\n\r\n",
        b"GET /a\x00b HTTP/1.1\r\nHost: x\r\n\r\n",
        post("/api/documents", b"abc", "Content-Length: 3", "Content-Length: 4"),
        post("/api/documents", b"abc", "Content-Length: -3"),
        post("/api/documents", b"abcdefghij", "Content-Length: 1_0"),
        post("/api/documents", b"zz\r\nab\r\n0\r\n\r\n", "Transfer-Encoding: chunked"),
        b"GET / HTTP/1.1\r\nHost: x\r\n\r\nGET /app.js HTTP/1.1\r\nHost: x\r\n\r\n",
        b"GET / HTTP/1.1\r\nHost: x\r\nBad Header\r\n\r\n",
    ],
    ids=[
        "non-ascii",
        "nul",
        "two-lengths",
        "negative",
        "underscore",
        "bad-chunk",
        "pipelined",
        "header",
    ],
)
def test_malformed_requests_get_a_400(server, request_bytes):
    reply = exchange(server, request_bytes)
    assert status_of(reply) == 400
    assert body_of(reply)["error"] == "bad_request"


def test_a_long_doc_id_or_path_is_a_404_not_a_500(server):
    for path in ("/api/documents/" + "a" * 5000, "/" + "b" * 5000, "/ws/" + "c" * 5000):
        reply = exchange(server, f"GET {path} HTTP/1.1\r\nHost: x\r\n\r\n".encode())
        assert status_of(reply) == 404, path[:20]


def test_a_chunked_upload_is_accepted(server):
    image = png(100, 80)
    chunks = b"".join(
        b"%x\r\n%s\r\n" % (len(image[i : i + 1000]), image[i : i + 1000])
        for i in range(0, len(image), 1000)
    )
    reply = exchange(
        server,
        post("/api/documents?max_side=100", chunks + b"0\r\n\r\n", "Transfer-Encoding: chunked"),
    )
    assert status_of(reply) == 201, reply[-300:]
    assert body_of(reply)["width"] == 100


def test_the_413_for_a_body_over_the_limit_reaches_the_client(server):
    body = bytes(SMALL_BODY * 4)
    reply = exchange(server, post("/api/documents", body, f"Content-Length: {len(body)}"))
    assert status_of(reply) == 413 and body_of(reply)["error"] == "too_large"
    # Announced with Expect: 100-continue, it is answered before any of the body is sent.
    head = post("/api/documents", b"", f"Content-Length: {len(body)}", "Expect: 100-continue")
    reply = exchange(server, head)
    assert status_of(reply) == 413
    # A chunked body is counted as it arrives.
    chunked = b"".join(b"4000\r\n" + bytes(0x4000) + b"\r\n" for _ in range(8)) + b"0\r\n\r\n"
    reply = exchange(server, post("/api/documents", chunked, "Transfer-Encoding: chunked"))
    assert status_of(reply) == 413


def test_an_image_over_the_pixel_cap_is_refused_from_its_header(server):
    big = png(400, 400)  # 160,000 px > 40,000, and a few KB only
    reply = exchange(server, post("/api/documents", big, f"Content-Length: {len(big)}"))
    assert status_of(reply) == 413
    err = body_of(reply)
    assert err["error"] == "too_many_pixels" and "400x400" in err["message"]
    assert "\n" not in err["message"]
    image = png(100, 80)
    reply = exchange(
        server, post("/api/documents?max_side=99999", image, f"Content-Length: {len(image)}")
    )
    assert status_of(reply) == 400 and "max_side" in body_of(reply)["message"]


def test_an_upload_author_longer_than_a_name_is_refused_not_cut(server):
    image = png(100, 80)
    long_name = "a" * (NAME_CHARS + 1)
    reply = exchange(
        server, post(f"/api/documents?author={long_name}", image, f"Content-Length: {len(image)}")
    )
    assert status_of(reply) == 400
    assert f"at most {NAME_CHARS} characters" in body_of(reply)["message"]
    fits = "a" * NAME_CHARS
    reply = exchange(
        server, post(f"/api/documents?author={fits}", image, f"Content-Length: {len(image)}")
    )
    assert status_of(reply) == 201, reply[:200]


def test_a_decompression_bomb_is_refused_naming_its_declared_size(server):
    """Past Pillow's own bomb limit its open raises without a size; the 413 still names it."""
    bomb = png_header(50_000, 50_000)
    reply = exchange(server, post("/api/documents", bomb, f"Content-Length: {len(bomb)}"))
    assert status_of(reply) == 413
    err = body_of(reply)
    assert err["error"] == "too_many_pixels" and "50000x50000" in err["message"], err
    assert "2,500,000,000" in err["message"] and "\n" not in err["message"]


def test_a_slow_request_is_timed_out(server):
    t0 = time.monotonic()
    reply = exchange(server, b"GET / HTTP/1.1\r\nHost: x\r\n", timeout=20)  # headers never end
    assert status_of(reply) == 408
    body = bytes(SMALL_BODY)
    head = post("/api/documents", body, f"Content-Length: {len(body)}")
    reply = exchange(server, head, pause_after=len(head) - len(body) + 100)  # body stalls
    assert status_of(reply) == 408
    assert time.monotonic() - t0 < 15


def test_connections_beyond_the_per_address_cap_get_a_503(server):
    held = [socket.create_connection(("127.0.0.1", server.hub.port)) for _ in range(12)]
    try:
        time.sleep(0.2)
        reply = exchange(server, b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")
        assert status_of(reply) == 503 and body_of(reply)["error"] == "too_many_connections"
    finally:
        for s in held:
            s.close()
    time.sleep(0.5)
    assert status_of(exchange(server, b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")) == 200


def test_a_websocket_without_hello_is_closed_after_the_timeout(server):
    async def go():
        doc = await create_document(server.url, png(100, 80), title="t", max_side=100)
        ws = await connect(f"ws://127.0.0.1:{server.hub.port}/ws/{doc['doc_id']}")
        await ws.send('{"type":"ping"}')  # pings do not count as joining
        assert json.loads(await ws.recv())["type"] == "pong"
        err = json.loads(await asyncio.wait_for(ws.recv(), 10))
        assert err["code"] == "hello_timeout"
        with pytest.raises(ConnectionClosed):
            await asyncio.wait_for(ws.recv(), 10)
        assert ws.close_code == 4408
        # One that says hello in time stays.
        a = await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"])
        await asyncio.sleep(1.5)
        assert (await a.request({"type": "ping"}))["type"] == "pong"
        await a.close()

    run(go())


def test_a_hello_whose_check_outlasts_the_timeout_still_joins(server):
    store = server.hub.store
    check = store.check_token

    def slow_check(doc_id, token):
        time.sleep(1.5)  # longer than the server's hello_timeout of 1 s
        return check(doc_id, token)

    async def go():
        doc = await create_document(server.url, png(100, 80), title="t", max_side=100)
        store.check_token = slow_check
        try:
            c = await HubClient.connect(server.url, doc["doc_id"], doc["view_token"])
        finally:
            del store.check_token
        await asyncio.sleep(0.2)
        assert (await c.request({"type": "ping"}))["type"] == "pong"
        await c.close()

    run(go())


def test_a_document_takes_clients_up_to_its_cap(server):
    async def go():
        doc = await create_document(server.url, png(100, 80), title="t", max_side=100)
        joined = [
            await HubClient.connect(server.url, doc["doc_id"], doc["view_token"]) for _ in range(3)
        ]
        with pytest.raises(HubError) as err:
            await HubClient.connect(server.url, doc["doc_id"], doc["view_token"])
        assert err.value.code == "full"
        await joined.pop().close()
        await asyncio.sleep(0.2)
        joined.append(await HubClient.connect(server.url, doc["doc_id"], doc["view_token"]))
        for c in joined:
            await c.close()

    run(go())


def test_idle_documents_are_closed_and_reopen_with_their_events(server):
    async def go():
        docs = [
            await create_document(server.url, png(100, 80), title=f"d{i}", max_side=100)
            for i in range(3)
        ]
        for i, doc in enumerate(docs):
            async with await HubClient.connect(server.url, doc["doc_id"], doc["edit_token"]) as c:
                await c.submit("threshold.set", {"lambda": 0.1 * (i + 1)})
        await asyncio.sleep(0.2)  # the clients' departures reach the server
        hub = server.hub
        gone = server.call(lambda: hub.evict_idle(now=time.monotonic() + 3600))
        assert {d["doc_id"] for d in docs} <= set(gone)
        assert not set(server.call(lambda: list(hub.channels))) & set(gone)
        for i, doc in enumerate(docs):
            c = await HubClient.connect(server.url, doc["doc_id"], doc["view_token"])
            assert c.welcome["seq"] == 2
            assert c.welcome["state"]["lambda"] == pytest.approx(0.1 * (i + 1))
            await c.close()
            assert verify(server.store, doc["doc_id"]).head_seq == 2
        # A document somebody is connected to is never closed.
        a = await HubClient.connect(server.url, docs[0]["doc_id"], docs[0]["edit_token"])
        gone = server.call(lambda: hub.evict_idle(now=time.monotonic() + 3600))
        assert docs[0]["doc_id"] not in gone
        got = await a.submit("threshold.set", {"lambda": 0.9})
        assert got["event"]["seq"] == 3
        await a.close()

    run(go())


def test_upload_errors_are_one_line(server):
    async def go():
        with pytest.raises(HubError) as err:
            await create_document(server.url, b"not an image at all", title="t")
        assert err.value.code == "bad_request" and "\n" not in err.value.msg["message"]

    run(go())
