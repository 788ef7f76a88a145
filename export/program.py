"""Programs: the planner's Commands as the protocol's motion opcodes, and program files.

One mapping, by mnemonic: a :class:`planner.commands.Command` becomes a
:class:`protocol.opcodes.Motion` of the same mnemonic (``Op.value`` is the opcode table's
``mnemonic``), its speed in whole mm/s. :func:`compile_program` merges consecutive straights of
one kind and speed up to the opcode table's longest run (255) and checks the profile;
:class:`Program` is the result, with its text (``F7 R F7 R``), its opcode bytes and its size,
and :meth:`Program.from_bytes` turns the bytes back into the same Program.

Program file format (version 1), UTF-8 text, one program per file::

    # micromouse program
    format = 1
    maze = "mazes/apec2017.txt"
    maze_digest = "3f9a0c41d2e87b65"
    planner = "fastest"
    timing = "stuart"
    profile = "pivot"
    predicted_s = 30.264
    commands = 4
    bytes = 4
    crc32 = "0x8a9c3e21"
    ---
    F7 R F7 R

* Line 1 is exactly ``# micromouse program``. Then header lines ``key = value`` until a line
  ``---``; a value is a double-quoted string (``\\"`` and ``\\\\`` escapes) or a decimal number.
  Blank lines and lines starting with ``#`` are ignored. ``format`` is required and is 1;
  ``commands``, ``bytes`` and ``crc32`` are required; the others are optional (absent when not
  known). Unknown keys are an error (a typo must not pass silently).
* After ``---`` the body: the program text, commands separated by spaces or newlines.
* ``commands``: the number of commands; ``bytes``: the size of their opcode encoding
  (``protocol/opcodes.toml``); ``crc32``: CRC-32/ISO-HDLC (zlib) of those bytes, as
  ``0x`` and eight lowercase hex digits. A reader re-encodes the body and checks all three,
  so a corrupted body is detected.
* ``maze_digest``: the first 16 hex digits of the SHA-256 of the maze's canonical form (see
  :func:`maze_digest`); a program for another maze is refused before it runs.
* ``predicted_s``: the time predicted under ``timing`` and ``profile``.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from export.errors import (MazeMismatchError, ProgramEncodingError, ProgramFileError,
                           ProgramFileMissing)
from planner.commands import Command, Op, ProgramSyntaxError, format_program, parse_program
from planner.files import write_atomically
from planner.maze import Heading, Maze
from protocol.errors import OpcodeError
from protocol.opcodes import EXTENDED_MAX, SPEED_MAX, Motion, decode_motions, encode_motions

FORMAT_VERSION = 1
MAGIC = "# micromouse program"
SEPARATOR = "---"
MAX_RUN = EXTENDED_MAX
"""The longest straight one opcode holds (the extended form's count byte)."""

_OPS = {op.value: op for op in Op}


# --------------------------------------------------------------------------- one command

def command_to_motion(command: Command) -> Motion:
    """The motion of the same mnemonic; a straight's speed in whole mm/s (0 = default)."""
    speed = 0 if command.speed is None else int(round(command.speed * 1000.0))
    if not 0 <= speed <= SPEED_MAX or (command.speed is not None and speed == 0):
        raise ProgramEncodingError(f"{command.text}: speed must be 1..{SPEED_MAX} mm/s")
    return Motion(command.op.value, command.count, speed)


def motion_to_command(motion: Motion) -> Command:
    """The planner Command of the same mnemonic (BEGIN, EXPLORE have none)."""
    op = _OPS.get(motion.mnemonic)
    if op is None:
        raise ProgramEncodingError(f"motion {motion.mnemonic} has no planner command")
    speed = motion.speed_mm_s / 1000.0 if motion.speed_mm_s else None
    return Command(op, motion.count, speed)


def quantize(command: Command) -> Command:
    """``command`` with its speed rounded to the wire's whole mm/s."""
    return motion_to_command(command_to_motion(command))


# --------------------------------------------------------------------------- programs

@dataclass(frozen=True)
class Program:
    """A sequence of Commands the wire can carry exactly (speeds in whole mm/s)."""

    commands: tuple[Command, ...]
    motions: tuple[Motion, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "commands", tuple(self.commands))
        motions = tuple(command_to_motion(c) for c in self.commands)
        for command, motion in zip(self.commands, motions):
            if motion_to_command(motion) != command:
                raise ProgramEncodingError(f"{command.text}: speed is not a whole number of mm/s "
                                           "(compile_program rounds it)")
        object.__setattr__(self, "motions", motions)

    @property
    def text(self) -> str:
        return format_program(self.commands)

    def to_bytes(self) -> bytes:
        return encode_motions(self.motions)

    @property
    def size(self) -> int:
        """Bytes of the opcode encoding (what the program store must hold)."""
        return len(self.to_bytes())

    @property
    def crc32(self) -> int:
        return zlib.crc32(self.to_bytes()) & 0xFFFFFFFF

    def __len__(self) -> int:
        return len(self.commands)

    def opcode_chunks(self) -> tuple[bytes, ...]:
        """One ``bytes`` per command: what a stream sends command by command."""
        return tuple(encode_motions((m,)) for m in self.motions)

    @classmethod
    def from_bytes(cls, data: bytes) -> "Program":
        try:
            motions = decode_motions(bytes(data))
        except OpcodeError as error:
            raise ProgramEncodingError(str(error)) from None
        return cls(tuple(motion_to_command(m) for m in motions))

    @classmethod
    def from_text(cls, text: str, **kwargs: Any) -> "Program":
        """Parse program text and compile it (see :func:`compile_program`)."""
        return compile_program(parse_program(text), **kwargs)


def compile_program(commands: Iterable[Command], *, profile: Any = None,
                    max_run: int = MAX_RUN) -> Program:
    """A Program from planner Commands: speeds rounded to mm/s, consecutive straights of one
    kind and speed merged up to ``max_run`` counts (longer runs split), every op checked
    against ``profile`` (a ``planner.timing.profiles.Profile`` or its name) when given."""
    if not 1 <= max_run <= MAX_RUN:
        raise ProgramEncodingError(f"max_run must be 1..{MAX_RUN}")
    allowed = None
    if profile is not None:
        from planner.timing.profiles import get_profile
        allowed = get_profile(profile)
    merged: list[Command] = []
    for position, command in enumerate(commands, 1):
        command = quantize(command)
        if allowed is not None and not allowed.allows(command.op):
            raise ProgramEncodingError(f"command {position} ({command.text}) is not in profile {allowed.name!r}")
        last = merged[-1] if merged else None
        if last is not None and command.op.is_straight and last.op == command.op and last.speed == command.speed:
            total = last.count + command.count
            merged[-1] = Command(last.op, min(total, max_run), last.speed)
            rest = total - merged[-1].count
        elif command.op.is_straight and command.count > max_run:
            merged.append(Command(command.op, max_run, command.speed))
            rest = command.count - max_run
        else:
            merged.append(command)
            rest = 0
        while rest > 0:
            merged.append(Command(command.op, min(rest, max_run), command.speed))
            rest -= merged[-1].count
    return Program(tuple(merged))


# --------------------------------------------------------------------------- the maze digest

def maze_digest(maze: Maze) -> str:
    """16 hex digits naming a maze's walls, start and goals (not its file format).

    SHA-256 of the ASCII text ``W H SX SY HEADING G1X,G1Y;G2X,G2Y;... `` followed by one hex
    digit per cell, rows from y = 0 upwards, cells from x = 0: the open sides of the cell as
    bits N=1 E=2 S=4 W=8 (unknown walls count as closed). The goals are sorted."""
    known = maze.known()
    goals = ";".join(f"{x},{y}" for x, y in sorted(maze.goals))
    head = f"{maze.width} {maze.height} {maze.start[0]} {maze.start[1]} {maze.start_heading.letter} {goals} "
    bits = {Heading.NORTH: 1, Heading.EAST: 2, Heading.SOUTH: 4, Heading.WEST: 8}
    cells = "".join(
        "%x" % sum(bit for heading, bit in bits.items() if known.is_open((x, y), heading))
        for y in range(maze.height) for x in range(maze.width))
    return hashlib.sha256((head + cells).encode("ascii")).hexdigest()[:16]


# --------------------------------------------------------------------------- program files

HEADER_KEYS = ("format", "maze", "maze_digest", "planner", "timing", "profile", "predicted_s",
               "commands", "bytes", "crc32")
_REQUIRED = ("format", "commands", "bytes", "crc32")
_INT_KEYS = ("format", "commands", "bytes")
_STR_KEYS = ("maze", "maze_digest", "planner", "timing", "profile", "crc32")


@dataclass(frozen=True)
class ProgramFile:
    """A program and what its file says about it."""

    program: Program
    maze: str | None = None
    maze_digest: str | None = None
    planner: str | None = None
    timing: str | None = None
    profile: str | None = None
    predicted_s: float | None = None
    path: str | None = None

    def check_maze(self, maze: Maze, maze_path: str | None = None) -> None:
        """Raise MazeMismatchError when this program was made for another maze."""
        if self.maze_digest is not None and self.maze_digest != maze_digest(maze):
            raise MazeMismatchError(
                f"{self.path or 'program'}: made for maze {self.maze or '?'} (digest {self.maze_digest}), "
                f"not {maze_path or 'this maze'} (digest {maze_digest(maze)})")

    def header(self) -> dict[str, Any]:
        values: dict[str, Any] = {"format": FORMAT_VERSION}
        for key in ("maze", "maze_digest", "planner", "timing", "profile"):
            if getattr(self, key) is not None:
                values[key] = getattr(self, key)
        if self.predicted_s is not None:
            values["predicted_s"] = round(self.predicted_s, 6)
        values.update(commands=len(self.program), bytes=self.program.size,
                      crc32=f"0x{self.program.crc32:08x}")
        return values


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def dumps_program_file(file: ProgramFile) -> str:
    lines = [MAGIC]
    for key, value in file.header().items():
        lines.append(f"{key} = {_quote(value) if isinstance(value, str) else value}")
    lines.append(SEPARATOR)
    # wrap the body at about 72 columns, whole commands per line
    line = ""
    for token in file.program.text.split():
        if line and len(line) + 1 + len(token) > 72:
            lines.append(line)
            line = token
        else:
            line = f"{line} {token}" if line else token
    if line:
        lines.append(line)
    return "\n".join(lines) + "\n"


def save_program_file(path: str | os.PathLike[str], file: ProgramFile) -> None:
    """Write atomically: the old file stays whole until the new one is complete."""
    write_atomically(path, dumps_program_file(file).encode("utf-8"))


_HEADER_LINE = re.compile(r"([a-z_][a-z0-9_]*)\s*=\s*(.*?)\s*$")
_STRING = re.compile(r'"((?:[^"\\]|\\["\\])*)"')
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def loads_program_file(text: str, *, path: str | None = None) -> ProgramFile:
    """Parse a program file (see the module docstring); errors name path, line and column."""
    def fail(reason: str, line: int | None = None, column: int | None = None) -> ProgramFileError:
        return ProgramFileError(reason, path=path, line=line, column=column)

    lines = text.splitlines()
    if not lines or lines[0].rstrip() != MAGIC:
        raise fail(f"not a program file: the first line must be {MAGIC!r}", 1, 1)
    values: dict[str, Any] = {}
    body_start = None
    for number, raw in enumerate(lines[1:], 2):
        stripped = raw.strip()
        if stripped == SEPARATOR:
            body_start = number
            break
        if not stripped or stripped.startswith("#"):
            continue
        match = _HEADER_LINE.fullmatch(raw.strip())
        column = len(raw) - len(raw.lstrip()) + 1
        if not match:
            raise fail("expected 'key = value' or '---'", number, column)
        key, value_text = match[1], match[2]
        if key not in HEADER_KEYS:
            raise fail(f"unknown header key {key!r} (known: {', '.join(HEADER_KEYS)})", number, column)
        if key in values:
            raise fail(f"header key {key!r} given twice", number, column)
        value_column = raw.index(value_text, raw.index("=")) + 1 if value_text else len(raw) + 1
        string = _STRING.fullmatch(value_text)
        if key in _STR_KEYS:
            if not string:
                raise fail(f"{key} must be a double-quoted string", number, value_column)
            values[key] = re.sub(r"\\([\"\\])", r"\1", string[1])
        else:
            if not _NUMBER.fullmatch(value_text):
                raise fail(f"{key} must be a number", number, value_column)
            number_value = float(value_text)
            if key in _INT_KEYS:
                if number_value != int(number_value) or "." in value_text:
                    raise fail(f"{key} must be a whole number", number, value_column)
                values[key] = int(number_value)
            else:
                if not math.isfinite(number_value) or number_value < 0:
                    raise fail(f"{key} must be a finite number >= 0", number, value_column)
                values[key] = number_value
    if body_start is None:
        raise fail(f"no '{SEPARATOR}' line before the program", len(lines), 1)
    missing = [key for key in _REQUIRED if key not in values]
    if missing:
        raise fail(f"header lacks {missing[0]!r}", body_start, 1)
    if values["format"] != FORMAT_VERSION:
        raise fail(f"program file format {values['format']} is not {FORMAT_VERSION}", body_start, 1)
    commands: list[Command] = []
    for number, raw in enumerate(lines[body_start:], body_start + 1):
        for match in re.finditer(r"[^\s,]+", raw):
            try:
                commands.extend(parse_program(match[0]))
            except ProgramSyntaxError as error:
                reason = str(error).split(": ", 1)[-1]
                raise fail(reason, number, match.start() + 1) from None
    try:
        program = Program(tuple(commands))
    except ProgramEncodingError as error:
        raise fail(str(error), body_start + 1, 1) from None
    crc = f"0x{program.crc32:08x}"
    for key, actual in (("commands", len(program)), ("bytes", program.size), ("crc32", crc)):
        if values[key] != actual:
            raise fail(f"corrupt program: header says {key} = {values[key]}, the body has {actual}",
                       body_start + 1, 1)
    return ProgramFile(program, values.get("maze"), values.get("maze_digest"), values.get("planner"),
                       values.get("timing"), values.get("profile"), values.get("predicted_s"), path)


def load_program_file(path: str | os.PathLike[str]) -> ProgramFile:
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except (FileNotFoundError, IsADirectoryError, PermissionError) as error:
        raise ProgramFileMissing(f"{name}: cannot read program file: {error.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data[:error.start].count(b"\n") + 1
        column = error.start - (data.rfind(b"\n", 0, error.start) + 1) + 1
        raise ProgramFileError("not UTF-8 text", path=name, line=line, column=column) from None
    return loads_program_file(text, path=name)


def is_program_file(path: str | os.PathLike[str]) -> bool:
    """True when the file starts with the program file's first line."""
    try:
        with open(path, "rb") as handle:
            return handle.read(len(MAGIC)).decode("utf-8", "replace") == MAGIC
    except OSError:
        return False


def program_file_from_plan(outcome: Any, maze: Maze, maze_path: str) -> ProgramFile:
    """A ProgramFile from a planner's PlanOutcome (``.program .planner .timing .profile
    .time_s``): the program compiled, its predicted time kept (recomputed under the timing
    model when the plan was not timed but a model is named)."""
    program = compile_program(outcome.program)
    return ProgramFile(program, maze_path, maze_digest(maze), outcome.planner, outcome.timing,
                       outcome.profile, outcome.time_s)


def write_plan_program(path: str | os.PathLike[str], outcome: Any, maze: Maze, maze_path: str) -> ProgramFile:
    """``micromouse plan ... -o FILE``: write the plan's program file; returns it."""
    file = program_file_from_plan(outcome, maze, maze_path)
    save_program_file(path, file)
    return file

