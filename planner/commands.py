"""The motion Command vocabulary shared by the planner, the sim, the compiler and the emulator.

A program is a tuple of :class:`Command`. Its text form is the seed robot's, extended:
``F7 R F7 R`` (pivot), ``F3 FS90L F2 F180R`` (smooth), ``F1 F45R D4 F45L F2`` (diagonal).

Headings change in steps of 45 degrees, so ``Op.eighths`` is the signed heading change of a
command (positive = clockwise = to the right).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum
from typing import Iterable

from planner.errors import PlannerError


class ProgramSyntaxError(PlannerError, ValueError):
    """A program text that is not a sequence of known commands."""


class Op(str, Enum):
    """A motion primitive; the value is its mnemonic in program text."""

    FORWARD = "F"            # orthogonal straight of `count` cells
    DIAGONAL = "D"           # diagonal straight of `count` 45*sqrt(2)-unit segments
    PIVOT_LEFT = "L"         # in-place 90 degrees left
    PIVOT_RIGHT = "R"        # in-place 90 degrees right
    PIVOT_AROUND = "U"       # in-place 180 degrees
    SEARCH90_LEFT = "FS90L"  # small slalom 90 (the search turn), one cell
    SEARCH90_RIGHT = "FS90R"
    TURN90_LEFT = "F90L"     # large slalom 90
    TURN90_RIGHT = "F90R"
    TURN180_LEFT = "F180L"   # slalom 180
    TURN180_RIGHT = "F180R"
    TURN45_LEFT = "F45L"     # orthogonal <-> diagonal, 45 degrees
    TURN45_RIGHT = "F45R"
    TURN135_LEFT = "F135L"   # orthogonal <-> diagonal, 135 degrees
    TURN135_RIGHT = "F135R"
    V90_LEFT = "FV90L"       # diagonal -> diagonal, 90 degrees
    V90_RIGHT = "FV90R"
    STOP = "STOP"            # come to rest (and hold)

    @property
    def eighths(self) -> int:
        """Signed heading change in 45 degree steps, clockwise positive."""
        return _EIGHTHS.get(self, 0)

    @property
    def is_straight(self) -> bool:
        return self in (Op.FORWARD, Op.DIAGONAL)

    @property
    def is_pivot(self) -> bool:
        return self in (Op.PIVOT_LEFT, Op.PIVOT_RIGHT, Op.PIVOT_AROUND)

    @property
    def is_turn(self) -> bool:
        return self.eighths != 0

    @property
    def mirrored(self) -> "Op":
        """The same primitive turning the other way (straights and stop are their own mirror)."""
        name = self.name
        if name.endswith("_LEFT"):
            return Op[name[:-5] + "_RIGHT"]
        if name.endswith("_RIGHT"):
            return Op[name[:-6] + "_LEFT"]
        return self


_EIGHTHS = {
    Op.PIVOT_LEFT: -2, Op.PIVOT_RIGHT: 2, Op.PIVOT_AROUND: 4,
    Op.SEARCH90_LEFT: -2, Op.SEARCH90_RIGHT: 2, Op.TURN90_LEFT: -2, Op.TURN90_RIGHT: 2,
    Op.TURN180_LEFT: -4, Op.TURN180_RIGHT: 4, Op.TURN45_LEFT: -1, Op.TURN45_RIGHT: 1,
    Op.TURN135_LEFT: -3, Op.TURN135_RIGHT: 3, Op.V90_LEFT: -2, Op.V90_RIGHT: 2,
}

MAX_COUNT = 255
_BY_MNEMONIC = {op.value: op for op in Op}


@dataclass(frozen=True, slots=True)
class Command:
    """One motion command. ``count`` is cells or segments for straights and 1 otherwise;
    ``speed`` (m/s) is the cruise speed asked of a straight, ``None`` for the model's default."""

    op: Op
    count: int = 1
    speed: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.op, Op):
            object.__setattr__(self, "op", Op(self.op))
        if self.op.is_straight:
            if not 1 <= self.count <= MAX_COUNT:
                raise ProgramSyntaxError(f"{self.op.value}{self.count}: a straight runs 1..{MAX_COUNT}")
        elif self.count != 1:
            raise ProgramSyntaxError(f"{self.op.value} takes no count")
        if self.speed is not None and not (self.speed > 0 and self.op.is_straight):
            raise ProgramSyntaxError(f"{self.text}: only straights take a positive speed")

    @property
    def text(self) -> str:
        body = f"{self.op.value}{self.count}" if self.op.is_straight else self.op.value
        return body if self.speed is None else f"{body}@{self.speed:g}"

    def __str__(self) -> str:
        return self.text


