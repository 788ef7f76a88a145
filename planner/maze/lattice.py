"""The half-cell lattice: where each motion command goes, and the walk of a program.

Cell ``(x, y)`` has its centre at ``(2x+1, 2y+1)``; wall midpoints are the lattice points with
one even coordinate (``(2x, 2y+1)`` is the wall west of the cell, ``(2x+1, 2y)`` the wall south
of it); posts (both even) are never visited. A pose is a lattice point and one of eight
headings (0 = north, clockwise in 45 degree steps): orthogonal headings at cell centres,
diagonal headings on wall midpoints, as in kerikun11's ``StepMapSlalom``. Every command is a
walk of half steps through the lattice; it is possible where every wall midpoint it crosses
is open:

* ``F<k>``: 2k half steps ahead; ``F90``: ahead 2, aside 2 (centre to centre, one cell
  across); ``F180``: ahead 2, aside 2, back 2; ``F45``: ahead 2, aside 1 (onto a wall,
  heading diagonally); ``F135``: ahead 2, aside 2, back 1;
* ``FS90``, the small search turn, is taken in the cell where the heading changes, like a
  pivot: aside 2, to the side neighbour's centre. Physically it runs edge to edge inside
  the cell; the half cell it runs out after the turn is the half cell the straight before
  it did not need to run in, so the command's time is the turn's own and consecutive
  corners (staircases) can be run without diagonals;
* from a diagonal pose: ``D<n>`` n wall-to-wall steps; the 45 and 135 degree exits (the
  reverse walks of the entries); ``FV90``: one diagonal step onto the apex wall, across
  it, and one diagonal step at 90 degrees round the post halfway between entry and exit
  (only one side of the two crosses the apex wall: from each diagonal pose one V90).

No command's walk visits a lattice point twice (``tests/test_fastest``). The sim, the
emulator and export use this without the search.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from planner.commands import Command, Op, turn_kind
from planner.errors import InvalidMazeError
from planner.maze.model import Maze, WallState

__all__ = ["DIRS", "Pose", "command_steps", "lattice_open", "start_pose", "trace"]

DIRS = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
"""Unit lattice vectors of the eight headings, north first, clockwise."""

Pose = tuple[int, int, int]


def _sign(op: Op) -> int:
    return 1 if op.eighths > 0 else -1


def _diag_step(x: int, y: int, d: int) -> list[tuple[int, int]]:
    vx, vy = DIRS[d]
    return [(vx, 0), (0, vy)] if x % 2 == 0 else [(0, vy), (vx, 0)]


def command_steps(command: Command, pose: Pose) -> tuple[list[tuple[int, int]], int] | None:
    """The half steps of ``command`` from ``pose`` and the heading after it, or ``None``
    where the command cannot start at such a pose (a diagonal op at a cell centre, ...)."""
    x, y, d = pose
    op = command.op
    along = d % 2 == 0
    if op == Op.STOP:
        return [], d
    if along:
        a = DIRS[d]
        if op == Op.FORWARD:
            return [a] * (2 * command.count), d
        if op.is_pivot:
            return [], (d + op.eighths) % 8
        kind = turn_kind(op)
        if kind is None or kind == "FV90":
            return None
        s = _sign(op)
        c = DIRS[(d + 2 * s) % 8]
        back = (-a[0], -a[1])
        if kind == "FS90":
            return [c, c], (d + 2 * s) % 8
        if kind == "F90":
            return [a, a, c, c], (d + 2 * s) % 8
        if kind == "F180":
            return [a, a, c, c, back, back], (d + 4) % 8
        if kind == "F45":
            return [a, a, c], (d + s) % 8
        if kind == "F135":
            return [a, a, c, c, back], (d + 3 * s) % 8
        return None
    kind = turn_kind(op)
    if op == Op.DIAGONAL:
        steps: list[tuple[int, int]] = []
        px, py = x, y
        for _ in range(command.count):
            part = _diag_step(px, py, d)
            steps += part
            px, py = px + DIRS[d][0], py + DIRS[d][1]
        return steps, d
    if kind in ("F45", "F135"):
        h1, h2 = _diag_step(x, y, d)
        if kind == "F45":
            end = DIRS.index(h2)
            steps = [h1, h2, h2]
        else:
            back = (-h1[0], -h1[1])
            end = DIRS.index(back)
            steps = [h1, h2, h2, back, back]
        change = (end - d) % 8
        want = (op.eighths) % 8
        return (steps, end) if change == want else None
    if kind == "FV90":
        # one diagonal step onto the apex wall, straight across it, and out at 90 degrees:
        # the turn rounds the post halfway between the entry and the exit wall. Only one
        # side crosses the apex wall; the other would bounce back into the cell it came
        # from (and round no post), which no mouse does.
        s = _sign(op)
        d2 = (d + 2 * s) % 8
        first = _diag_step(x, y, d)
        second = _diag_step(x + DIRS[d][0], y + DIRS[d][1], d2)
        if second[0] != first[1]:
            return None
        return first + second, d2
    return None


def lattice_open(maze: Maze) -> np.ndarray:
    """``(2W+1, 2H+1)`` booleans: cell centres True, wall midpoints True when known open."""
    w, h = maze.width, maze.height
    grid = np.zeros((2 * w + 1, 2 * h + 1), bool)
    grid[1::2, 1::2] = True
    grid[1::2, 0::2] = (maze.horizontal_array() == WallState.OPEN).T
    grid[0::2, 1::2] = (maze.vertical_array() == WallState.OPEN).T
    return grid


def trace(program: Iterable[Command], maze: Maze, start: Pose | None = None
          ) -> tuple[list[tuple[int, int]], Pose]:
    """The lattice points a program visits from ``start`` (default: the maze's start pose),
    and its final pose. Raises :class:`InvalidMazeError` where it crosses a wall or a
    command cannot start at its pose."""
    grid = lattice_open(maze)
    pose = start if start is not None else start_pose(maze)
    points = [(pose[0], pose[1])]
    for index, command in enumerate(program):
        walk = command_steps(command, pose)
        if walk is None:
            raise InvalidMazeError(f"command {index + 1} ({command.text}) cannot start at pose {pose}")
        steps, heading = walk
        x, y = pose[0], pose[1]
        for dx, dy in steps:
            x, y = x + dx, y + dy
            if not (0 <= x < grid.shape[0] and 0 <= y < grid.shape[1]) or not grid[x, y]:
                raise InvalidMazeError(f"command {index + 1} ({command.text}) runs into a wall at half-cell point {(x, y)}")
            points.append((x, y))
        pose = (x, y, heading)
    return points, pose


def start_pose(maze: Maze) -> Pose:
    x, y = maze.start
    return (2 * x + 1, 2 * y + 1, 2 * int(maze.start_heading))
