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


class BadFileError(BridgeError, ValueError):
    """A file the bridge reads that is missing, unreadable or not what it should be;
    ``path`` names it (``--json``'s ``file``)."""

    def __init__(self, message: str, *, path: str = "") -> None:
        super().__init__(message)
        self.path = path or None


class TruthError(BadFileError):
    """An emulator truth file that cannot be read (``path``: the file, for ``--json``'s ``file``)."""


class BadResumeFile(BadFileError):
    """A stream resume file that is missing, unreadable, or for another program."""


class BadFlashFile(BadFileError):
    """An ``emu://`` flash file (``flash=FILE``) that cannot be read or written, or is not a
    flash image (``firmware_bridge/flash_file.py``)."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a session request, with what is known then (a KeyboardInterrupt, so code
    that knows only Ctrl-C still sees one; not a BridgeError: it exits 130, not 2).

    ``request``: ``stream``, ``run``, ``flash`` or ``monitor``; ``executed``: commands the board
    confirmed executed (stream: program commands, counted from 0, so ``--from``'s too; run and
    monitor: commands whose telemetry arrived); ``total``: the program's commands (None when
    unknown); ``stop_confirmed``: the board confirmed the stop sent on Ctrl-C (None: no stop
    was sent, the mouse was not driven); ``stored``: flash only, the board had committed the
    program before the interrupt. ``str()`` is the one line a user reads."""

    def __init__(self, request: str, *, executed: int = 0, total: int | None = None,
                 stop_confirmed: bool | None = None, stored: bool = False) -> None:
        self.request = request
        self.executed = executed
        self.total = total
        self.stop_confirmed = stop_confirmed
        self.stored = stored
        super().__init__(self.line())

    def line(self) -> str:
        if self.request == "flash":
            what = ("interrupted after the board stored the program" if self.stored else
                    "interrupted during the upload: the board keeps its previous program "
                    "(flash again to store this one)")
        elif self.request == "monitor":
            what = f"interrupted after {self.executed} telemetry records"
        else:
            of = f" of {self.total}" if self.total is not None else ""
            what = f"interrupted after {self.executed}{of} commands"
        if self.stop_confirmed is True:
            what += "; the mouse's stop was confirmed"
        elif self.stop_confirmed is False:
            what += "; the mouse's stop was NOT confirmed (it stops by itself when the host is silent)"
        return what