def forward(cells: int, speed: float | None = None) -> Command:
    return Command(Op.FORWARD, cells, speed)


def diagonal(segments: int, speed: float | None = None) -> Command:
    return Command(Op.DIAGONAL, segments, speed)


def format_program(program: Iterable[Command]) -> str:
    """The text form: commands separated by single spaces."""
    return " ".join(command.text for command in program)


def count_turns(program: Iterable[Command]) -> int:
    """The turns a program makes: one per turning command, a 180 degree one (``U``,
    ``F180``) counting 2, as :attr:`planner.route.Route.turns` counts a pivot program's.
    (A diagonal straight is no turn, though the cells it passes zig-zag.)"""
    return sum(2 if abs(c.op.eighths) == 4 else 1 for c in program if c.op.eighths)


def turn_degrees(program: Iterable[Command]) -> int:
    """The total absolute heading change of a program, in degrees (``F45R D3 F45L``: 90)."""
    return 45 * sum(abs(c.op.eighths) for c in program)


def parse_program(text: str) -> tuple[Command, ...]:
    """Parse the text form (spaces or commas between commands, case-insensitive)."""
    program = []
    for position, token in enumerate(re.split(r"[\s,]+", text.strip().upper())):
        if not token:
            continue
        match = re.fullmatch(r"(F|D)(\d+)(?:@(\d+(?:\.\d*)?))?", token)
        if match:
            speed = float(match[3]) if match[3] else None
            program.append(Command(Op(match[1]), int(match[2]), speed))
        elif token in _BY_MNEMONIC and not _BY_MNEMONIC[token].is_straight:
            program.append(Command(_BY_MNEMONIC[token]))
        else:
            raise ProgramSyntaxError(f"command {position + 1}: unknown command {token!r}")
    return tuple(program)


def merge_straights(program: Iterable[Command]) -> tuple[Command, ...]:
    """Join consecutive straights of the same kind and speed into one (``F1 F1`` -> ``F2``)."""
    merged: list[Command] = []
    for command in program:
        last = merged[-1] if merged else None
        if (last is not None and command.op.is_straight and last.op == command.op
                and last.speed == command.speed and last.count + command.count <= MAX_COUNT):
            merged[-1] = Command(last.op, last.count + command.count, last.speed)
        else:
            merged.append(command)
    return tuple(merged)


TURN_KINDS = ("FS90", "F90", "F180", "F45", "F135", "FV90")
"""The smooth turn kinds, each covering its left and right Op."""

_KIND_OF_OP = {
    Op.SEARCH90_LEFT: "FS90", Op.SEARCH90_RIGHT: "FS90",
    Op.TURN90_LEFT: "F90", Op.TURN90_RIGHT: "F90",
    Op.TURN180_LEFT: "F180", Op.TURN180_RIGHT: "F180",
    Op.TURN45_LEFT: "F45", Op.TURN45_RIGHT: "F45",
    Op.TURN135_LEFT: "F135", Op.TURN135_RIGHT: "F135",
    Op.V90_LEFT: "FV90", Op.V90_RIGHT: "FV90",
}


def turn_kind(op: Op) -> str | None:
    """The smooth turn kind of ``op`` ("F90", ...), ``None`` for straights, pivots, STOP."""
    return _KIND_OF_OP.get(op)
