"""The bridge's error tree: one base class, each error also a builtin type
(python-can's ``CanTimeoutError(CanError, TimeoutError)`` shape)."""

from __future__ import annotations


class BridgeError(Exception):
    """Base of every error raised by ``firmware_bridge``; ``str(error)`` is one line."""


class PortNotFound(BridgeError, FileNotFoundError):
    """The port (device path or URL host) does not exist."""


class PortPermissionError(BridgeError, PermissionError):
    """The port exists but this user may not open it."""


class PortBusy(BridgeError, BlockingIOError):
    """Another program holds the port."""


class PortError(BridgeError, OSError):
    """Any other failure to open, read or write the port."""


class PortLost(BridgeError, ConnectionError):
    """The port went away mid-session (board unplugged) and did not come back in time."""


class BadLinkURL(BridgeError, ValueError):
    """A link string that names no backend, or an ``emu://`` query that does not parse."""


class NoAnswer(BridgeError, TimeoutError):
    """The board did not complete the handshake (wrong baud, wrong port, no firmware)."""


class ProgramTooLarge(BridgeError, ValueError):
    """The program does not fit the board's program store."""


class Crashed(BridgeError, RuntimeError):
    """The mouse drove into a wall; the run stopped there."""


class RunFailedError(BridgeError, RuntimeError):
    """The board refused or lost a run, or an upload, and said why."""


class TruthError(BridgeError, ValueError):
    """An emulator truth file that cannot be read."""


class BadResumeFile(BridgeError, ValueError):
    """A stream resume file that is missing, unreadable, or for another program."""

    def __init__(self, message: str, *, path: str = "") -> None:
        super().__init__(message)
        self.path = path or None


class BadFlashFile(BridgeError, ValueError):
    """An ``emu://`` flash file (``flash=FILE``) that cannot be read or written, or is not a
    flash image (``firmware_bridge/flash_file.py``)."""

    def __init__(self, message: str, *, path: str = "") -> None:
        super().__init__(message)
        self.path = path or None
