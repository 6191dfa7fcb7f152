"""The thin I/O layer: a machine's run over a pyserial port, one loop for every dialect.

``serial_for_url`` opens device paths (``/dev/ttyUSB0``), ``socket://host:port`` and the
simulator's pty alike. :func:`drive` only moves bytes between the port and a sans-I/O run
(:class:`~devices.run.PlotRun` for GRBL, the EBB and Dobot runs): everything the protocol
decides lives in the protocol cores and runs. Progress goes to a callback and, at most every
``progress_interval`` seconds, to the job log. :func:`stream` is GRBL's; :func:`streamer`
makes the EBB's and the Dobot's.
"""

from __future__ import annotations

import hashlib
import os
import sys
import threading
import time
from collections.abc import Callable

import serial

from devices.gcode import Program
from devices.jobs import JobLog
from devices.plan import Plan
from devices.run import Finished, LinkRun, Notice, Paused, PlotRun, Progress
from engine.errors import BrushgraphError


class PortError(BrushgraphError):
    """The serial port cannot be opened, or the board does not answer its hello in time."""


class Controls:
    """Thread-safe pause / resume / abort requests for a running stream (signals, UIs, tests)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._requests: list[tuple[str, str]] = []

    def pause(self):
        self._push("pause", "")

    def resume(self):
        self._push("resume", "")

    def abort(self, reason: str = "aborted by the user"):
        self._push("abort", reason)

    def _push(self, what, arg):
        with self._lock:
            self._requests.append((what, arg))

    def take(self) -> list[tuple[str, str]]:
        with self._lock:
            r, self._requests = self._requests, []
        return r


def gcode_sha256(program: Program) -> str:
    return hashlib.sha256(("\n".join(program.lines) + "\n").encode()).hexdigest()


def job_id_for(log: JobLog | None, sha: str, job_id: str | None) -> str:
    """The job's id: the one given, a new one from the log, or one named after the program."""
    if log is not None and job_id is None:
        job_id = log.new_job_id(sha)
    return job_id or f"plot-{sha[:12]}"


def open_port(port: str, baud: int):
    """The serial port (device path, ``socket://``, pty) as pyserial opens it; a port that
    cannot be opened is a :class:`PortError` naming it."""
    try:
        return serial.serial_for_url(port, baudrate=baud, timeout=0.002, write_timeout=5)
    except (serial.SerialException, OSError, ValueError) as exc:
        # pyserial wraps the OSError's text in its own ("could not open port P: [Errno 2] ...
        # 'P'"), which names the port three times; its errno says the same once.
        code = exc.errno if isinstance(exc, OSError) else (exc.args or [None])[0]
        reason = os.strerror(code) if isinstance(code, int) and code > 0 else str(exc)
        raise PortError(f"cannot open {port}: {reason}") from None


def progress_bar(p: Progress, width: int = 30) -> str:
    frac = (p.step + 1) / max(p.steps, 1)
    filled = int(round(frac * width))
    bar = "#" * filled + "." * (width - filled)
    return f"\rplot [{bar}] {100 * frac:5.1f}% step {p.step + 1}/{p.steps}"


def pen_change_prompt(plan: Plan, pen: int) -> str:
    """What the operator reads when the machine holds for a pen change."""
    p = plan.profile
    if 0 <= pen < len(p.pens):
        r, g, b = p.pens[pen].colour
        what = f"pen {pen + 1} ({p.pens[pen].width:g} mm, ink {r} {g} {b})"
    else:
        what = f"pen {pen + 1}"
    return (
        f"\npen change: put in {what}, then resume (kill -USR2 {os.getpid()}); "
        "the machine holds at the origin"
    )


def apply_controls(run, controls: Controls | None) -> None:
    """Hand pending pause / resume / abort requests to a run (a PlotRun or any run with the
    same three methods)."""
    if controls is None:
        return
    for what, arg in controls.take():
        if what == "pause":
            run.pause()
        elif what == "resume":
            run.resume()
        else:
            run.abort(arg)


