"""The exact fastest-time planner: the public entry, the choice of search and the finish.

Geometry is :mod:`planner.maze.lattice` (a walk of half steps per command), the time of a
program :mod:`planner.timing.program`.

The planner is Dijkstra over states (pose, speed, whether a straight just ended:
:mod:`planner.route.fastest_states`) whose edges are single commands, each weighed with the
timing model's tables (:func:`planner.timing.tables.motion_tables`, asked once per model and
profile): the same :func:`planner.timing.duration` numbers :func:`time_program` adds up, so
``time_program(plan.program) == plan.time_s`` exactly. A straight's exit speed is the entry
speed of the command after it, which the state carries; programs never put two straights
in a row, and STOP only where the mouse moves. Where every turn of the profile runs at the
run's start and end speed and there are no pivots (kerikun11's model), the speed layers
collapse into one: stopping can only lose time there, and a straight split in two is never
faster than the whole one. As some fastest program never runs two straights in a row,
straights are only added from states another command (or the start) enters to states
another command leaves (or goals).

Two searches, one per module, give the same plans:

* :mod:`planner.route.fastest_kernel`, compiled with numba (the default): Dijkstra over
  this graph without building it, each settled state generating its commands from
  maze-independent tables;
* :mod:`planner.route.fastest_graph`: the graph built with numpy (from the lattice arrays of
  :mod:`planner.route.fastest_lattice`) and searched with scipy's C Dijkstra, where numba is
  missing or ``MICROMOUSE_PLANNER=scipy``; the oracle the kernel is tested against.

``tests/test_fastest`` proves the planner exact against a brute force over programs on small
mazes, and the two searches equal.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable

import numpy as np

from planner.commands import Command, count_turns, merge_straights, turn_degrees
from planner.errors import InvalidMazeError, TimingModelError
from planner.maze.lattice import Pose, command_steps, start_pose
from planner.route.fastest_states import Found
from planner.route.model import Route
from planner.maze import Cell, Heading, Maze, WallState
from planner.timing.profiles import Profile
from planner.timing.program import time_program
from planner.timing.tables import MotionTables, motion_tables
from planner.timing import TimingModel

__all__ = ["FastestPlan", "fastest_on_route", "plan_fastest"]


# --------------------------------------------------------------------------- the plan

@dataclass(frozen=True)
class FastestPlan:
    """The fastest program from the start to a goal cell, its cells and its timing."""

    route: Route
    program: tuple[Command, ...]
    time_s: float
    breakdown: tuple[tuple[Command, float], ...]
    profile: str
    timing: str

    @property
    def turns(self) -> int:
        """The program's turns (:func:`planner.commands.count_turns`), not the zig-zag of
        the cells a diagonal passes."""
        return count_turns(self.program)

    @property
    def turn_degrees(self) -> int:
        """The program's total absolute heading change, in degrees."""
        return turn_degrees(self.program)

def plan_fastest(maze: Maze, model: TimingModel, profile: str | Profile = "pivot") -> FastestPlan:
    """The exact minimum-time program from the start (at its centre, facing
    ``maze.start_heading``, at ``model.start_speed``) to the centre of any goal cell, using
    only the profile's commands and known-open walls (unknown walls count as walls)."""
    return _plan(maze, model, profile, compiled=_use_kernel())


def _plan(maze: Maze, model: TimingModel, profile: str | Profile, *, compiled: bool) -> FastestPlan:
    """:func:`plan_fastest` by the compiled search or by the scipy graph (the tests run both)."""
    tables = motion_tables(model, profile)  # the one visit to the timing model (cached)
    maze = maze.known()
    if compiled:
        from planner.route.fastest_kernel import solve
    else:
        from planner.route.fastest_graph import solve
    return _finish(maze, tables, solve(maze, tables))


def _use_kernel() -> bool:
    """Whether to search with the compiled kernel (:mod:`planner.route.fastest_kernel`): where
    numba is installed and ``MICROMOUSE_PLANNER`` is not ``scipy`` (the graph built with numpy
    and searched by scipy, kept as the reference the kernel is tested against)."""
    global _KERNEL
    if _KERNEL is None:
        if os.environ.get("MICROMOUSE_PLANNER", "") == "scipy":
            return False
        try:
            import planner.route.fastest_kernel  # noqa: F401  (numba: about a second, once per process)
        except (ImportError, RuntimeError, OSError):
            # no numba, or no writable place for its cache (numba refuses cache=True then):
            # the scipy search gives the same plans, only slower
            _KERNEL = False
        else:
            _KERNEL = True
    return _KERNEL


