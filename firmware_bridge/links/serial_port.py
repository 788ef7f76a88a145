"""The serial backend: a device path or any pyserial URL, through ``serial.serial_for_url``."""

from __future__ import annotations

import errno
import os
import time

import serial

from firmware_bridge.errors import PortBusy, PortError, PortLost, PortNotFound, PortPermissionError
from firmware_bridge.links.base import Link


def _is_url(channel: str) -> bool:
    return "://" in channel


def translate_open_error(channel: str, error: BaseException) -> Exception:
    """A pyserial/OS error opening ``channel`` as one of the bridge's port errors."""
    code = getattr(error, "errno", None)
    text = str(error)
    if code == errno.ENOENT or "No such file" in text or "FileNotFoundError" in text:
        return PortNotFound(f"port {channel} not found (is the board plugged in? try `micromouse emulate MAZE --pty`)")
    if code in (errno.EACCES, errno.EPERM) or "Permission denied" in text or "PermissionError" in text:
        return PortPermissionError(f"permission denied opening port {channel} (on Linux: add yourself to "
                                   "the dialout group, then log in again)")
    if code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK) or "exclusively lock" in text or "busy" in text.lower():
        return PortBusy(f"port {channel} is busy: another program has it open")
    if code == errno.ECONNREFUSED or "refused" in text.lower():
        return PortNotFound(f"port {channel}: nothing listens there (connection refused)")
    first = text.splitlines()[0] if text else type(error).__name__
    return PortError(f"cannot open port {channel}: {first}")


class SerialLink(Link):
    """A pyserial port: ``/dev/ttyUSB0``, ``COM3``, a pty path, ``socket://host:port``, ``loop://``."""

    backend = "serial"

    def __init__(self, channel: str, *, baud: int | None = None, exclusive: bool = True) -> None:
        super().__init__(channel, baud=baud)
        self._exclusive = exclusive
        self._port: serial.SerialBase | None = None
        self._open()

    def _open(self) -> None:
        kwargs: dict[str, object] = {"baudrate": self.baud, "timeout": 0, "write_timeout": 2.0}
        if not _is_url(self.channel) and os.name == "posix" and self._exclusive:
            kwargs["exclusive"] = True
        if _is_url(self.channel):
            from urllib.parse import urlsplit

            try:
                urlsplit(self.channel).port   # pyserial's own message for a bad one is obscure
            except ValueError:
                raise PortError(f"cannot open port {self.channel}: the port must be a number in "
                                "1..65535") from None
        try:
            self._port = serial.serial_for_url(self.channel, **kwargs)
        except (serial.SerialException, OSError, ValueError) as error:
            raise translate_open_error(self.channel, error) from None

    @property
    def port(self) -> serial.SerialBase:
        if self._port is None:
            raise PortLost(f"port {self.channel} is closed")
        return self._port

    def write(self, data: bytes) -> None:
        if not data:
            return
        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as error:
            self._drop()
            raise PortLost(f"port {self.channel} lost while writing: {error}") from None
        self.bytes_written += len(data)

    def read(self, timeout: float) -> bytes:
        port = self.port
        try:
            port.timeout = max(0.0, timeout)
            data = port.read(1)
            if data:
                waiting = port.in_waiting
                if waiting:
                    port.timeout = 0
                    data += port.read(waiting)
        except (serial.SerialException, OSError, TypeError) as error:
            self._drop()
            raise PortLost(f"port {self.channel} lost while reading: {error}") from None
        self.bytes_read += len(data)
        return bytes(data)

    def _drop(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass

    def reopen(self) -> None:
        self._drop()
        self._open()

    def close(self) -> None:
        self._drop()


def wait_for_port(channel: str, timeout: float) -> bool:
    """Poll until a device path exists again (a USB board re-enumerating)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if _is_url(channel) or os.path.exists(channel):
            return True
        time.sleep(0.1)
    return False
