"""The hub exports the drawing at any preset: ``GET /api/documents/<id>/svg?preset=NAME``."""

from __future__ import annotations

import asyncio
import json
import re

import pytest

from clients.python.client import HubError, create_document, download
from engine.presets import PRESETS
from tests.hub_support import ServerThread, astronaut_png, database_url


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with database_url("sqlite", tmp_path_factory.mktemp("hub")) as url, ServerThread(url) as s:
        yield s


def _fills(svg: str) -> int:
    return len(re.findall(r'<path[^>]* fill="(?:#|url)', svg))


def test_svg_export_at_each_preset_and_unknown_presets_refused(server):
    async def go():
        doc = await create_document(server.url, astronaut_png(), title="t", max_side=160)
        get = lambda **q: download(server.url, doc["doc_id"], "svg", doc["view_token"], **q)  # noqa: E731
        plain = (await get()).decode()
        got = {name: (await get(preset=name)).decode() for name in PRESETS}
        scale = json.loads(await download(server.url, doc["doc_id"], "detail", doc["view_token"]))
        with pytest.raises(HubError) as err:
            await get(preset="sketch")
        return plain, got, scale, err.value

    plain, got, scale, err = asyncio.run(asyncio.wait_for(go(), 120))
    # the document's own λ, drawn as each preset draws
    assert _fills(got["detailed"]) == _fills(plain)
    assert 'fill="url(#g' in got["detailed"] and 'fill="url(#g' not in plain
    # the photo drawing keeps the paths the Detail slider allows where it shows the
    # document's λ (0.5): the coarsest step whose λ is at most it
    step = next(i for i, lam in enumerate(scale["lambda"]) if lam <= 0.5)
    assert 0.8 * scale["paths"][step] <= _fills(got["photo"]) <= scale["paths"][step]
    assert 'fill="url(#g' in got["photo"]
    assert _fills(got["outline"]) == 0 and 'stroke="#000"' in got["outline"]
    assert 'stroke="#000"' in got["lineart"] and _fills(got["lineart"]) == 0
    assert err.code == "bad_preset" and "choose one of photo" in str(err)
