"""The engine's outputs stay the same bit for bit across refactors of its code.

The digests below are golden values on purpose: they were computed with the engine as it stood
before ``engine/document.py`` was split into ``engine.core`` (commit 6385937), and this test's
only job is to show that a change meant to move or tidy the code leaves every result unchanged.
A change that is meant to change results (a new rule, a new ``ENGINE_VERSION``) updates them and
says so in its commit.

Each document is a small ``skimage.data`` image with an event sequence that uses every kind of
State event: λ changes, Split (Paint / Cut and, shift held, Freehand), Merge, Smooth, Freehand
in both modes, undo and redo, paint settings and an enhancement. The fingerprint covers the
Base id, every State's hash, the diffs and reports clients see, the SVG drawings (mean colours,
gradients, outline, ink), the stroke list and a snapshot round trip.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from engine.core import (
    apply_event,
    base_from_bytes,
    base_to_bytes,
    initial_state,
    prepare,
    render_svg,
    state_from_bytes,
    state_hash,
    state_to_bytes,
    stroke_list,
    unpack_snapshot,
)
from tests.conftest import small


def _sha1(data: bytes | str) -> str:
    return hashlib.sha1(data.encode() if isinstance(data, str) else data).hexdigest()


def _json(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def events_for(shape: tuple[int, int], lam0: float) -> list[tuple[str, dict]]:
    """A session on an (H, W) image: points as fractions of its sides, area coordinates."""
    h, w = shape

    def pts(*fractions: tuple[float, float]) -> list[list[float]]:
        return [[round(fx * w, 2), round(fy * h, 2)] for fx, fy in fractions]

    line = pts(*[(x / 20, 0.55) for x in range(21)])
    return [
        ("threshold.set", {"lambda": lam0}),
        ("split.stroke", {"points": pts((0.1, 0.3), (0.5, 0.35), (0.9, 0.3)), "radius": 8}),
        ("merge.stroke", {"points": pts((0.4, 0.6), (0.6, 0.7)), "radius": 6}),
        (
            "freehand.stroke",
            {"points": pts((0.0, 0.5), (0.5, 0.52), (1.0, 0.5)), "radius": 8, "mode": "snap"},
        ),
        (
            "freehand.stroke",
            {"points": pts((0.5, 0.0), (0.55, 0.5), (0.45, 1.0)), "radius": 8, "mode": "manual"},
        ),
        ("smooth.stroke", {"points": line, "radius": 5}),
        ("threshold.set", {"lambda": 0.6}),
        ("undo", {}),
        ("redo", {}),
        ("undo", {}),
        (
            "split.stroke",
            {"points": pts((0.2, 0.8), (0.8, 0.2)), "radius": 6, "shift": True},
        ),
        ("threshold.set", {"lambda": lam0 / 2}),
        ("redo", {}),
        ("paint.configured", {"config": {"levels": 6, "source": "regions"}}),
        (
            "paint.enhanced",
            {"mask_points": pts((0.3, 0.3), (0.6, 0.4)), "radius": 10.0, "levels": 12},
        ),
        ("merge.stroke", {"points": pts((0.2, 0.2), (0.3, 0.25)), "radius": 10}),
        ("undo", {}),
    ]


def fingerprint(name: str, max_side: int, lam0: float) -> dict[str, str]:
    """Digests of everything the engine computes for one document and its session."""
    base = prepare(small(name, max_side))
    state = initial_state(base)
    hashes, diffs, reports, middle = [], [], [], None
    for i, (kind, payload) in enumerate(events_for(base.shape, lam0)):
        state, diff, report = apply_event(base, state, kind, payload, f"event-{i}")
        hashes.append(state_hash(state))
        diffs.append(diff)
        reports.append(report)
        if kind == "smooth.stroke":
            middle = state
    snapshot = state_to_bytes(state)
    header, arrays = unpack_snapshot(snapshot)
    restored = state_from_bytes(base, snapshot)
    assert state_hash(restored) == state_hash(state)
    assert len(restored.undo_stack) == len(state.undo_stack)
    copy = base_from_bytes(base_to_bytes(base))
    replayed = initial_state(copy)
    for i, (kind, payload) in enumerate(events_for(copy.shape, lam0)):
        replayed = apply_event(copy, replayed, kind, payload, f"event-{i}", with_diff=False)[0]
    assert state_hash(replayed) == hashes[-1]
    arrays_digest = hashlib.sha1()
    for key in sorted(arrays):
        arrays_digest.update(key.encode() + np.ascontiguousarray(arrays[key]).tobytes())
    return {
        "base_id": base.base_id,
        "states": _sha1(_json(hashes)),
        "final": hashes[-1],
        "diffs": _sha1(_json(diffs)),
        "reports": _sha1(_json(reports)),
        "svg_middle": _sha1(render_svg(base, middle)),
        "svg": _sha1(render_svg(base, state)),
        "svg_gradients": _sha1(render_svg(base, state, gradients=True)),
        "svg_outline": _sha1(render_svg(base, state, outline=True)),
        "svg_ink": _sha1(render_svg(base, state, palette="ink")),
        "strokes": _sha1(_json(stroke_list(base, state).to_json())),
        "snapshot": _sha1(_json(header) + arrays_digest.hexdigest()),
    }


DOCS = [
    # name, max side, first λ, digests
    (
        "coffee",
        128,
        0.3,
        {
            "base_id": "47030b5695eff6c0c9b8104f46cac146dc2af130f992d58aee147932c08e7467",
            "states": "7d1d50c9228272ef5871fcfe213bcda86b532c97",
            "final": "fae3f8ca6d5d6d64b4c2954ea02dc2e91ad11b99e3b5ae1fd0f37e8d1c4155bd",
            "diffs": "9df6efcf7538b3039b93b0286fe5230321eff24f",
            "reports": "84bfdb844e913f71dfd094802c95e1977bbeac29",
            "svg_middle": "012aeb34cb8e64abe218d631ecad0895902284da",
            "svg": "0019b48e038cd0c39b1470b7a38505175b733035",
            "svg_gradients": "84726d586175dc1049dbe06b273b66681b136d61",
            "svg_outline": "b0c699c3eed3216ed9b1a6d64ace916bc7c69820",
            "svg_ink": "a30782a0443029e031b1d5ce09a1691d0dd3b6fa",
            "strokes": "7cc21dd00f9245aaf1f34323027749e655294b2d",
            "snapshot": "709f334f267c8fd995b21c7f8ca336e440fa72d5",
        },
    ),
    (
        "astronaut",
        128,
        0.45,
        {
            "base_id": "cdf72837e24bc7ea27d1c23145313475f6e4982a3670f593f0fecbd07a8fe77e",
            "states": "ee1d899e8677c011c3bf2f82dbca3325f852a409",
            "final": "b550705e23f4518d58ba91b7431062841f31b4b829a9a0919e17300e9025f8bb",
            "diffs": "ffccff8edb3e35bce6609169c41c9ffdaae024fb",
            "reports": "d8567a8f6246af5cda62dc6954b4505c4f1c58bf",
            "svg_middle": "b02929f417277079a8d6a917ee01411d26091ddb",
            "svg": "d8f36dfe53dc1ff82bfc1e92f6e6df529a43450b",
            "svg_gradients": "92ccba938683a53304c5ce4819d168827eb80777",
            "svg_outline": "cad8e7b3d1fc7c90d167846b61313590b03f14c1",
            "svg_ink": "190e827a9198db42f64ec71ce81889998613975b",
            "strokes": "883664e5cf3525472813470585d9f3ca3dbd563e",
            "snapshot": "711e42934eb6488d793a918a4dec80e23f6602ef",
        },
    ),
    (
        "camera",
        112,
        0.2,
        {
            "base_id": "850248f1d7efeba6c6a54ff4ea87033f8d27aaaa6c265dc01ce0cefdbcdfe92c",
            "states": "715871afa9c51c7f6ce8742a36fa751f6de5a8d9",
            "final": "ed91dfed032edf0db64596efc845d5779524f8765f616b60223d828dc43aaf27",
            "diffs": "a1291bf4415bc2fc56d0560bf2d051b282e29653",
            "reports": "6b4f7e05d2184326d5c074a59226304631d9df76",
            "svg_middle": "b82b5fac8fdc1afeb06b2a33a47ab7bd8b20d60c",
            "svg": "c1dab70c795a5eb5ffbaca614d9cc80efae4c632",
            "svg_gradients": "d1beb525f1c09ff3e38230b2ebcd268e825c0e0a",
            "svg_outline": "38c3c506b21dda4abf1b3f6090b74daf19f49fcd",
            "svg_ink": "331ee085b43157867311fb83938c6e2c980a1066",
            "strokes": "29250b886b9207dff64f313a61c2ef70347229c8",
            "snapshot": "5b975cc5cba35fe871e19091ee90e644566e070c",
        },
    ),
]


@pytest.mark.parametrize(("name", "max_side", "lam0", "expected"), DOCS, ids=[d[0] for d in DOCS])
def test_engine_outputs_are_unchanged(name, max_side, lam0, expected):
    assert fingerprint(name, max_side, lam0) == expected
