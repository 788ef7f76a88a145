"""The mms ``.num`` format: one line per cell, ``X Y N E S W``, each wall 0 or 1.

The size is one more than the largest X and Y; every cell must be listed exactly once.
Each inner wall appears twice (once per cell); there is no start or goal information.
mms's own text ``.maz`` files are this format too (the reader sniffs content, not names).
"""

from __future__ import annotations

import re

import numpy as np

from planner.errors import MazeFormatError
from planner.maze.formats.common import MazeWriteError
from planner.maze.formats.sides import sides_from_maze, walls_from_sides
from planner.maze.model import MAX_SIZE, Cell, Maze
from planner.words import cell_text
from planner.maze.problems import Problem

_TOKEN = re.compile(r"\S+")


def parse_num(text: str) -> tuple[Maze, tuple[Problem, ...]]:
    """The maze listed in ``text``, and its wall disagreements."""
    entries: dict[Cell, tuple[int, tuple[int, int, int, int]]] = {}
    last_line = 0
    for number, line in enumerate(text.split("\n"), 1):
        tokens = list(_TOKEN.finditer(line))
        if not tokens:
            continue
        last_line = number
        if len(tokens) != 6:
            column = tokens[6].start() + 1 if len(tokens) > 6 else len(line.rstrip()) + 1
            raise MazeFormatError(f"expected 6 numbers 'X Y N E S W', found {len(tokens)}",
                                  line=number, column=column)
        values = []
        for index, token in enumerate(tokens):
            word = token.group()
            if not word.isdigit() or not word.isascii():
                raise MazeFormatError(f"stray {word!r}: expected a whole number",
                                      line=number, column=token.start() + 1)
            value = int(word)
            if index < 2 and value >= MAX_SIZE:
                raise MazeFormatError(f"coordinate {value} is outside a maze of at most "
                                      f"{MAX_SIZE}x{MAX_SIZE} cells", line=number,
                                      column=token.start() + 1)
            if index >= 2 and value > 1:
                raise MazeFormatError(f"wall value {word!r} is not 0 or 1", line=number,
                                      column=token.start() + 1)
            values.append(value)
        cell = (values[0], values[1])
        if cell in entries:
            raise MazeFormatError(f"cell {cell_text(cell)} is listed twice (first on line "
                                  f"{entries[cell][0]})", line=number, column=tokens[0].start() + 1)
        entries[cell] = (number, (values[2], values[3], values[4], values[5]))
    if not entries:
        raise MazeFormatError("no maze: the file holds only blank lines", line=1)
    width = 1 + max(x for x, _ in entries)
    height = 1 + max(y for _, y in entries)
    missing = [(x, y) for y in range(height) for x in range(width) if (x, y) not in entries]
    if missing:
        raise MazeFormatError(f"{len(missing)} of the {width}x{height} cells are not listed, "
                              f"the first {cell_text(missing[0])}", line=last_line)
    sides = np.zeros((width, height, 4), np.uint8)
    for (x, y), (_, walls) in entries.items():
        sides[x, y] = walls
    horizontal, vertical, problems = walls_from_sides(sides)
    return Maze.from_arrays(horizontal, vertical), problems


def dump_num(maze: Maze) -> bytes:
    """The ``.num`` text of a maze with every wall known, cells by column as mms writes them
    (start and goals are not stored)."""
    if maze.has_unknown_walls():
        raise MazeWriteError("the .num format cannot hold unknown walls "
                               "(use maze.known() to take them as walls)")
    sides = sides_from_maze(maze)
    lines = [f"{x} {y} " + " ".join(str(int(v)) for v in sides[x, y])
             for x in range(maze.width) for y in range(maze.height)]
    return ("\n".join(lines) + "\n").encode("ascii")
