"""Telemetry records into runs: each run's steps in their context, and what was measured.

Records: one row per executed command (``source`` ``stream`` or ``program``), or one row per
whole route (``source`` ``route``: ``command`` holds the route's program text, ``measured_s``
its total time; see ``timing_data/README.md``). Consecutive command rows of one file form a
run; a run restarts where the index stops increasing.

:class:`CalibrationError` lives here, in the package's lowest module: every other module raises
it for records or a model it cannot use, naming the file and line where known.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from planner.commands import Command, ProgramSyntaxError, parse_program
from planner.errors import PlannerError
from planner.timing.telemetry import SCHEMA_VERSION, TelemetryFormatError, TelemetryRow, read_telemetry


ROUTE_SOURCE = "route"
"""``source`` of a whole-route summary record (one row = one route's total time)."""


class CalibrationError(PlannerError, ValueError):
    """Telemetry that cannot be calibrated from: names the file (and line) when known."""

    def __init__(self, message: str, *, path: str | None = None, line: int | None = None) -> None:
        self.reason = message
        self.path = path
        self.line = line
        where = "" if path is None else path + (f":{line}" if line is not None else "") + ": "
        super().__init__(where + message)


@dataclass(frozen=True)
class Step:
    """One command of a run, in its context (texts as the telemetry writes them)."""

    command: Command
    previous: Command | None
    next: Command | None
    diagonal: bool
    driving_s: float


@dataclass(frozen=True)
class Run:
    """Consecutive records of one run: its steps and what was measured.

    Command runs: one measured duration per step. Route records: ``total_s`` only."""

    path: str
    run_id: str
    robot: str
    source: str
    steps: tuple[Step, ...]
    measured: tuple[float, ...] = ()
    lines: tuple[int, ...] = ()
    total_s: float | None = None

    @property
    def key(self) -> str:
        """``run_id`` plus the first line, unique across the files read."""
        return f"{self.run_id}@{Path(self.path).name}:{self.lines[0] if self.lines else 0}"

    @property
    def measured_total(self) -> float:
        return self.total_s if self.total_s is not None else float(sum(self.measured))

    @property
    def is_route(self) -> bool:
        return self.source == ROUTE_SOURCE


def _parse_one(text: str, where: tuple[str, int], column: str) -> Command | None:
    if not text:
        return None
    try:
        commands = parse_program(text)
    except ProgramSyntaxError as error:
        raise CalibrationError(f"column {column!r}: {error}", path=where[0], line=where[1]) from None
    if len(commands) != 1:
        raise CalibrationError(f"column {column!r}: {text!r} is not one command",
                               path=where[0], line=where[1])
    return commands[0]


def route_steps(program: Sequence[Command]) -> tuple[Step, ...]:
    """The steps of a whole program run from rest, as ``time_program`` runs it."""
    steps = []
    eighths = 0
    for i, command in enumerate(program):
        steps.append(Step(command, program[i - 1] if i else None,
                          program[i + 1] if i + 1 < len(program) else None, eighths % 2 == 1, 0.0))
        eighths += command.op.eighths
    return tuple(steps)


def runs_from_rows(rows: Sequence[TelemetryRow], path: str, *, first_line: int = 2) -> list[Run]:
    """Split one file's rows into runs (checked: schema, positive durations, commands)."""
    runs: list[Run] = []
    current: list[tuple[int, TelemetryRow]] = []

    def close() -> None:
        if current:
            runs.append(_command_run(current, path))
            current.clear()

    for offset, row in enumerate(rows):
        line = first_line + offset
        if row.schema != SCHEMA_VERSION:
            raise CalibrationError(f"telemetry schema {row.schema} is not {SCHEMA_VERSION} (this "
                                   "program reads schema 1 only)", path=path, line=line)
        if not (row.measured_s >= 0) or math.isinf(row.measured_s):
            raise CalibrationError(f"measured_s {row.measured_s!r} is not a duration >= 0",
                                   path=path, line=line)
        if row.source == ROUTE_SOURCE:
            close()
            try:
                program = parse_program(row.command)
            except ProgramSyntaxError as error:
                raise CalibrationError(f"route record: {error}", path=path, line=line) from None
            if not program or row.measured_s <= 0:
                raise CalibrationError("route record needs a program and a total measured_s > 0",
                                       path=path, line=line)
            runs.append(Run(path, row.run_id, row.robot, row.source, route_steps(program),
                            lines=(line,), total_s=row.measured_s))
            continue
        if row.source not in ("stream", "program"):
            raise CalibrationError(f"source {row.source!r} is not stream, program or route",
                                   path=path, line=line)
        last = current[-1][1] if current else None
        if last is not None and (row.index <= last.index or row.source != last.source
                                 or row.run_id != last.run_id):
            close()
        current.append((line, row))
    close()
    return runs


def _command_run(items: Sequence[tuple[int, TelemetryRow]], path: str) -> Run:
    steps: list[Step] = []
    measured: list[float] = []
    lines: list[int] = []
    driving = 0.0
    eighths = 0
    for line, row in items:
        where = (path, line)
        command = _parse_one(row.command, where, "command")
        assert command is not None  # required column, never empty
        if row.crashed:  # partial motion into a wall: nothing after it is a clean measurement
            break
        previous = _parse_one(row.previous, where, "previous")
        following = _parse_one(row.next, where, "next")
        diagonal = bool(row.diagonal) if row.diagonal is not None else eighths % 2 == 1
        steps.append(Step(command, previous, following, diagonal, driving))
        measured.append(row.measured_s)
        lines.append(line)
        driving += row.measured_s
        eighths += command.op.eighths
    first = items[0][1]
    return Run(path, first.run_id, first.robot, first.source, tuple(steps), tuple(measured), tuple(lines))


def read_runs(paths: Iterable[str | os.PathLike[str]], *, robot: str | None = None) -> list[Run]:
    """The runs of telemetry CSVs; errors name the file and line. Every record must be of one
    robot: ``robot`` when given, else the first file's."""
    runs: list[Run] = []
    seen_robot = robot
    for raw in paths:
        path = str(raw)
        try:
            rows = read_telemetry(path)
        except FileNotFoundError:
            raise CalibrationError("no such telemetry file", path=path) from None
        except IsADirectoryError:
            raise CalibrationError("is a folder; give the CSV files in it", path=path) from None
        except (PermissionError, OSError) as error:
            raise CalibrationError(f"cannot read: {error.strerror or error}", path=path) from None
        except UnicodeDecodeError:
            raise CalibrationError("not UTF-8 text (is it a telemetry CSV?)", path=path) from None
        except TelemetryFormatError as error:
            located = CalibrationError(_located(str(error), path))
            located.path = path
            raise located from None
        if not rows:
            raise CalibrationError("no telemetry records (empty file, or a header only)", path=path)
        for offset, row in enumerate(rows):
            if seen_robot is None:
                seen_robot = row.robot
            elif row.robot != seen_robot:
                raise CalibrationError(
                    f"record of robot {row.robot!r}, not {seen_robot!r}: calibrate one robot at a time",
                    path=path, line=offset + 2)
        runs += runs_from_rows(rows, path)
    return runs


def _located(message: str, path: str) -> str:
    return message if message.startswith(path) else f"{path}: {message}"
