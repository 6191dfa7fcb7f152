"""What a hub client knows of a document: the Base's edge geometry (:class:`BaseGeometry`, sent
once per base id) and its mirror of the document State (:class:`MirrorState`), decoded from the
hub's ``welcome`` and ``resync`` messages and kept up to date by folding in each ``event``
diff (``docs/protocol.md``). Only numpy: no I/O here."""

from __future__ import annotations

import base64
from dataclasses import dataclass, field

import numpy as np


@dataclass
class BaseGeometry:
    """The Base's edge geometry as sent once per base id (cache it across connections)."""

    base_id: str
    width: int
    height: int
    offsets: np.ndarray  # (E + 1,) int32
    points: np.ndarray  # (P, 2) uint16 pixel corners (x, y)
    strength: np.ndarray  # (E,) float32

    @classmethod
    def decode(cls, d: dict) -> BaseGeometry:
        pts = np.frombuffer(base64.b64decode(d["points"]), dtype="<u2").reshape(-1, 2)
        return cls(
            d["base_id"],
            d["width"],
            d["height"],
            np.frombuffer(base64.b64decode(d["offsets"]), dtype="<i4"),
            pts,
            np.frombuffer(base64.b64decode(d["strength"]), dtype="<f4"),
        )

    @property
    def n_edges(self) -> int:
        return int(self.offsets.shape[0] - 1)

    def edge_points(self, k: int) -> np.ndarray:
        return self.points[self.offsets[k] : self.offsets[k + 1]]


@dataclass
class MirrorState:
    """What this client believes the document State is, after ``seq``."""

    seq: int
    state_hash: str
    lam: float
    visible: np.ndarray  # (E,) bool
    forced: dict[int, int] = field(default_factory=dict)
    geometry: dict[int, list[float]] = field(default_factory=dict)
    regions: int = 0
    #: Edges appended by Freehand insertions (``encode_added`` form), None while there are none.
    added: dict | None = None

    @classmethod
    def decode(cls, d: dict, n_edges: int) -> MirrorState:
        n = d.get("n_edges", n_edges)
        bits = np.frombuffer(base64.b64decode(d["visible"]), dtype=np.uint8)
        visible = np.unpackbits(bits, bitorder="little")[:n].astype(bool)
        return cls(
            seq=d["seq"],
            state_hash=d["state_hash"],
            lam=d["lambda"],
            visible=visible,
            forced={int(k): int(m) for k, m in d["forced"]},
            geometry={int(k): v for k, v in d["geometry"].items()},
            regions=d.get("regions", 0),
            added=d.get("added"),
        )

    def _resize(self, n: int) -> None:
        if n > self.visible.shape[0]:
            self.visible = np.concatenate([self.visible, np.zeros(n - self.visible.shape[0], bool)])
        elif n < self.visible.shape[0]:
            self.visible = self.visible[:n].copy()
            self.forced = {k: m for k, m in self.forced.items() if k < n}

    def apply(self, msg: dict) -> None:
        """Fold one ``event`` broadcast in; raises if it is not the next seq."""
        seq = msg["event"]["seq"]
        if seq != self.seq + 1:
            raise RuntimeError(f"event seq {seq} after {self.seq}: a gap or a repeat")
        diff = msg.get("diff")
        if diff:
            self.lam = diff.get("lambda", self.lam)
            n = diff.get("n_edges", self.visible.shape[0])
            self._resize(max(n, self.visible.shape[0]))  # edges an undo removes are "hidden"
            if "added" in diff:
                self.added = diff["added"]
            self.visible[np.asarray(diff.get("shown", []), dtype=np.int64)] = True
            self.visible[np.asarray(diff.get("hidden", []), dtype=np.int64)] = False
            for k, m in diff.get("forced", []):
                if m:
                    self.forced[int(k)] = int(m)
                else:
                    self.forced.pop(int(k), None)
            for k, g in diff.get("geometry", {}).items():
                if g is None:
                    self.geometry.pop(int(k), None)
                else:
                    self.geometry[int(k)] = g
            self.regions = diff.get("regions_after", self.regions)
            self._resize(n)
        self.state_hash = msg["event"]["state_hash"]
        self.seq = seq
