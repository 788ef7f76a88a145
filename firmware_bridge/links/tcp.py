"""The TCP backend: ``tcp://HOST:PORT``, a raw byte stream (what ``emulate --tcp`` serves).

``socket://HOST:PORT`` reaches the same server through pyserial; this backend needs no pyserial
and reports a refused connection as a missing port.
"""

from __future__ import annotations

import select
import socket
from urllib.parse import urlsplit

from firmware_bridge.errors import BadLinkURL, PortLost, PortNotFound
from firmware_bridge.links.base import Link


class TcpLink(Link):
    backend = "tcp"

    def __init__(self, channel: str, *, baud: int | None = None, connect_timeout: float = 3.0) -> None:
        super().__init__(channel, baud=baud)
        parts = urlsplit(channel)
        try:
            port = parts.port
        except ValueError:   # not a number, or outside 0..65535
            raise BadLinkURL(f"{channel}: the TCP port must be a number in 1..65535") from None
        if not parts.hostname or not port:
            raise BadLinkURL(f"{channel}: expected tcp://HOST:PORT")
        self.address = (parts.hostname, port)
        self._timeout = connect_timeout
        self._sock: socket.socket | None = None
        self._open()

    def _open(self) -> None:
        try:
            self._sock = socket.create_connection(self.address, timeout=self._timeout)
        except OSError as error:
            raise PortNotFound(f"port {self.channel}: cannot connect ({error.strerror or error})") from None
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock.setblocking(False)

    def _socket(self) -> socket.socket:
        if self._sock is None:
            raise PortLost(f"port {self.channel} is closed")
        return self._sock

    def write(self, data: bytes) -> None:
        sock = self._socket()
        view = memoryview(data)
        try:
            while view:
                select.select([], [sock], [], 2.0)
                sent = sock.send(view)
                view = view[sent:]
        except OSError as error:
            self.close()
            raise PortLost(f"port {self.channel} lost while writing: {error}") from None
        self.bytes_written += len(data)

    def read(self, timeout: float) -> bytes:
        sock = self._socket()
        try:
            ready, _, _ = select.select([sock], [], [], max(0.0, timeout))
            if not ready:
                return b""
            data = sock.recv(65536)
        except OSError as error:
            self.close()
            raise PortLost(f"port {self.channel} lost while reading: {error}") from None
        if not data:
            self.close()
            raise PortLost(f"port {self.channel} closed by the other end")
        self.bytes_read += len(data)
        return data

    def reopen(self) -> None:
        self.close()
        self._open()

    def close(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()
