"""The simulated plotter on a real pseudo-terminal.

:class:`PtyPlotter` runs a :class:`~simulators.grbl.GrblSim` in a thread behind a pty, so any
serial program (pyserial, a G-code sender, ``screen``) can open :attr:`PtyPlotter.device_path`
and talk to it. The link is modelled in both directions: bytes are serialised at the baud rate
(10 bits a byte) and delivered after a fixed latency: ``latency`` from board to host (a USB-serial
adapter holds received bytes up to its latency timer, 16 ms by default on FTDI chips) and
``latency_out`` from host to board (one USB frame, 1 ms). Simulated time runs ``speed`` times
faster than the wall clock (1.0 = real time).

A link drop (``Faults.drop_after_line``) closes the pty: the host sees an I/O error. A new pty
is opened at once; with ``link_path`` set, the symlink there follows it, so the host reconnects
to the same path. The board reboots on reconnect when ``reset_on_reconnect`` is set (as an
Arduino does when the port is opened).
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from pathlib import Path

from simulators.grbl import GrblSim


class PtyPlotter:
    def __init__(
        self,
        sim: GrblSim,
        baud: int = 115200,
        latency: float = 0.016,
        latency_out: float = 0.001,
        speed: float = 1.0,
        link_path: str | os.PathLike | None = None,
        reset_on_reconnect: bool = True,
    ):
        self.sim = sim
        self.baud = baud
        self.latency = latency
        self.latency_out = latency_out
        self.speed = speed
        self.link_path = Path(link_path) if link_path else None
        self.reset_on_reconnect = reset_on_reconnect
        self.lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = self._slave = -1
        self.slave_name = ""
        self.drops = 0
        self.bytes_from_host = 0
        self._await_reconnect = False

    # ---- life cycle -------------------------------------------------------------------

    def _open_pty(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.slave_name = os.ttyname(self._slave)
        if self.link_path is not None:
            tmp = self.link_path.with_name(self.link_path.name + ".new")
            if tmp.is_symlink() or tmp.exists():
                tmp.unlink()
            tmp.symlink_to(self.slave_name)
            os.replace(tmp, self.link_path)

    def _close_pty(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1

    @property
    def device_path(self) -> str:
        """The path to open: the symlink if there is one, else the pty's slave."""
        return str(self.link_path) if self.link_path is not None else self.slave_name

    def start(self) -> str:
        self._open_pty()
        self._wall0 = time.monotonic()
        self._to_board: list[tuple[float, bytes]] = []
        self._to_host: list[tuple[float, bytes]] = []
        self._tx_free = 0.0
        self._rx_free = 0.0
        self._thread = threading.Thread(target=self._run, name="grbl-sim-pty", daemon=True)
        self._thread.start()
        return self.device_path

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self._close_pty()
        if self.link_path is not None and self.link_path.is_symlink():
            self.link_path.unlink()

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()

    # ---- time -------------------------------------------------------------------------

    def sim_time(self) -> float:
        return (time.monotonic() - self._wall0) * self.speed

    def _wall_for(self, t_sim: float) -> float:
        return self._wall0 + t_sim / self.speed

    # ---- loop -------------------------------------------------------------------------

    def _run(self) -> None:
        byte_time = 10.0 / self.baud
        while not self._stop.is_set():
            now = self.sim_time()
            with self.lock:
                # deliver host → board bytes that have arrived
                while self._to_board and self._to_board[0][0] <= now:
                    t, data = self._to_board.pop(0)
                    if self._await_reconnect:
                        self._await_reconnect = False
                        self.sim.reconnect(reset=self.reset_on_reconnect)
                    self.sim.receive(data, t)
                    if self.sim.link_down:
                        self._drop()
                        break
                self.sim.advance(now)
                for t, data in self.sim.take_output():
                    start = max(self._rx_free, t)
                    self._rx_free = start + len(data) * byte_time
                    self._to_host.append((self._rx_free + self.latency, data))
                out = bytearray()
                while self._to_host and self._to_host[0][0] <= now:
                    out += self._to_host.pop(0)[1]
                if out and self._master >= 0:
                    try:
                        n = os.write(self._master, bytes(out))
                    except (BlockingIOError, OSError):
                        n = 0
                    if n < len(out):
                        self._to_host.insert(0, (now, bytes(out[n:])))
                # when to wake up next
                due = [t for t, _ in self._to_board[:1]] + [t for t, _ in self._to_host[:1]]
                nxt = self.sim.next_event()
                if nxt is not None:
                    due.append(nxt)
            wait = 0.05
            if due:
                wait = min(wait, max(0.0, self._wall_for(min(due)) - time.monotonic()))
            try:
                r, _, _ = select.select(self._select_fds(), [], [], wait)
            except (OSError, ValueError):
                r = []
            for fd in r:
                data = self._readable(fd)
                if data:
                    t = self.sim_time()
                    self.bytes_from_host += len(data)
                    with self.lock:
                        start = max(self._tx_free, t)
                        self._tx_free = start + len(data) * byte_time
                        self._to_board.append((self._tx_free + self.latency_out, data))

    def _select_fds(self) -> list[int]:
        return [self._master] if self._master >= 0 else []

    def _readable(self, fd: int) -> bytes:
        try:
            return os.read(fd, 4096)
        except (BlockingIOError, OSError):
            return b""

    def _drop(self) -> None:
        """The simulated board lost its link: close this pty, open the next one."""
        self.drops += 1
        self._to_board.clear()
        self._to_host.clear()
        self.sim.take_output()
        # Open the next pty (which moves the symlink) before closing this one: closed first,
        # the link would point for a moment at a freed /dev/pts/N and a host reconnecting in
        # that moment would get "no such file".
        old = (self._master, self._slave)
        self._open_pty()
        for fd in old:
            try:
                os.close(fd)
            except OSError:
                pass
        self._await_reconnect = True
