"""The abstract Link every backend implements (the registry that opens one is ``registry``)."""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from typing import ClassVar

from firmware_bridge.errors import BadLinkURL

DEFAULT_BAUD = 115200


class Link(ABC):
    """A full-duplex byte pipe to one board, with the clock its session must use.

    ``write`` never blocks for long; ``read(timeout)`` returns the bytes that arrived within
    ``timeout`` seconds (``b""`` if none). ``time()`` is the link's clock: the monotonic clock
    for real ports, the emulator's virtual clock for ``emu://?speed=0``. Errors are
    ``firmware_bridge.errors`` types: ``PortNotFound``, ``PortBusy``, ``PortLost`` ...
    """

    backend: ClassVar[str] = ""

    def __init__(self, channel: str, *, baud: int | None = None) -> None:
        self.channel = channel
        self.baud = baud if baud is not None else DEFAULT_BAUD
        self.bytes_written = 0
        self.bytes_read = 0

    @abstractmethod
    def write(self, data: bytes) -> None:
        """Send ``data`` (raises PortLost when the port is gone)."""

    @abstractmethod
    def read(self, timeout: float) -> bytes:
        """Bytes that arrive within ``timeout`` seconds (raises PortLost when the port is gone)."""

    def time(self) -> float:
        return time.monotonic()

    def reopen(self) -> None:
        """Open the same channel again after PortLost (raises while it is still gone)."""
        raise BadLinkURL(f"{self.channel}: this link cannot be reopened")

    def close(self) -> None:
        """Release the port (idempotent)."""

    @property
    def virtual(self) -> bool:
        """True when ``time()`` is not the wall clock (the session then never sleeps)."""
        return False

    @property
    def line_rate(self) -> float:
        """Bytes per second the line carries (8N1: 10 bits a byte)."""
        return self.baud / 10.0

    def __enter__(self) -> "Link":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.channel!r}, baud={self.baud})"
