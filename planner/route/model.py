"""A route through the maze as a value: the cells visited, and its pivot-turn program."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from planner.commands import Command, Op, forward, merge_straights
from planner.errors import InvalidMazeError
from planner.maze import Cell, Heading

_PIVOT_FOR_QUARTERS = {1: Op.PIVOT_RIGHT, 2: Op.PIVOT_AROUND, 3: Op.PIVOT_LEFT}


@dataclass(frozen=True)
class Route:
    """Cells from start to goal, each a neighbour of the one before, and the start heading."""

    cells: tuple[Cell, ...]
    start_heading: Heading

    def __post_init__(self) -> None:
        if not self.cells:
            raise InvalidMazeError("a route visits at least its start cell")
        object.__setattr__(self, "cells", tuple((int(x), int(y)) for x, y in self.cells))
        for a, b in zip(self.cells, self.cells[1:]):
            Heading.between(a, b)  # raises unless neighbours

    @property
    def start(self) -> Cell:
        return self.cells[0]

    @property
    def end(self) -> Cell:
        return self.cells[-1]

    @property
    def moves(self) -> int:
        """Cell-to-cell steps."""
        return len(self.cells) - 1

    def headings(self) -> tuple[Heading, ...]:
        """The heading of each step."""
        return tuple(Heading.between(a, b) for a, b in zip(self.cells, self.cells[1:]))

    def quarter_turns(self) -> tuple[int, ...]:
        """Quarter turns (1 right, 2 around, 3 left) before each step; 0 where none."""
        previous = self.start_heading
        turns = []
        for heading in self.headings():
            turns.append((heading - previous) % 4)
            previous = heading
        return tuple(turns)

    @property
    def turns(self) -> int:
        """Turns made, counting a 90 degree change as 1 and a 180 degree one as 2."""
        return sum(min(q, 4 - q) for q in self.quarter_turns())

    def pivot_program(self) -> tuple[Command, ...]:
        """The seed robot's program for this route: pivots between merged forward runs."""
        program: list[Command] = []
        for quarters in self.quarter_turns():
            if quarters:
                program.append(Command(_PIVOT_FOR_QUARTERS[quarters]))
            program.append(forward(1))
        return merge_straights(program)


def route_of(points: Sequence[tuple[int, int]], start_heading: Heading) -> Route:
    """The cells whose centres a lattice walk passes, in order (a diagonal passes the cells
    between its wall midpoints)."""
    cells: list[Cell] = []
    for x, y in points:
        if x % 2 == 1 and y % 2 == 1:
            cell = ((x - 1) // 2, (y - 1) // 2)
            if not cells or cells[-1] != cell:
                cells.append(cell)
    return Route(tuple(cells), start_heading)
