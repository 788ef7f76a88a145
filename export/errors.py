"""The export layer's error tree: one root, each error also a builtin type.

``str(error)`` is one line fit to show a user; a bad file names file, line and column.
"""

from __future__ import annotations


class ExportError(Exception):
    """Base of every error raised by ``export``."""


class ProgramEncodingError(ExportError, ValueError):
    """A Command with no motion opcode, or opcode bytes with no planner Command."""


class ProgramFileError(ExportError, ValueError):
    """A program file that cannot be read: malformed header or body, checksum mismatch."""

    def __init__(self, reason: str, *, path: str | None = None, line: int | None = None,
                 column: int | None = None) -> None:
        self.reason = reason
        self.path = path
        self.line = line
        self.column = column
        where = path or "<program>"
        if line is not None:
            where += f":{line}"
            if column is not None:
                where += f":{column}"
        super().__init__(f"{where}: {reason}")


class ProgramFileMissing(ExportError, FileNotFoundError):
    """A program path that cannot be opened."""


class MazeMismatchError(ExportError, ValueError):
    """A program file made for another maze than the one it is about to run in."""


class ExportFileError(ExportError, ValueError):
    """An exported policy file (ONNX graph, lookup table, weights) that cannot be used:
    unreadable, truncated, corrupted (CRC) or malformed. Refused before anything runs it."""

    def __init__(self, reason: str, *, path: str | None = None) -> None:
        self.reason = reason
        self.path = path
        super().__init__(f"{path or '<export>'}: {reason}")


class ExportMismatchError(ExportError, ValueError):
    """An exported policy file made for another maze size, action table or maze."""

    def __init__(self, message: str, *, path: str | None = None) -> None:
        self.path = path
        super().__init__(message)
