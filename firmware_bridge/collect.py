"""Drive a mouse (a board or the emulator) through runs and log their telemetry.

A thin layer over :class:`~firmware_bridge.session.Session` and
:class:`~firmware_bridge.recorder.TelemetryRecorder` for calibration: :func:`stream_logged`
streams one program as one run (its own run id, so its CSV is one whole route),
:func:`collect` streams the calibration run plan (``planner.timing.collect``) built for the area the
mouse stands in. :func:`emulator_link` opens the in-process emulator on a maze with a truth.
Added for issue 12 (calibration) in its own module, leaving the bridge's modules unchanged.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from export.program import Program, compile_program
from firmware_bridge.emulator import Emulator, EmulatorConfig, Truth
from firmware_bridge.links.base import Link
from firmware_bridge.links.emu import EmuLink
from firmware_bridge.recorder import TelemetryRecorder
from firmware_bridge.session import Session, SessionStats
from planner.timing.collect import collection_program
from planner.commands import Command
from planner.maze import Maze
from planner.timing import TimingModel


@dataclass(frozen=True)
class LoggedRun:
    """One streamed run: the program, the session's counters and the telemetry file."""

    program: Program
    stats: SessionStats
    path: Path
    run_id: str


def emulator_link(maze: Maze, truth: Truth, *, seed: int = 1, label: str = "emu://calibration") -> EmuLink:
    """The emulator on ``maze`` with hidden ``truth``, in virtual time."""
    emulator = Emulator(maze, truth, EmulatorConfig(seed=seed))
    return EmuLink("emu://?maze=" + label.removeprefix("emu://"), emulator=emulator)


def stream_logged(link: Link, program: Program | tuple[Command, ...], *, maze: Maze | None,
                  timing: TimingModel | None, root: str | os.PathLike[str], robot: str,
                  run_id: str | None = None, timing_name: str = "", profile: str = "",
                  on_progress: Callable[[int, int], None] | None = None) -> LoggedRun:
    """Stream ``program`` over ``link`` as one run, every command's telemetry written to
    ``root/robot/<run_id>.csv`` as it arrives (predictions under ``timing``)."""
    if not isinstance(program, Program):
        program = compile_program(program)
    recorder = TelemetryRecorder(root, robot, run_id=run_id, timing=timing,
                                 timing_name=timing_name or (timing.name if timing else ""),
                                 profile=profile, maze=maze)
    session = Session(link, recorder=recorder, on_progress=on_progress)
    try:
        stats = session.stream(program)
    finally:
        session.close()
        recorder.close()
    return LoggedRun(program, stats, recorder.path, recorder.run_id)


def collect(link: Link, area: Maze, model: TimingModel, *, root: str | os.PathLike[str], robot: str,
            run_id: str | None = None, seed: int = 1, repeats: int = 1, max_cells: int | None = None,
            max_segments: int = 12, kinds: Any = None, pivots: bool = True,
            on_progress: Callable[[int, int], None] | None = None) -> LoggedRun:
    """Stream the calibration run plan for ``area`` (the mouse at its start, facing its start
    heading) and log it; ``model`` supplies the turn kinds and cruise speeds to excite."""
    program = collection_program(area, model, repeats=repeats, seed=seed, max_cells=max_cells,
                                 max_segments=max_segments, kinds=kinds, pivots=pivots)
    return stream_logged(link, program, maze=area, timing=model, root=root, robot=robot,
                         run_id=run_id or None, profile="calibration", on_progress=on_progress)