def exchange(run, ser, now: float) -> None:
    """One turn of a serial loop: write what the run may send, read what the board said; a
    failing port ends the run as disconnected."""
    try:
        data = run.data_to_send(now)
        if data:
            ser.write(data)
        incoming = ser.read(max(1, ser.in_waiting))
    except (serial.SerialException, OSError) as exc:
        run.connection_lost(f"link lost: {exc}")
        incoming = b""
    if incoming:
        run.receive_data(incoming, time.monotonic())


class _Report:
    """What the loop tells the job log and stderr during one plot: progress to the log at most
    every ``interval`` s and always the last (the last line of the last finished step), a
    progress bar at most every 0.1 s, pen-change prompts and warnings."""

    def __init__(self, log, job_id, plan: Plan, program: Program, interval: float, show: bool):
        self.log, self.job_id, self.plan, self.program = log, job_id, plan, program
        self.interval, self.show = interval, show
        self._step_paths = [s.index if s.kind == "draw" else -1 for s in plan.steps]
        self._pending: Progress | None = None
        self._bar: Progress | None = None
        self._logged: Progress | None = None
        self._logged_at = -1e9
        self._bar_at = -1e9

    def event(self, ev) -> None:
        if isinstance(ev, Progress):
            self._pending = self._bar = ev
            if self.show and time.monotonic() - self._bar_at >= 0.1:
                self._bar_at = time.monotonic()
                print(progress_bar(ev), end="", file=sys.stderr, flush=True)
        elif isinstance(ev, Paused) and ev.pen >= 0 and self.show:
            print(pen_change_prompt(self.plan, ev.pen), file=sys.stderr, flush=True)
        elif isinstance(ev, Notice) and self.show:
            print(f"warning: {ev.text}", file=sys.stderr, flush=True)

    def flush(self, final: bool) -> None:
        """Log the latest progress if ``interval`` has passed since the last, or ``final``."""
        p = self._pending
        if p is None or not (final or time.monotonic() - self._logged_at >= self.interval):
            return
        if self.log is not None and p is not self._logged:
            line = self.program.step_lines[p.step][1]
            self.log.progress(self.job_id, line, max(self._step_paths[p.step], 0))
            self._logged, self._logged_at = p, time.monotonic()
        self._pending = None

    def close(self) -> None:
        if self.show:
            if self._bar is not None:
                print(progress_bar(self._bar), end="", file=sys.stderr)
            print(file=sys.stderr)


def drive(
    make_run: Callable[[int], LinkRun],
    plan: Plan,
    program: Program,
    port: str,
    *,
    dialect: str,
    hello: str,
    mode: str = "window",
    baud: int | None = None,
    start_step: int = 0,
    log: JobLog | None = None,
    job_id: str | None = None,
    controls: Controls | None = None,
    on_event=None,
    progress_interval: float = 1.0,
    banner_timeout: float = 5.0,
    show_progress: bool = False,
) -> tuple[Finished, str]:
    """Plot ``program`` on ``port`` from plan step ``start_step`` with the run
    ``make_run(last_acked_line)`` (the last line the board took in the latest logged job of
    this program, -1 if none or a fresh start); returns (result, job id). ``hello`` names what
    the board must answer within ``banner_timeout`` s (for the error); ``mode`` is logged.

    The job is logged as started before the first byte goes out, then progress (see
    :class:`_Report`), then finished or stopped with the reason.
    """
    sha = gcode_sha256(program)
    job_id = job_id_for(log, sha, job_id)
    acked = last_acked_line(log, sha) if log is not None and start_step else -1
    run = make_run(acked)
    ser = open_port(port, baud or plan.profile.baud)
    if log is not None:
        first_line = program.step_lines[start_step][0] if start_step else 0
        log.started(
            job_id, plan.profile.name, len(program.lines), sha, port, first_line,
            {"mode": mode, "start_step": start_step, "dialect": dialect},
        )  # fmt: skip
    report = _Report(log, job_id, plan, program, progress_interval, show_progress)
    t0 = time.monotonic()
    try:
        while run.result is None:
            now = time.monotonic()
            if not run.ready and now - t0 > banner_timeout:
                raise PortError(f"no {hello} from {port} within {banner_timeout:g} s")
            apply_controls(run, controls)
            exchange(run, ser, now)
            for ev in run.events():
                if on_event is not None:
                    on_event(ev)
                report.event(ev)
            report.flush(final=run.result is not None)
    except PortError:
        if log is not None:
            log.finished(job_id, "error", f"no {hello} from {port}")
        raise
    finally:
        _close(run, ser)
    report.close()
    if log is not None:
        _log_end(log, job_id, plan, run)
    return run.result, job_id


