"""Formats that store walls per cell side (binary ``.maz``, mms ``.num``): each inner wall
appears twice, once from each cell, and the two copies may disagree.

The model stores each wall once. Where the copies disagree the wall is kept as a WALL (the
conservative choice: a planner never drives through it) and one ``wall-disagreement``
Problem per wall names both cells.
"""

from __future__ import annotations

import numpy as np

from planner.maze.model import Cell, Heading, Maze, WallState
from planner.words import cell_text
from planner.maze.problems import WALL_DISAGREEMENT, Problem

# sides[x, y, heading] is 1 where cell (x, y) says it has a wall on that side.
Sides = np.ndarray


def walls_from_sides(sides: Sides) -> tuple[np.ndarray, np.ndarray, tuple[Problem, ...]]:
    """Horizontal and vertical wall arrays from per-cell sides, and the disagreements."""
    width, height = sides.shape[0], sides.shape[1]
    north = sides[:, :, Heading.NORTH].T.astype(bool)  # [y, x]
    east = sides[:, :, Heading.EAST].T.astype(bool)
    south = sides[:, :, Heading.SOUTH].T.astype(bool)
    west = sides[:, :, Heading.WEST].T.astype(bool)
    horizontal = np.zeros((height + 1, width), np.uint8)
    vertical = np.zeros((height, width + 1), np.uint8)
    horizontal[0, :] = south[0, :]
    horizontal[height, :] = north[height - 1, :]
    horizontal[1:height, :] = south[1:, :] | north[:-1, :]
    vertical[:, 0] = west[:, 0]
    vertical[:, width] = east[:, width - 1]
    vertical[:, 1:width] = west[:, 1:] | east[:, :-1]
    problems: list[Problem] = []
    for y, x in zip(*np.nonzero(south[1:, :] != north[:-1, :])):
        below, above = (int(x), int(y)), (int(x), int(y) + 1)
        says = "north" if north[y, x] else "south"
        problems.append(_disagreement(below, above, below if says == "north" else above,
                                      Heading.NORTH if says == "north" else Heading.SOUTH))
    for y, x in zip(*np.nonzero(west[:, 1:] != east[:, :-1])):
        left, right = (int(x), int(y)), (int(x) + 1, int(y))
        problems.append(_disagreement(left, right, left if east[y, x] else right,
                                      Heading.EAST if east[y, x] else Heading.WEST))
    problems.sort(key=lambda p: p.cells)
    return horizontal, vertical, tuple(problems)


def _disagreement(a: Cell, b: Cell, claimant: Cell, side: Heading) -> Problem:
    other = b if claimant == a else a
    return Problem(WALL_DISAGREEMENT,
                   f"the wall between {cell_text(a)} and {cell_text(b)}: {cell_text(claimant)} has a wall "
                   f"on its {side.name.lower()} side, {cell_text(other)} has none (kept as a wall)", (a, b))


def sides_from_maze(maze: Maze) -> Sides:
    """Per-cell sides (1 = wall) of a maze with no unknown walls: both copies agree."""
    wall = WallState.WALL
    h = maze.horizontal_array() == wall  # [j, x]: the wall south of row j
    v = maze.vertical_array() == wall    # [y, i]: the wall west of column i
    sides = np.zeros((maze.width, maze.height, 4), np.uint8)  # one array op per side
    sides[:, :, Heading.NORTH] = h[1:, :].T
    sides[:, :, Heading.SOUTH] = h[:-1, :].T
    sides[:, :, Heading.EAST] = v[:, 1:].T
    sides[:, :, Heading.WEST] = v[:, :-1].T
    return sides
