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


@dataclass(frozen=True, eq=False)
class Stroke:
    """One brush stroke.

    points: (n, 2) float64 centre line (x, y) in px; widths: (n,) float64 full width in px;
    color: (r, g, b) ints 0-255; layer: 0 for the first painting, +1 per enhancement;
    segment: id of the segment the stroke paints.
    """

    points: np.ndarray
    widths: np.ndarray
    color: tuple[int, int, int]
    layer: int = 0
    segment: int = 0

    @classmethod
    def make(
        cls, points: np.ndarray, widths: np.ndarray, color, layer: int = 0, segment: int = 0
    ) -> Stroke:
        """Build a stroke, rounding geometry to the stored precision (read-only arrays)."""
        p = np.round(np.asarray(points, dtype=np.float64).reshape(-1, 2), _DECIMALS) + 0.0
        w = np.round(np.asarray(widths, dtype=np.float64).reshape(-1), _DECIMALS) + 0.0
        if len(p) == 0 or len(p) != len(w):
            raise InputError(f"stroke needs as many widths as points, got {len(p)} and {len(w)}")
        p.flags.writeable = False
        w.flags.writeable = False
        rgb = tuple(int(np.clip(round(float(c)), 0, 255)) for c in color)
        return cls(p, w, rgb, int(layer), int(segment))

    @classmethod
    def trusted(cls, points: np.ndarray, widths: np.ndarray, color, layer: int, segment: int):
        """Build from arrays already rounded to the stored precision (the pipeline's fast path)."""
        points.flags.writeable = False
        widths.flags.writeable = False
        return cls(points, widths, color, layer, segment)

    def to_json(self) -> dict[str, Any]:
        return {
            "points": self.points.tolist(),
            "widths": self.widths.tolist(),
            "color": list(self.color),
            "layer": self.layer,
            "segment": self.segment,
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Stroke):
            return NotImplemented
        return (
            np.array_equal(self.points, other.points)
            and np.array_equal(self.widths, other.widths)
            and self.color == other.color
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
        """Parse the JSON format; raises InputError naming what is wrong."""
        if not isinstance(d, dict):
            raise InputError("stroke list must be a JSON object")
        if d.get("format") != FORMAT:
            raise InputError(f"stroke list: format must be {FORMAT!r}, got {d.get('format')!r}")
        if d.get("version") != VERSION:
            raise InputError(f"stroke list: unsupported version {d.get('version')!r}")
        w, h = _int(d, "width", 1), _int(d, "height", 1)
        bg = _rgb(d.get("background"), "background")
        raw = d.get("strokes")
        if not isinstance(raw, list):
            raise InputError("stroke list: strokes must be a list")
        strokes = []
        for i, s in enumerate(raw):
            where = f"strokes[{i}]"
            if not isinstance(s, dict):
                raise InputError(f"stroke list: {where} must be an object")
            unknown = set(s) - {"points", "widths", "color", "layer", "segment"}
            if unknown:
                raise InputError(f"stroke list: {where} has unknown field {sorted(unknown)[0]!r}")
            try:
                pts = np.asarray(s["points"], dtype=np.float64)
                wid = np.asarray(s["widths"], dtype=np.float64)
            except (KeyError, TypeError, ValueError):
                raise InputError(f"stroke list: {where} needs numeric points and widths") from None
            if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
                raise InputError(f"stroke list: {where}.points must be a list of [x, y]")
            if wid.shape != (pts.shape[0],):
                raise InputError(f"stroke list: {where}.widths must have one width per point")
            if not (np.isfinite(pts).all() and np.isfinite(wid).all()) or (wid < 0).any():
                raise InputError(f"stroke list: {where} has non-finite or negative values")
            strokes.append(
                Stroke.make(
                    pts,
                    wid,
                    _rgb(s.get("color"), f"{where}.color"),
                    _int(s, "layer", 0, where),
                    _int(s, "segment", None, where),
                )
            )
        return cls(w, h, bg, tuple(strokes))

    def canonical_bytes(self) -> bytes:
        """Compact sorted-key JSON: equal lists give equal bytes."""
        return json.dumps(self.to_json(), sort_keys=True, separators=(",", ":")).encode()


def stroke_list_hash(strokes: StrokeList) -> str:
    """sha256 hex digest of the canonical bytes (for the document's state hash)."""
    return hashlib.sha256(strokes.canonical_bytes()).hexdigest()


def _int(d: dict, key: str, lo: int | None, where: str = "") -> int:
    v = d.get(key)
    name = f"{where}.{key}" if where else key
    if isinstance(v, bool) or not isinstance(v, int) or (lo is not None and v < lo):
        bound = f" >= {lo}" if lo is not None else ""
        raise InputError(f"stroke list: {name} must be an integer{bound}, got {v!r}")
    return v


def _rgb(v: Any, name: str) -> tuple[int, int, int]:
    ok = isinstance(v, list | tuple) and len(v) == 3
    ok = ok and all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255 for c in v)
    if not ok:
        raise InputError(f"stroke list: {name} must be [r, g, b] integers 0-255, got {v!r}")
    return (int(v[0]), int(v[1]), int(v[2]))