def _close(run: LinkRun, ser) -> None:
    try:
        tail = run.final_bytes()
        if tail:
            ser.write(tail)
            ser.flush()
    except (serial.SerialException, OSError):
        pass
    try:
        ser.close()
    except (serial.SerialException, OSError):
        pass


def _log_end(log: JobLog, job_id: str, plan: Plan, run: LinkRun) -> None:
    """Log how the plot ended; a lost link's reason says where a resume starts."""
    result = run.result
    if result.status != "finished" and run.last_line >= 0:
        # the last line the board took: a resume starts looking for the board's place there
        stroke = plan.steps[max(result.last_finished_step, 0)].index
        log.progress(job_id, run.last_line, stroke)
    status = {"finished": "finished", "aborted": "aborted", "disconnected": "aborted"}
    reason = result.reason
    if result.status == "disconnected":
        reason = (
            f"disconnected: {reason}; "
            f"resume from step {result.last_finished_step + 2} of {len(plan.steps)}"
        )
    log.finished(job_id, status.get(result.status, "error"), reason)


def last_acked_line(log: JobLog, sha: str) -> int:
    """The last line acknowledged in the latest logged job of the program ``sha``, or -1."""
    for job in reversed(log.jobs()):
        events = log.job(job)
        if events[0]["payload"].get("gcode_sha256") != sha:
            continue
        lines = [e["payload"]["line"] for e in events if e["type"] == "plot.progress"]
        return max(lines, default=-1)
    return -1


def streamer(
    run_class: type, dialect: str, hello: str, banner_timeout: float = 5.0
) -> Callable[..., tuple[Finished, str]]:
    """``stream(plan, program, port, *, start_step=0, **options)`` for runs of ``run_class``
    (``run_class(plan, program, start_step=, last_acked_line=)``, a windowed link): :func:`drive`
    with that dialect and hello. The CLI's GRBL streaming ``mode`` does not apply and is
    ignored."""

    def stream(plan: Plan, program: Program, port: str, *, start_step: int = 0, **options):
        options.pop("mode", None)
        options.setdefault("banner_timeout", banner_timeout)

        def make_run(acked: int):
            return run_class(plan, program, start_step=start_step, last_acked_line=acked)

        return drive(
            make_run, plan, program, port, dialect=dialect, hello=hello, start_step=start_step,
            **options,
        )  # fmt: skip

    return stream


def stream(
    plan: Plan,
    program: Program,
    port: str,
    *,
    start_step: int = 0,
    mode: str = "count",
    banner_timeout: float = 10.0,
    **options,
) -> tuple[Finished, str]:
    """Plot a GRBL ``program`` on ``port`` from plan step ``start_step``, streaming by
    character counting (``mode="count"``) or line by line (``"send-response"``); returns
    (result, job id). The other options and the job log are :func:`drive`'s."""

    def make_run(acked: int) -> PlotRun:
        run = PlotRun(plan, program, start_step=start_step, mode=mode)
        run.protocol.soft_reset()  # a fresh banner, whatever state the board was in
        return run

    return drive(
        make_run, plan, program, port, dialect="grbl", hello="GRBL banner", mode=mode,
        start_step=start_step, banner_timeout=banner_timeout, **options,
    )  # fmt: skip
