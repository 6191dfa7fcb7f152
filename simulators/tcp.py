"""The simulated plotter on a loopback TCP port, for ``socket://127.0.0.1:PORT`` (pyserial's
URL for serial-over-network adapters such as ser2net or an ESP32 bridge).

Same loop and link model as :class:`~simulators.pty.PtyPlotter`; one host at a time. A link
drop closes the connection; the board reboots when the next host connects (with
``reset_on_reconnect``), as a bridge that resets the board on connect does.
"""

from __future__ import annotations

import os
import socket

from simulators.pty import PtyPlotter


class TcpPlotter(PtyPlotter):
    def _open_pty(self) -> None:
        if getattr(self, "_listener", None) is None:
            self._listener = socket.create_server(("127.0.0.1", 0))
            self._listener.setblocking(False)
            self.port = self._listener.getsockname()[1]
        self._conn: socket.socket | None = None
        self._master = -1
        self.slave_name = f"socket://127.0.0.1:{self.port}"

    def _close_pty(self) -> None:
        if getattr(self, "_conn", None) is not None:
            self._conn.close()
            self._conn = None
        self._master = -1

    def stop(self) -> None:
        super().stop()
        if getattr(self, "_listener", None) is not None:
            self._listener.close()
            self._listener = None

    @property
    def device_path(self) -> str:
        return self.slave_name

    def _select_fds(self) -> list[int]:
        fds = [self._listener.fileno()] if self._listener is not None else []
        return fds + ([self._master] if self._master >= 0 else [])

    def _readable(self, fd: int) -> bytes:
        if self._listener is not None and fd == self._listener.fileno():
            conn, _ = self._listener.accept()
            if self._conn is not None:
                conn.close()  # one host at a time
                return b""
            conn.setblocking(False)
            self._conn = conn
            self._master = conn.fileno()
            return b""
        try:
            data = os.read(fd, 4096)
        except (BlockingIOError, OSError):
            data = b""
        if not data:  # the host hung up
            with self.lock:
                self._close_pty()
                self._await_reconnect = True
        return data
