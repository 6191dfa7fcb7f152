"""The stroke list: what the painting engine produces, the renderer draws and ``devices/`` plots.

JSON format (``docs/strokes.md``)::

    {"format": "brushgraph-strokes", "version": 1, "width": W, "height": H,
     "background": [r, g, b],
     "strokes": [{"points": [[x, y], ...], "widths": [w, ...], "color": [r, g, b],
                  "layer": 0, "segment": 12}, ...]}

Points are the centre line in image pixels (x right, y down; pixel (i, j) covers
[j, j+1] x [i, i+1]); widths are the full brush width in px at each point; strokes are in
painting order and each starts at its widest end. Coordinates are rounded to 1/1000 px when a
stroke is made, so a list survives a JSON round trip bit for bit and hashes canonically.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from engine.errors import InputError

FORMAT = "brushgraph-strokes"
VERSION = 1
_DECIMALS = 3
# Points and widths beyond this many canvas sides (a small canvas counted as _MIN_SIDE px) are a
# damaged or hostile file, not a drawing: far past it a device's mm arithmetic overflows
# (1e308 px becomes inf mm). The floor keeps strokes a little off a tiny canvas readable.
_REACH = 100
_MIN_SIDE = 1000


def reach_px(width: float, height: float) -> float:
    """How far from the origin (px) a drawing of ``width`` x ``height`` px may place a point or
    make a width: 100 times its larger side, a side under 1000 px counted as 1000."""
    return float(_REACH * max(width, height, _MIN_SIDE))


@dataclass(frozen=True, eq=False)
class Stroke:
    """One brush stroke.

    points: (n, 2) float64 centre line (x, y) in px; widths: (n,) float64 full width in px;
    colour: (r, g, b) ints 0-255; layer: 0 for the first painting, +1 per enhancement;
    segment: id of the segment the stroke paints.
    """

    points: np.ndarray
    widths: np.ndarray
    colour: tuple[int, int, int]
    layer: int = 0
    segment: int = 0

    @classmethod
    def make(
        cls, points: np.ndarray, widths: np.ndarray, colour, layer: int = 0, segment: int = 0
    ) -> Stroke:
        """Build a stroke, rounding geometry to the stored precision (read-only arrays)."""
        p = np.round(np.asarray(points, dtype=np.float64).reshape(-1, 2), _DECIMALS) + 0.0
        w = np.round(np.asarray(widths, dtype=np.float64).reshape(-1), _DECIMALS) + 0.0
        if len(p) == 0 or len(p) != len(w):
            raise InputError(f"stroke needs as many widths as points, got {len(p)} and {len(w)}")
        p.flags.writeable = False
        w.flags.writeable = False
        rgb = tuple(int(np.clip(round(float(c)), 0, 255)) for c in colour)
        return cls(p, w, rgb, int(layer), int(segment))

    @classmethod
    def trusted(cls, points: np.ndarray, widths: np.ndarray, colour, layer: int, segment: int):
        """Build from arrays already rounded to the stored precision (the pipeline's fast path:
        tens of thousands per painting, so the frozen dataclass's checked ``__init__`` is skipped
        and the fields are set directly; arrays made read-only unless they are already)."""
        if points.flags.writeable:
            points.flags.writeable = False
        if widths.flags.writeable:
            widths.flags.writeable = False
        obj = object.__new__(cls)
        obj.__dict__.update(
            points=points, widths=widths, colour=colour, layer=layer, segment=segment
        )
        return obj

    def to_json(self) -> dict[str, Any]:
        return {
            "points": self.points.tolist(),
            "widths": self.widths.tolist(),
            "color": list(self.colour),
            "layer": self.layer,
            "segment": self.segment,
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Stroke):
            return NotImplemented
        return (
            np.array_equal(self.points, other.points)
            and np.array_equal(self.widths, other.widths)
            and self.colour == other.colour
            and self.layer == other.layer
            and self.segment == other.segment
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=True)
class StrokeList:
    """Strokes in painting order on a ``width`` x ``height`` px canvas of colour ``background``."""

    width: int
    height: int
    background: tuple[int, int, int]
    strokes: tuple[Stroke, ...]

    def __len__(self) -> int:
        return len(self.strokes)

    def __iter__(self):
        return iter(self.strokes)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "version": VERSION,
            "width": self.width,
            "height": self.height,
            "background": list(self.background),
            "strokes": [s.to_json() for s in self.strokes],
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> StrokeList:
        """Parse the JSON format (the one reader: ``devices.strokes`` uses it too).

        ``background`` may be left out (white paper), and so may a stroke's ``widths`` (1 px
        each), ``layer`` (0) and ``segment`` (-1, none); anything else missing, mistyped, out of
        range or unknown raises InputError naming the field, e.g. ``strokes[3].color``.
        """
        if not isinstance(d, dict):
            raise InputError("stroke list must be a JSON object")
        if d.get("format") != FORMAT:
            raise InputError(f"stroke list: format must be {FORMAT!r}, got {d.get('format')!r}")
        if d.get("version") != VERSION:
            raise InputError(
                f"unsupported stroke list version {d.get('version')!r} (this reader knows "
                f"{VERSION})"
            )
        w, h = _size(d, "width"), _size(d, "height")
        bg = _rgb(d.get("background", [255, 255, 255]), "background")
        raw = d.get("strokes")
        if not isinstance(raw, list):
            raise InputError("stroke list: strokes must be a list")
        reach = reach_px(w, h)
        return cls(w, h, bg, tuple(_stroke(s, f"strokes[{i}]", reach) for i, s in enumerate(raw)))

    def canonical_bytes(self) -> bytes:
        """Compact sorted-key JSON: equal lists give equal bytes."""
        return json.dumps(self.to_json(), sort_keys=True, separators=(",", ":")).encode()


def stroke_list_hash(strokes: StrokeList) -> str:
    """sha256 hex digest of the canonical bytes (for the document's state hash)."""
    return hashlib.sha256(strokes.canonical_bytes()).hexdigest()


def _stroke(s: Any, where: str, reach: float) -> Stroke:
    """One stroke of a list; ``reach`` (px) bounds |x|, |y| and the widths."""
    if not isinstance(s, dict):
        raise InputError(f"stroke list: {where} must be an object")
    unknown = set(s) - {"points", "widths", "color", "layer", "segment"}
    if unknown:
        raise InputError(f"stroke list: {where} has unknown field {sorted(unknown)[0]!r}")
    pts = _numbers(s.get("points"), f"{where}.points", "a non-empty list of [x, y] pairs")
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
        raise InputError(f"stroke list: {where}.points must be a non-empty list of [x, y] pairs")
    if not np.isfinite(pts).all():
        raise InputError(
            f"stroke list: {where}.points must hold finite numbers (found a non-finite one or null)"
        )
    if (np.abs(pts) > reach).any():
        raise InputError(
            f"stroke list: {where}.points must have coordinates within ±{reach:g} px"
            f" ({_REACH} x the canvas's larger side or {_MIN_SIDE} px), found"
            f" {_short(float(np.abs(pts).max()))}"
        )
    wid = _numbers(s.get("widths", [1.0] * len(pts)), f"{where}.widths", "a list of numbers")
    if wid.shape != (len(pts),):
        raise InputError(
            f"stroke list: {where}.widths must have one number per point ({len(pts)}), got "
            f"shape {wid.shape}"
        )
    if not np.isfinite(wid).all() or (wid < 0).any():
        raise InputError(f"stroke list: {where}.widths must be finite and non-negative")
    if (wid > reach).any():
        raise InputError(
            f"stroke list: {where}.widths must be at most {reach:g} px ({_REACH} x the canvas's"
            f" larger side or {_MIN_SIDE} px), found {_short(float(wid.max()))}"
        )
    colour = _rgb(s.get("color"), f"{where}.color")
    layer = _int(s, "layer", 0, where, default=0)
    return Stroke.make(pts, wid, colour, layer, _int(s, "segment", None, where, default=-1))


def _numbers(v: Any, name: str, what: str) -> np.ndarray:
    """A JSON list of numbers (or of number pairs) as float64."""
    try:
        return np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"stroke list: {name} must be {what}, got {_short(v)}") from None


def _short(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


def _size(d: dict, key: str) -> int:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise InputError(
            f"stroke list: {key} must be a positive number of pixels (an integer), got {v!r}"
        )
    return v


def _int(d: dict, key: str, lo: int | None, where: str = "", default: int | None = None) -> int:
    v = d.get(key, default)
    name = f"{where}.{key}" if where else key
    if isinstance(v, bool) or not isinstance(v, int) or (lo is not None and v < lo):
        bound = f" >= {lo}" if lo is not None else ""
        raise InputError(f"stroke list: {name} must be an integer{bound}, got {v!r}")
    return v


def _rgb(v: Any, name: str) -> tuple[int, int, int]:
    ok = isinstance(v, list | tuple) and len(v) == 3
    ok = ok and all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255 for c in v)
    if not ok:
        raise InputError(f"stroke list: {name} must be three integers 0-255, got {_short(v)}")
    return (int(v[0]), int(v[1]), int(v[2]))
