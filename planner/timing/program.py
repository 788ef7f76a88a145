"""The timing of any program under a timing model, command by command.

The planner weighs its edges with the same :func:`planner.timing.duration` this uses, so
``time_program(plan.program) == plan.time_s`` exactly; the sim, the emulator and calibration
time programs here without the search.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from planner.commands import Command, Op
from planner.timing.model import MotionContext, TimingModel, duration

__all__ = ["ProgramTiming", "time_program"]


@dataclass(frozen=True)
class ProgramTiming:
    """A program's predicted time and each command's share."""

    time_s: float
    breakdown: tuple[tuple[Command, float], ...]
    program: tuple[Command, ...]


def time_program(program: Iterable[Command], model: TimingModel, *, diagonal_at: Sequence[bool] | None = None
                 ) -> ProgramTiming:
    """Time ``program`` under ``model``: from ``model.start_speed``; a straight exits at the
    entry speed of the command after it (a turn's speed, rest before a pivot, STOP or
    another straight, ``end_speed`` at the end); a STOP is appended when the program ends
    faster than ``end_speed``. ``diagonal_at[i]``: command i starts on a diagonal (only
    changes the braking rate of turns and STOP; derived from the commands when omitted)."""
    commands = list(program)
    if diagonal_at is None:
        diagonal_at = _diagonal_flags(commands)
    speed = model.start_speed
    previous: Command | None = None
    breakdown: list[tuple[Command, float]] = []
    total = 0.0
    for index, command in enumerate(commands):
        following = commands[index + 1] if index + 1 < len(commands) else None
        exit_ = model.entry_speed(following) if command.op.is_straight else 0.0
        context = MotionContext(speed, exit_, previous, bool(diagonal_at[index]))
        t = duration(command, context, model)
        breakdown.append((command, t))
        total += t
        speed = model.exit_speed(command, speed, exit_)
        previous = command
    if speed > model.end_speed:
        stop = Command(Op.STOP)
        t = duration(stop, MotionContext(speed, 0.0, previous, bool(commands) and _ends_diagonal(commands)), model)
        breakdown.append((stop, t))
        commands.append(stop)
        total += t
    return ProgramTiming(total, tuple(breakdown), tuple(commands))


def _diagonal_flags(commands: Sequence[Command]) -> list[bool]:
    """Whether each command starts with a diagonal heading (from the heading changes)."""
    flags = []
    eighths = 0
    for command in commands:
        flags.append(eighths % 2 == 1)
        eighths += command.op.eighths
    return flags


def _ends_diagonal(commands: Sequence[Command]) -> bool:
    return sum(c.op.eighths for c in commands) % 2 == 1
