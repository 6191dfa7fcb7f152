"""Plot jobs in a log: started, progress at intervals, finished or stopped with the reason.

:class:`JobLog` is the small interface the streamer writes to. Two implementations:

* :class:`StoreJobLog` appends ``plot.started`` / ``plot.progress`` / ``plot.finished`` events
  to a document's log through :class:`events.store.Store` (plot events change no State, so each
  carries the document's current state hash);
* :class:`FileJobLog` writes the same payloads as JSON lines to a file, for stroke files that
  belong to no document.

Either one answers :meth:`JobLog.resume_point`: the first plan step not known finished, found
from the last progress event of a job. Event ids and job ids derive from the G-code's hash and
the log's contents, never from the clock.
"""

from __future__ import annotations

import abc
import hashlib
import json
import uuid
from pathlib import Path

from engine.errors import InputError


class JobNotFound(InputError):
    """No job of that id in the log."""


class JobLog(abc.ABC):
    """Where a plot's events go. Subclasses implement :meth:`_append` and :meth:`events`."""

    @abc.abstractmethod
    def events(self) -> list[dict]:
        """Every plot event, oldest first, as ``{"type": ..., "payload": {...}}``."""

    @abc.abstractmethod
    def _append(self, type_: str, payload: dict) -> None:
        """Store one plot event."""

    # ---- writing ----------------------------------------------------------------------

    def new_job_id(self, gcode_sha256: str) -> str:
        n = sum(
            1
            for e in self.events()
            if e["type"] == "plot.started" and e["payload"].get("gcode_sha256") == gcode_sha256
        )
        return f"plot-{gcode_sha256[:12]}-{n + 1}"

    def started(
        self,
        job_id: str,
        profile: str,
        total_lines: int,
        gcode_sha256: str,
        device: str = "",
        resume_from_line: int = 0,
        options: dict | None = None,
    ) -> None:
        self._append(
            "plot.started",
            {
                "job_id": job_id,
                "profile": profile,
                "total_lines": total_lines,
                "gcode_sha256": gcode_sha256,
                "device": device,
                "resume_from_line": resume_from_line,
                "options": options or {},
            },
        )

    def progress(self, job_id: str, line: int, stroke: int) -> None:
        self._append("plot.progress", {"job_id": job_id, "line": line, "stroke": stroke})

    def finished(self, job_id: str, status: str, reason: str = "") -> None:
        if status not in ("finished", "aborted", "error"):
            raise ValueError(f"bad job status {status!r}")
        self._append("plot.finished", {"job_id": job_id, "status": status, "reason": reason})

    # ---- reading ----------------------------------------------------------------------

    def job(self, job_id: str) -> list[dict]:
        """The events of one job, oldest first."""
        ev = [e for e in self.events() if e["payload"].get("job_id") == job_id]
        if not ev:
            raise JobNotFound(f"no plot job {job_id!r} in the log")
        return ev

    def jobs(self) -> list[str]:
        return [e["payload"]["job_id"] for e in self.events() if e["type"] == "plot.started"]

    def resume_point(self, job_id: str, step_last_lines: list[int]) -> int:
        """First plan step not known finished in ``job_id`` (a resumed job counts the steps
        before its start as finished).

        ``step_last_lines``: the last program line of every plan step. A progress event names the
        last acknowledged line of a finished step.
        """
        done = -1
        for e in self.job(job_id):
            if e["type"] == "plot.started":
                # a resumed job starts with everything before its first step done
                done = max(done, int(e["payload"].get("options", {}).get("start_step", 0)) - 1)
            if e["type"] == "plot.progress":
                line = e["payload"]["line"]
                # steps whose last line is at or before the acknowledged line
                k = _count_le(step_last_lines, line)
                done = max(done, k - 1)
        return done + 1


def _count_le(sorted_values: list[int], x: int) -> int:
    import bisect

    return bisect.bisect_right(sorted_values, x)


class FileJobLog(JobLog):
    """Plot events as JSON lines in ``path`` (appended, one event a line, flushed each time)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def events(self) -> list[dict]:
        if not self.path.exists():
            return []
        out = []
        for n, line in enumerate(self.path.read_text(encoding="utf-8").splitlines(), 1):
            if not line.strip():
                continue
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                raise InputError(f"{self.path.name}: line {n} is not JSON") from None
        return out

    def _append(self, type_: str, payload: dict) -> None:
        with self.path.open("a", encoding="utf-8") as f:
            f.write(json.dumps({"type": type_, "payload": payload}, sort_keys=True) + "\n")
            f.flush()


class StoreJobLog(JobLog):
    """Plot events in document ``doc_id`` of an :class:`events.store.Store`."""

    def __init__(self, store, doc_id: str, author: str = "plotter"):
        self.store = store
        self.doc_id = doc_id
        self.author = author

    def events(self) -> list[dict]:
        return [
            {"type": e.type, "payload": e.payload}
            for e in self.store.read(self.doc_id)
            if e.type.startswith("plot.")
        ]

    def _append(self, type_: str, payload: dict) -> None:
        head = self.store.head(self.doc_id)
        last = self.store.read(self.doc_id, head - 1, to_seq=head)
        state_hash = last[-1].state_hash
        # deterministic id: the document, its head and the event's content
        digest = hashlib.sha256(
            json.dumps([self.doc_id, head, type_, payload], sort_keys=True).encode()
        ).hexdigest()
        event_id = str(uuid.uuid5(uuid.NAMESPACE_URL, f"brushgraph:plot:{digest}"))
        self.store.append(
            self.doc_id,
            [{"type": type_, "payload": payload, "event_id": event_id, "author": self.author}],
            head,
            state_hashes=[state_hash],
        )
