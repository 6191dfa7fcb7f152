"""The engine fingerprint the identity tests compare: digests of everything the engine computes
for one small ``skimage.data`` document and an editing session that uses every kind of State
event (λ changes, Split (Paint / Cut and, shift held, Freehand), Merge, Smooth, Freehand in both
modes, undo and redo, paint settings and an enhancement): the Base id, every State's hash, the
diffs and reports clients see, the SVG drawings (mean colours, gradients, outline, ink), the
stroke list and a snapshot round trip."""

from __future__ import annotations

import hashlib
import json

import numpy as np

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
    return session_fingerprint(prepare(small(name, max_side)), lam0)


def session_fingerprint(base, lam0: float) -> dict[str, str]:
    """:func:`fingerprint` of the session of :func:`events_for` on a given Base."""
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