_KERNEL: bool | None = None


def compile_kernel() -> bool:
    """Compile (or load from numba's disk cache) the planner's kernel now, by planning a
    tiny maze; False where numba is not installed (the planner then uses scipy)."""
    if not _use_kernel():
        return False
    from planner.timing import load_timing

    plan_fastest(Maze.empty(2, 2, goals=[(1, 1)]), load_timing("kerikun-halfsize"), "diagonal")
    return True


def fastest_on_route(maze: Maze, route: Route, model: TimingModel, profile: str | Profile = "pivot"
                     ) -> FastestPlan:
    """The fastest run of a given route: the planner on a maze whose only open walls are
    the ones the route passes (how fast the BFS route can be run with the profile)."""
    h = np.ones((maze.height + 1, maze.width), np.uint8)
    v = np.ones((maze.height, maze.width + 1), np.uint8)
    for a, b in zip(route.cells, route.cells[1:]):
        if a[0] == b[0]:
            h[max(a[1], b[1]), a[0]] = WallState.OPEN
        else:
            v[a[1], max(a[0], b[0])] = WallState.OPEN
    corridor = Maze.from_arrays(h, v, start=maze.start, goals=maze.goals,
                                start_heading=route.start_heading)
    return plan_fastest(corridor, model, profile)


# --------------------------------------------------------------------------- the finish

def _finish(maze: Maze, tables: MotionTables, found: Found) -> FastestPlan:
    """The plan from the commands of a best path: straights that a tie put in a row merged
    (and the program re-timed then, as where it ends faster than the end speed); its time
    checked against the search's."""
    model = tables.model
    breakdown = found.breakdown
    program = tuple(command for command, _ in breakdown)
    merged = merge_straights(program) if found.straights_in_a_row else program
    if merged != program or (program and program[-1].op.is_straight is False
                             and tables.exit_speeds[program[-1].op] > model.end_speed):
        timing = time_program(merged, model)  # rare: re-time what changed
        breakdown, program, total = list(timing.breakdown), timing.program, timing.time_s
    else:
        total = 0.0
        for _, t in breakdown:  # the order and the numbers time_program uses
            total += t
    if not math.isclose(total, found.planned, rel_tol=1e-9, abs_tol=1e-9):
        raise TimingModelError(f"internal: planned {found.planned} s but the program times {total} s")
    route = found.route
    if route is None:  # (merging straights and a final STOP leave the cells as they are)
        route = _route_of_program(program, start_pose(maze), maze.start_heading)
    return FastestPlan(route, program, total, tuple(breakdown), tables.profile.name, model.name)


@lru_cache(maxsize=4096)
def _command_centres(command: Command, px: int, py: int, d: int
                     ) -> tuple[tuple[tuple[int, int], ...], int, int, int]:
    """The cell centres ``command`` passes from a pose of parity (px, py) heading ``d``, as
    lattice offsets from its start, and its end offset and heading (``command_steps`` only
    depends on the parity of the start, so this is cached per command and start class)."""
    walk = command_steps(command, (px, py, d))
    if walk is None:
        raise InvalidMazeError(f"{command.text} cannot start at pose {(px, py, d)}")
    centres = []
    x = y = 0
    for dx, dy in walk[0]:
        x, y = x + dx, y + dy
        if (px + x) & (py + y) & 1:
            centres.append((x, y))
    return tuple(centres), x, y, walk[1]


def _route_of_program(program: Iterable[Command], pose: Pose, start_heading: Heading) -> Route:
    """:func:`route_of` (:func:`trace`'s points) for a program the planner made: a valid walk
    by construction, so neither walls nor neighbouring cells are re-checked (a hot path)."""
    x, y, d = pose
    cells: list[Cell] = [((x - 1) // 2, (y - 1) // 2)]  # the start pose is a cell centre
    for command in program:
        centres, ex, ey, d = _command_centres(command, x & 1, y & 1, d)
        for ox, oy in centres:
            cell = ((x + ox - 1) // 2, (y + oy - 1) // 2)
            if cell != cells[-1]:
                cells.append(cell)
        x, y = x + ex, y + ey
    route = object.__new__(Route)
    object.__setattr__(route, "cells", tuple(cells))
    object.__setattr__(route, "start_heading", start_heading)
    return route


