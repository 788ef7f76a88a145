"""The binary ``.maz`` format of micromouseonline's maze_tool.

N x N bytes (256 for 16x16, 1024 for 32x32); byte ``i`` is cell ``(i // N, i % N)`` and its
bits are the walls 0x01 north, 0x02 east, 0x04 south, 0x08 west. Each inner wall is stored
on both sides; there is no start, goal or unknown-wall information (the reader gives the
start (0, 0) and the classic centre 2x2 goal).
"""

from __future__ import annotations

import numpy as np

from planner.errors import MazeFormatError
from planner.maze.formats.common import MazeWriteError
from planner.maze.formats.sides import sides_from_maze, walls_from_sides
from planner.maze.model import Maze
from planner.words import cell_text
from planner.maze.problems import Problem

SIZES = {256: 16, 1024: 32}
_BITS = np.array([0x01, 0x02, 0x04, 0x08], np.uint8)  # N, E, S, W: Heading order


def parse_maz(data: bytes) -> tuple[Maze, tuple[Problem, ...]]:
    """The maze in a 256- or 1024-byte ``.maz`` file, and its wall disagreements."""
    n = SIZES.get(len(data))
    if n is None:
        raise MazeFormatError(f"a binary .maz file is 256 (16x16) or 1024 (32x32) bytes, "
                              f"this one is {len(data)}")
    cells = np.frombuffer(data, np.uint8)
    bad = np.nonzero(cells > 0x0F)[0]
    if bad.size:
        i = int(bad[0])
        raise MazeFormatError(f"not a binary .maz: byte {i} (cell {cell_text((i // n, i % n))}) is 0x{cells[i]:02x}: "
                              ".maz bytes hold four wall bits (0x00..0x0f)")
    sides = (cells.reshape(n, n)[:, :, None] & _BITS) != 0  # [x, y, heading]
    horizontal, vertical, problems = walls_from_sides(sides)
    return Maze.from_arrays(horizontal, vertical), problems


def dump_maz(maze: Maze) -> bytes:
    """The ``.maz`` bytes of a 16x16 or 32x32 maze with every wall known (start and goals
    are not stored)."""
    if maze.width != maze.height or maze.width not in SIZES.values():
        raise MazeWriteError(f"the .maz format holds 16x16 or 32x32 mazes, not "
                               f"{maze.width}x{maze.height}")
    if maze.has_unknown_walls():
        raise MazeWriteError("the .maz format cannot hold unknown walls "
                               "(use maze.known() to take them as walls)")
    sides = sides_from_maze(maze)
    cells = (sides * _BITS).sum(axis=2).astype(np.uint8)  # [x, y]
    return cells.tobytes()
