"""Strokes as flat arrays while the pipeline works on them (tens of thousands per painting).

A :class:`Flat` holds what a list of :class:`~engine.painting.strokes.Stroke` holds, one
stroke after another, so the steps after stroke building (gap covering, leftovers, colours,
pruning) work on whole arrays; Stroke objects are made once, at the end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.painting.strokes import Stroke


@dataclass
class Flat:
    """points (N, 2) and widths (N,) float64 of every stroke, stroke i at
    ``offsets[i]:offsets[i + 1]`` (offsets (S + 1,) int64); colour (S, 3), layer (S,) and
    segment (S,) int64. Geometry is rounded to the stored precision, as in a Stroke."""

    points: np.ndarray
    widths: np.ndarray
    offsets: np.ndarray
    colour: np.ndarray
    layer: np.ndarray
    segment: np.ndarray

    def __len__(self) -> int:
        return len(self.offsets) - 1

    @classmethod
    def empty(cls) -> Flat:
        z = np.zeros(0, np.int64)
        return cls(
            np.zeros((0, 2)), np.zeros(0), np.zeros(1, np.int64), np.zeros((0, 3), np.int64), z, z
        )

    @classmethod
    def from_strokes(cls, strokes: list[Stroke] | tuple[Stroke, ...]) -> Flat:
        if not strokes:
            return cls.empty()
        n_pts = np.array([len(s.points) for s in strokes], np.int64)
        return cls(
            np.concatenate([s.points for s in strokes]),
            np.concatenate([s.widths for s in strokes]),
            np.concatenate([[0], np.cumsum(n_pts)]).astype(np.int64),
            np.array([s.colour for s in strokes], np.int64).reshape(-1, 3),
            np.array([s.layer for s in strokes], np.int64),
            np.array([s.segment for s in strokes], np.int64),
        )

    def to_strokes(self) -> list[Stroke]:
        """Stroke objects (their arrays are read-only views of this one's)."""
        pts, wid = self.points.copy(), self.widths.copy()
        pts.flags.writeable = False
        wid.flags.writeable = False
        off = self.offsets.tolist()
        rgb = [tuple(c) for c in self.colour.tolist()]
        layer, seg = self.layer.tolist(), self.segment.tolist()
        return [
            Stroke.trusted(
                pts[off[i] : off[i + 1]], wid[off[i] : off[i + 1]], rgb[i], layer[i], seg[i]
            )
            for i in range(len(self))
        ]

    def take(self, idx: np.ndarray) -> Flat:
        """The strokes ``idx`` (indices, in the order given)."""
        idx = np.asarray(idx, np.int64)
        counts = np.diff(self.offsets)[idx]
        off = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        sid = np.repeat(np.arange(len(idx)), counts)
        src = self.offsets[idx][sid] + np.arange(int(off[-1])) - off[:-1][sid]
        return Flat(
            self.points[src], self.widths[src], off, self.colour[idx], self.layer[idx],
            self.segment[idx],
        )  # fmt: skip

    def then(self, other: Flat) -> Flat:
        """These strokes, then ``other``'s."""
        return Flat(
            np.concatenate([self.points, other.points]),
            np.concatenate([self.widths, other.widths]),
            np.concatenate([self.offsets[:-1], other.offsets + self.offsets[-1]]),
            np.concatenate([self.colour, other.colour]),
            np.concatenate([self.layer, other.layer]),
            np.concatenate([self.segment, other.segment]),
        )
