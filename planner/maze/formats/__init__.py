"""Maze files: read any of the three formats (sniffed from the content, never the name) and
write each of them.

Formats (see ``../shared/mazes/README.md``):

``text``  the ASCII grid with ``o`` or ``+`` posts (``.txt``, ``.maze``, ``.map``; mms's
          ``.map``), ``S``/``G`` marks and kerikun's ``.`` for unknown walls.
``maz``   maze_tool's binary cells, 256 bytes (16x16) or 1024 bytes (32x32).
``num``   mms's ``X Y N E S W`` lines (``.num``, and mms's text ``.maz``).

Sniffing: bytes that are all below 0x10 and 256 or 1024 long are binary ``.maz``; otherwise
the content must be text (UTF-8, no control characters but tab, CR, LF) whose first
non-blank character is a post (grid) or a digit (num). Start and goals not stored in a file
default to (0, 0) and the classic centre goal; the start heading faces the start cell's open
side.

Every failure is a :class:`MazeFormatError` (bad content, with line and column for text)
or a :class:`MazeFileError` (missing, a directory, unreadable, too large), naming the file.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass
from pathlib import Path

from planner.errors import MazeFileError, MazeFormatError
from planner.files import write_atomically
from planner.maze.formats.common import FORMATS, MazeWriteError
from planner.maze.formats.maz import SIZES as MAZ_SIZES, dump_maz, parse_maz
from planner.maze.formats.num import dump_num, parse_num
from planner.maze.formats.text import POSTS, dump_text, parse_text
from planner.maze.model import Maze
from planner.maze.problems import Problem

__all__ = ["FORMATS", "MAX_FILE_BYTES", "MazeWriteError", "ParsedMaze", "SUFFIX_FORMATS",
           "dump_maze", "find_maze_files", "load_maze", "parse_maze", "read_maze_file", "save_maze",
           "sniff_format"]

MAX_FILE_BYTES = 1 << 20
"""The largest maze file read (1 MiB); a 64x64 grid is about 33 kB."""

SUFFIX_FORMATS = {".txt": "text", ".maze": "text", ".map": "text", ".maz": "maz", ".num": "num"}
"""The format :func:`save_maze` writes for each file suffix (reading never looks at names)."""

_TEXT_CONTROLS = frozenset(range(0x20)) - {0x09, 0x0A, 0x0D} | {0x7F}


@dataclass(frozen=True)
class ParsedMaze:
    """A maze as read from a file: the model, the format it was in, and the problems the
    format itself showed (the two sides of a wall disagreeing)."""

    maze: Maze
    format: str
    problems: tuple[Problem, ...] = ()
    notes: tuple[str, ...] = ()
    """Assumptions the reader made that the user should hear about (one line each)."""


GOAL_ASSUMED = "no goal is marked (G): the classic centre goal is assumed"


def _line_column(data: bytes, offset: int) -> tuple[int, int]:
    line_start = data.rfind(b"\n", 0, offset) + 1
    return data.count(b"\n", 0, offset) + 1, offset - line_start + 1


def _as_text(data: bytes) -> str:
    """The bytes as text, or a MazeFormatError locating the first byte that is not text."""
    bad = next((i for i, byte in enumerate(data) if byte in _TEXT_CONTROLS), None)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        bad = error.start if bad is None else min(bad, error.start)
    if bad is not None:
        line, column = _line_column(data, bad)
        raise MazeFormatError(
            f"not a maze file: byte 0x{data[bad]:02x} (offset {bad}) is not text, and at "
            f"{len(data)} bytes it is not a binary .maz either (256 or 1024 bytes)", line=line,
            column=column)
    return text


def sniff_format(data: bytes) -> str:
    """``"text"``, ``"maz"`` or ``"num"`` from the content; MazeFormatError when none fits."""
    if not data:
        raise MazeFormatError("empty file: no maze in it")
    if len(data) in MAZ_SIZES and max(data) <= 0x0F:
        return "maz"
    if len(data) in MAZ_SIZES and any(byte in _TEXT_CONTROLS for byte in data):
        return "maz"  # binary of the right size: parse_maz names the bad byte
    text = _as_text(data)
    stripped = text.lstrip()
    if not stripped:
        raise MazeFormatError("no maze: the file holds only blank lines", line=1)
    first = stripped[0]
    if first in POSTS:
        return "text"
    if first.isascii() and first.isdigit():
        return "num"
    if stripped.startswith("# micromouse program"):  # plan -o's output given back as a maze
        raise MazeFormatError("a micromouse program file (what plan -o writes), not a maze file",
                              line=1, column=1)
    offset = len(text) - len(stripped)
    line = text.count("\n", 0, offset) + 1
    column = offset - (text.rfind("\n", 0, offset) + 1) + 1
    raise MazeFormatError(f"stray character {first!r}: a maze file starts with a post ('o' or "
                          "'+') of an ASCII grid, or a number of an mms .num list",
                          line=line, column=column)


def parse_maze(data: bytes, *, path: str | None = None) -> ParsedMaze:
    """The maze in ``data``, format sniffed from the content; errors name ``path``."""
    try:
        fmt = sniff_format(data)
        if fmt == "maz":
            maze, problems = parse_maz(data)
            return ParsedMaze(maze, "maz", problems)
        text = data.decode("utf-8-sig")
        if fmt == "num":
            maze, problems = parse_num(text)
            return ParsedMaze(maze, "num", problems)
        maze = parse_text(text)
        # Any G in a text grid is a goal mark (the reader refuses other letters).
        return ParsedMaze(maze, "text", (), () if "G" in text else (GOAL_ASSUMED,))
    except MazeFormatError as error:
        raise error.located(path) if path is not None else error from None


def read_maze_file(path: str | os.PathLike[str]) -> ParsedMaze:
    """The maze in the file at ``path``. Files larger than :data:`MAX_FILE_BYTES` are refused
    from their size alone, before any is read."""
    name = os.fspath(path)
    try:
        info = os.stat(name)
        if stat.S_ISDIR(info.st_mode):
            raise MazeFileError(f"{name}: is a directory, not a maze file", path=name)
        if not stat.S_ISREG(info.st_mode):
            raise MazeFileError(f"{name}: not a regular file", path=name)
        if info.st_size > MAX_FILE_BYTES:
            raise MazeFileError(path=name, message=f"{name}: {info.st_size} bytes is too large for a maze file "
                                f"(the limit is {MAX_FILE_BYTES} bytes)")
        with open(name, "rb") as file:
            data = file.read(MAX_FILE_BYTES + 1)
    except MazeFileError:
        raise
    except FileNotFoundError:
        raise MazeFileError(f"{name}: no such file", path=name) from None
    except IsADirectoryError:
        raise MazeFileError(f"{name}: is a directory, not a maze file", path=name) from None
    except PermissionError:
        raise MazeFileError(f"{name}: permission denied", path=name) from None
    except OSError as error:
        raise MazeFileError(f"{name}: cannot read: {error.strerror or error}", path=name) from None
    if len(data) > MAX_FILE_BYTES:
        raise MazeFileError(path=name, message=f"{name}: too large for a maze file (the limit is "
                            f"{MAX_FILE_BYTES} bytes)")
    return parse_maze(data, path=name)


def find_maze_files(folder: str | os.PathLike[str]) -> list[Path]:
    """Every regular file below ``folder`` whose suffix (any case) is a maze file's
    (:data:`SUFFIX_FORMATS`), sorted: how a collection of mazes is gathered."""
    return sorted(p for p in Path(folder).rglob("*")
                  if p.suffix.lower() in SUFFIX_FORMATS and p.is_file())


def load_maze(path: str | os.PathLike[str]) -> Maze:
    """The maze in the file at ``path`` (format problems are dropped; see read_maze_file)."""
    return read_maze_file(path).maze


def dump_maze(maze: Maze, fmt: str) -> bytes:
    """The bytes of ``maze`` in format ``fmt`` ("text", "maz" or "num").

    ``maz`` and ``num`` store neither start nor goals, nor unknown walls (MazeWriteError);
    ``maz`` holds only 16x16 and 32x32 mazes (MazeWriteError otherwise).
    """
    if fmt == "text":
        return dump_text(maze)
    if fmt == "maz":
        return dump_maz(maze)
    if fmt == "num":
        return dump_num(maze)
    raise MazeWriteError(f"unknown maze format {fmt!r}: choose one of {', '.join(FORMATS)}")


def save_maze(maze: Maze, path: str | os.PathLike[str], fmt: str | None = None) -> None:
    """Write ``maze`` to ``path`` (creating its folder; replacing any old file only once the
    new one is whole); ``fmt`` None picks the format from the suffix (:data:`SUFFIX_FORMATS`)."""
    name = os.fspath(path)
    if fmt is None:
        suffix = Path(name).suffix.lower()
        fmt = SUFFIX_FORMATS.get(suffix)
        if fmt is None:
            raise MazeWriteError(f"{name}: cannot tell the maze format from the suffix "
                                 f"{suffix or '(none)'}: use one of {', '.join(SUFFIX_FORMATS)} "
                                 "or name the format", path=name)
    try:
        data = dump_maze(maze, fmt)
    except MazeWriteError as error:  # what the format cannot hold: say which file was asked for
        raise MazeWriteError(f"{name}: {error}", path=name) from None
    try:
        write_atomically(name, data)  # an interrupted write never leaves a truncated maze
    except OSError as error:
        raise MazeFileError(f"{name}: cannot write: {error.strerror or error}", path=name) from None
