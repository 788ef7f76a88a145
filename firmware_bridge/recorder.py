"""Telemetry rows as they arrive: the board's telemetry plus the host's prediction and pose.

Writes ``timing_data/<robot>/<run-id>.csv`` in the schema of :mod:`planner.timing.telemetry`, one
row per executed command, flushed as it arrives.
"""

from __future__ import annotations

import math
import os
import secrets
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from export.program import Program
from planner.commands import Command
from planner.maze.lattice import command_steps, lattice_open, start_pose
from planner.maze import Maze
from planner.words import cell_text
from planner.timing.telemetry import TelemetryRow, TelemetryWriter, telemetry_path
from planner.timing import MotionContext, TimingModel, try_duration
from protocol.config import POSE_UNKNOWN, TELEMETRY_CRASHED, walls_letters
from protocol.errors import OpcodeError
from protocol.opcodes import LENGTH, decode_command


def new_run_id() -> str:
    """``<UTC yyyymmddThhmmssZ>-<4 hex>``: sortable by time, unique across hosts."""
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + "-" + secrets.token_hex(2)


@dataclass(frozen=True)
class Expected:
    """What the host expects of one command of the program."""

    command: Command
    previous: Command | None
    next: Command | None
    entry_speed: float | None
    exit_speed: float | None
    diagonal: int
    predicted_s: float | None
    pose: tuple[int, int, int] | None


def expectations(program: Program, model: TimingModel | None, maze: Maze | None) -> list[Expected]:
    """Per command: context, predicted duration (as ``planner.timing.program.time_program`` times
    it) and the pose after it (traced through ``maze``; None from the first impossible move)."""
    commands = program.commands
    out: list[Expected] = []
    speed = model.start_speed if model else None
    grid = lattice_open(maze) if maze is not None else None
    pose: tuple[int, int, int] | None = start_pose(maze) if maze is not None else None
    eighths = 0
    for i, command in enumerate(commands):
        previous = commands[i - 1] if i else None
        following = commands[i + 1] if i + 1 < len(commands) else None
        diagonal = eighths % 2
        entry = exit_ = predicted = None
        if model is not None and speed is not None:
            exit_ = model.entry_speed(following) if command.op.is_straight else 0.0
            predicted = try_duration(command, MotionContext(speed, exit_, previous, bool(diagonal)), model)
            predicted = None if math.isinf(predicted) else predicted
            entry = speed
            exit_ = model.exit_speed(command, speed, exit_)
            speed = exit_
        eighths += command.op.eighths
        if pose is not None and grid is not None:
            walk = command_steps(command, pose)
            if walk is None:
                pose = None
            else:
                x, y = pose[0], pose[1]
                for dx, dy in walk[0]:
                    x, y = x + dx, y + dy
                    if not (0 <= x < grid.shape[0] and 0 <= y < grid.shape[1]) or not grid[x, y]:
                        break
                else:
                    pose = (x, y, walk[1])
                    out.append(Expected(command, previous, following, entry, exit_, diagonal, predicted, pose))
                    continue
                pose = None
        out.append(Expected(command, previous, following, entry, exit_, diagonal, predicted, None))
    return out


def _opcode_text(opcode: int) -> str:
    if LENGTH.get(opcode) == 1:
        try:
            return decode_command(bytes((opcode,))).text
        except OpcodeError:
            pass
    return f"?{opcode:02x}"


class TelemetryRecorder:
    """Turns the board's telemetry into schema rows, written at once."""

    def __init__(self, root: str | os.PathLike[str] = "timing_data", robot: str = "emulator", *,
                 run_id: str | None = None, timing: TimingModel | None = None, timing_name: str = "",
                 profile: str = "", maze: Maze | None = None) -> None:
        self.run_id = run_id or new_run_id()
        self.robot = robot
        self.path: Path = telemetry_path(root, robot, self.run_id)
        self.timing = timing
        self.timing_name = timing_name or (timing.name if timing else "")
        self.profile = profile
        self.maze = maze
        self._writer: TelemetryWriter | None = None
        self._expected: list[Expected] = []
        self._program: Program | None = None
        self._source = "stream"
        self._offset = 0
        self.rows = 0
        self.last: TelemetryRow | None = None

    def begin(self, source: str, program: Program | None, *, offset: int = 0) -> None:
        """A new stream or program run: telemetry index ``i`` is program command ``i + offset``."""
        self._source = source
        self._program = program
        self._offset = offset
        self._expected = expectations(program, self.timing, self.maze) if program is not None else []

    def _open(self) -> TelemetryWriter:
        if self._writer is None:
            self._writer = TelemetryWriter(self.path)
        return self._writer

    def record(self, telemetry: Any) -> TelemetryRow:
        """One telemetry message as a row. The pose, sensed walls and crash flag are the
        board's own (SPEC.md section 5, telemetry); a board that reports no pose gets the pose
        traced from the program and the maze, when the recorder knows both."""
        source = "stream" if telemetry.source == 0 else "program"
        index = telemetry.index + (self._offset if source == self._source else 0)
        expected = self._expected[index] if 0 <= index < len(self._expected) else None
        command = expected.command.text if expected else _opcode_text(telemetry.opcode)
        reported = (telemetry.x, telemetry.y, telemetry.heading)
        pose = reported if POSE_UNKNOWN not in reported else (expected.pose if expected else None)
        walls, _ = walls_letters(telemetry.walls)
        crashed = bool(telemetry.flags & TELEMETRY_CRASHED)
        row = TelemetryRow(
            run_id=self.run_id, robot=self.robot,
            source=source,
            index=index, opcode=f"0x{telemetry.opcode:02x}", command=command,
            measured_s=telemetry.duration_ticks / 1000.0,
            previous=expected.previous.text if expected and expected.previous else "",
            next=expected.next.text if expected and expected.next else "",
            entry_speed=expected.entry_speed if expected else None,
            exit_speed=expected.exit_speed if expected else None,
            diagonal=expected.diagonal if expected else None,
            predicted_s=expected.predicted_s if expected else None,
            start_tick_ms=telemetry.start_tick,
            speed_mm_s=telemetry.speed_mm_s, position_error_mm=telemetry.position_error_mm,
            x=pose[0] if pose else None, y=pose[1] if pose else None,
            heading=pose[2] if pose else None, walls=walls, crashed=int(crashed),
            timing=self.timing_name, profile=self.profile, received_at=time.time())
        self._open().write(row)
        self.rows += 1
        self.last = row
        return row

    def where(self, index: int) -> str:
        """`` near cell (x, y)``: the last pose the program reached before ``index``."""
        for i in range(min(index, len(self._expected)) - 1, -1, -1):
            pose = self._expected[i].pose
            if pose is not None:
                x, y, _ = pose
                return f", after cell ({(x - 1) // 2}, {(y - 1) // 2})" if x % 2 and y % 2 else ""
        if self.maze is not None and index == 0:
            return f", at the start cell {cell_text(self.maze.start)}"
        return ""

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
