"""The painting's strokes, the built-in edge map and the colour hierarchy stay the same bit for
bit across refactors of their code (the companion of ``test_engine_identity``, whose documents
cover the brushes, the State and its SVG).

The digests are golden values on purpose: computed with the engine as it stood before
``engine/painting/_kernels.py``, ``engine/edges.py`` and ``engine/brushes/topology.py`` were split
(commit 0c54153). A change meant to change results updates them and says so in its commit.
"""

from __future__ import annotations

import hashlib

import cv2
import numpy as np
import pytest
import skimage.data

from engine import edges
from engine.hierarchy import build_hierarchy
from engine.painting import PaintConfig, enhance, paint, stroke_list_hash, strokes_svg


def _digest(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    tagged = a.tobytes() + str(a.dtype).encode() + str(a.shape).encode()
    return hashlib.sha1(tagged).hexdigest()[:16]


def _image(name: str, side: int) -> np.ndarray:
    img = getattr(skimage.data, name)()
    s = side / max(img.shape[:2])
    return cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)


PAINTINGS = [
    (
        "chelsea",
        256,
        48,
        1453,
        "fa73f3a9a793e685067719aefa3f36dc5d310507a1e0bf6c42572fe3e6a51021",
        "043b3181816ee239",
        "76220366dc9c96ff22908777d5a250c3c079471398c040af257bce0996d768e7",
    ),
    (
        "astronaut",
        200,
        12,
        754,
        "61481c92709563e7e55b0817855fa5e3f7b4b0e235a4c9811b656bfc5c05c810",
        "fd988d7fb8425d5b",
        "06b9fd0917a1b838198826f6bcf9f9473c97640caad4638c5e43c2494b9b1457",
    ),
]


@pytest.mark.parametrize(
    ("name", "side", "levels", "count", "strokes", "svg", "enhanced"),
    PAINTINGS,
    ids=[p[0] for p in PAINTINGS],
)
def test_a_painting_is_unchanged(name, side, levels, count, strokes, svg, enhanced):
    img = _image(name, side)
    cfg = PaintConfig(levels=levels)
    made = paint(img, cfg)
    assert (len(made.strokes), stroke_list_hash(made)) == (count, strokes)
    assert hashlib.sha1(strokes_svg(made, cfg).encode()).hexdigest()[:16] == svg
    mask = np.zeros(img.shape[:2], bool)
    mask[10:60, 20:90] = True
    assert stroke_list_hash(enhance(img, made, mask, 100, cfg)) == enhanced


def test_the_builtin_edge_map_is_unchanged():
    img = _image("chelsea", 256)
    found = edges.oriented_edges(img)
    assert [_digest(found.strength), _digest(found.normal), _digest(found.minor)] == [
        "9f4edefbf2a8c096",
        "d845023de7ff82b3",
        "58d095fd14ca2ea6",
    ]
    assert _digest(edges.thin(found.strength, found.normal)) == "3c7469e306ccf4df"
    assert _digest(edges.thin(found.strength)) == "293fba9f70a0e1fd"
    forms = edges.cue_scale_tensors(img)
    assert [_digest(np.stack(f)) for f in forms["texture"]] == [
        "bd55a6f1e1533459",
        "ab47c0b2291e1df4",
        "1a296417b69e4772",
    ]
    assert _digest(np.stack(edges.combine_cue_forms(forms))) == "69e2ca4627f6f450"


@pytest.mark.parametrize(
    ("min_area", "n_leaves", "digest"),
    [(0, 2134, "797d58decf6d78da"), (40, 261, "d83cf67fe4c26915")],
)
def test_the_colour_hierarchy_is_unchanged(min_area, n_leaves, digest):
    img = cv2.resize(skimage.data.coffee(), (200, 140), interpolation=cv2.INTER_AREA)
    h = build_hierarchy(edges.oriented_edges(img).strength, image=img, min_area=min_area)
    labels_and_strengths = h.labels.tobytes() + h.pair_strength.tobytes()
    assert (h.n_leaves, hashlib.sha1(labels_and_strengths).hexdigest()[:16]) == (n_leaves, digest)
