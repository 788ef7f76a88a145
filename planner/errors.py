"""The planner's error tree: one base class, each error also a builtin type.

Callers catch ``PlannerError`` to handle every planner failure, or the builtin
(``ValueError``, ``LookupError``, ``OSError``) when they only care about the kind.
``str(error)`` is always one line fit to show a user.
"""

from __future__ import annotations


class PlannerError(Exception):
    """Base of every error raised by ``planner``."""


class MazeFormatError(PlannerError, ValueError):
    """A maze file (or bytes) that cannot be read, located as precisely as possible."""

    def __init__(self, message: str, *, path: str | None = None,
                 line: int | None = None, column: int | None = None) -> None:
        self.reason = message
        self.path = path
        self.line = line
        self.column = column
        super().__init__(self._render())

    def _render(self) -> str:
        where = self.path or "<maze>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        return f"{where}: {self.reason}"

    def located(self, path: str) -> "MazeFormatError":
        """The same error, naming the file it came from."""
        return MazeFormatError(self.reason, path=path, line=self.line, column=self.column)


class MazeFileError(PlannerError, OSError):
    """A maze path that cannot be opened at all: missing, a directory, unreadable, too large."""

    def __init__(self, message: str, *, path: str | None = None) -> None:
        super().__init__(message)
        self.path = path


class InvalidMazeError(PlannerError, ValueError):
    """Arguments that do not describe a maze (bad size, cell outside the grid, ...)."""


class NoRouteError(PlannerError, LookupError):
    """No route from the start to any goal cell: through known-open walls, or none the
    profile's commands can run. ``path`` names the maze file once it is known."""

    def __init__(self, message: str, *, path: str | None = None) -> None:
        self.reason = message
        self.path = path
        super().__init__(message if path is None else f"{path}: {message}")

    def located(self, path: str) -> "NoRouteError":
        """The same error, naming the maze file."""
        return NoRouteError(self.reason, path=path)


class TimingModelError(PlannerError, ValueError):
    """A timing model file or preset that is missing, malformed or incomplete.

    ``key`` is the key as written in the file (``pivot.time90_s``), ``path`` and ``line``
    where it stands when the model came from a file."""

    def __init__(self, message: str, *, key: str | None = None, path: str | None = None,
                 line: int | None = None, column: int | None = None) -> None:
        self.reason = message
        self.key = key
        self.path = path
        self.line = line
        self.column = column
        super().__init__(self._render())

    def _render(self) -> str:
        where = ""
        if self.path is not None:
            where = (self.path + (f":{self.line}" if self.line is not None else "")
                     + (f":{self.column}" if self.line is not None and self.column is not None else "")
                     + ": ")
        return where + (f"{self.key}: " if self.key else "") + self.reason

    def located(self, path: str, line: int | None) -> "TimingModelError":
        """The same error, naming the file (and line) it came from."""
        return TimingModelError(self.reason, key=self.key, path=path, line=line)


class PlanOptionError(PlannerError, ValueError):
    """Planner options that do not go together (an option the chosen planner would ignore)."""
