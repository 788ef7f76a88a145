"""Serving the emulator on a pseudo-terminal or a TCP port, in real time.

``micromouse emulate MAZE --pty`` opens a pty pair, sets both ends raw (a cooked pty turns
``\\r`` into ``\\n``, eats ``^C`` and echoes: binary frames would be mangled), and serves the
mock MCU on the master end; the slave's path works like a real serial port for ``micromouse
stream``, ``screen`` or ``minicom``. The kernel buffers about 20 KB in a pty and never drops:
the emulator does not trust that, it takes bytes off the master as they come and passes them
through its own UART model (paced at the baud, into a finite RX ring that drops on overflow).
``--tcp PORT`` serves the same on 127.0.0.1:PORT, one client at a time.
"""

from __future__ import annotations

import errno
import os
import select
import socket
import termios
import threading
import time
import tty
from typing import Callable

from firmware_bridge.emulator import Emulator
from firmware_bridge.errors import PortError


class _Endpoint:
    """A byte endpoint the server loop reads and writes without blocking."""

    def fileno(self) -> int | None:
        raise NotImplementedError

    def read(self) -> bytes:
        raise NotImplementedError

    def write(self, data: bytes) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass


def _link_error(message: str, path: str) -> PortError:
    """The one-line error of a ``--link`` path that cannot be made, naming the path."""
    error = PortError(message)
    error.path = path   # type: ignore[attr-defined]  # the CLI's --json "file"
    return error


class PtyEndpoint(_Endpoint):
    """The master end of a raw pty pair; :attr:`path` is the slave to hand to clients."""

    def __init__(self, link_path: str | None = None) -> None:
        if link_path and os.path.lexists(link_path) and not os.path.islink(link_path):
            # only a link of ours is replaced: never delete a user's file or folder
            what = "folder" if os.path.isdir(link_path) else "file"
            raise _link_error(f"cannot make {link_path} a link to the pty: a {what} is there "
                              "(name a new path, or remove it)", link_path)
        self.master, self.slave = os.openpty()
        for fd in (self.master, self.slave):
            tty.setraw(fd, termios.TCSANOW)
            attrs = termios.tcgetattr(fd)
            attrs[3] &= ~termios.ECHO
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.link_path = link_path
        if link_path:
            try:
                if os.path.lexists(link_path):
                    os.unlink(link_path)
                os.symlink(self.path, link_path)
            except OSError as error:
                self.link_path = None
                self.close()
                folder = os.path.dirname(link_path) or "."
                why = (f"no folder {folder}" if error.errno == errno.ENOENT and not os.path.isdir(folder)
                       else error.strerror or str(error))
                raise _link_error(f"cannot make {link_path} a link to the pty: {why}", link_path) from None

    def fileno(self) -> int:
        return self.master

    def read(self) -> bytes:
        try:
            return os.read(self.master, 65536)
        except BlockingIOError:
            return b""
        except OSError as error:
            if error.errno == errno.EIO:   # no client has the slave open: nothing to read
                return b""
            raise

    def write(self, data: bytes) -> None:
        # A UART with nobody reading loses what it sends: never block the board on a client.
        try:
            os.write(self.master, data)
        except (BlockingIOError, OSError):
            pass

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.link_path and os.path.islink(self.link_path):
            os.unlink(self.link_path)


class TcpEndpoint(_Endpoint):
    """A loopback TCP server; one client at a time, bytes to nobody are dropped."""

    def __init__(self, port: int = 0, host: str = "127.0.0.1") -> None:
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind((host, port))
        self.server.listen(1)
        self.server.setblocking(False)
        self.port = self.server.getsockname()[1]
        self.path = f"socket://{host}:{self.port}"
        self.client: socket.socket | None = None

    def fileno(self) -> int:
        return self.client.fileno() if self.client is not None else self.server.fileno()

    def read(self) -> bytes:
        if self.client is None:
            try:
                self.client, _ = self.server.accept()
            except BlockingIOError:
                return b""
            self.client.setblocking(False)
            self.client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            return b""
        try:
            data = self.client.recv(65536)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:
            self.client.close()
            self.client = None
        return data

    def write(self, data: bytes) -> None:
        if self.client is None:
            return
        try:
            self.client.sendall(data)
        except OSError:
            self.client.close()
            self.client = None

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        self.server.close()


class EmulatorServer:
    """Runs an Emulator against an endpoint in real time (``serve_forever`` or a thread)."""

    def __init__(self, emulator: Emulator, endpoint: _Endpoint, *, tick: float = 0.002) -> None:
        self.emulator = emulator
        self.endpoint = endpoint
        self.tick = tick
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()
        self.on_tick: Callable[[Emulator], None] | None = None

    @property
    def path(self) -> str:
        return str(getattr(self.endpoint, "path"))

    def now(self) -> float:
        return time.monotonic() - self._t0

    def serve_forever(self) -> None:
        emulator, endpoint = self.emulator, self.endpoint
        while not self._stop.is_set():
            now = self.now()
            wait = max(0.0, min(emulator.next_event() - now, self.tick))
            fd = endpoint.fileno()
            if fd is not None:
                select.select([fd], [], [], wait)
            else:
                time.sleep(wait)
            now = self.now()
            data = endpoint.read()
            if data:
                emulator.from_host(data, now)
            chunks = emulator.to_host(now)
            if chunks:
                endpoint.write(b"".join(c for _, c in chunks))
            if self.on_tick is not None:
                self.on_tick(emulator)

    def start(self) -> "EmulatorServer":
        self._thread = threading.Thread(target=self.serve_forever, name="emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.endpoint.close()

    def __enter__(self) -> "EmulatorServer":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
