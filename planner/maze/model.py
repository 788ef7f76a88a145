"""The maze model: a rectangular grid of cells whose walls are each stored exactly once.

Coordinates: cell ``(x, y)``, x to the east, y to the north, ``(0, 0)`` the south-west
cell. Walls live in two arrays, so the two sides of a wall can never disagree:

* ``horizontal[y][x]`` is the wall on the *south* side of cell ``(x, y)``; row ``height``
  is the north boundary. Shape ``(height + 1, width)``.
* ``vertical[y][x]`` is the wall on the *west* side of cell ``(x, y)``; column ``width``
  is the east boundary. Shape ``(height, width + 1)``.

Each wall is ``OPEN``, ``WALL`` or ``UNKNOWN`` (not yet seen by an exploring mouse).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Iterable, Iterator

import numpy as np

from planner.errors import InvalidMazeError

Cell = tuple[int, int]

MIN_SIZE = 1
MAX_SIZE = 64



class Heading(IntEnum):
    """One of the four orthogonal directions, numbered clockwise from north."""

    NORTH = 0
    EAST = 1
    SOUTH = 2
    WEST = 3

    @property
    def dx(self) -> int:
        return (0, 1, 0, -1)[self]

    @property
    def dy(self) -> int:
        return (1, 0, -1, 0)[self]

    @property
    def letter(self) -> str:
        return "NESW"[self]

    def turned(self, quarter_turns_clockwise: int) -> "Heading":
        return Heading((self + quarter_turns_clockwise) % 4)

    @property
    def right(self) -> "Heading":
        return self.turned(1)

    @property
    def left(self) -> "Heading":
        return self.turned(-1)

    @property
    def back(self) -> "Heading":
        return self.turned(2)

    @classmethod
    def from_letter(cls, letter: str) -> "Heading":
        return cls("NESW".index(letter.upper()))

    @classmethod
    def between(cls, a: Cell, b: Cell) -> "Heading":
        """The heading of the step from cell ``a`` to its neighbour ``b``."""
        step = (b[0] - a[0], b[1] - a[1])
        try:
            return cls(((0, 1), (1, 0), (0, -1), (-1, 0)).index(step))
        except ValueError:
            raise InvalidMazeError(f"cells {a} and {b} are not neighbours") from None


class WallState(IntEnum):
    """What is known of one wall."""

    OPEN = 0
    WALL = 1
    UNKNOWN = 2


def classic_goals(width: int, height: int) -> frozenset[Cell]:
    """The classic goal: the centre 2x2 (or the centre row/column/cell of odd sizes)."""

    def centre(n: int) -> tuple[int, ...]:
        return (n // 2 - 1, n // 2) if n % 2 == 0 and n > 1 else (n // 2,)

    return frozenset((x, y) for x in centre(width) for y in centre(height))


def _frozen_walls(array: np.ndarray, shape: tuple[int, int], name: str) -> bytes:
    array = np.asarray(array)
    if array.shape != shape:
        raise InvalidMazeError(f"{name} walls have shape {array.shape}, expected {shape}")
    if array.size and (array.min() < 0 or array.max() > WallState.UNKNOWN):
        raise InvalidMazeError(f"{name} walls hold values outside 0..2")
    return array.astype(np.uint8).tobytes()


@dataclass(frozen=True)
class Maze:
    """An immutable maze: size, walls, start cell and heading, goal cells.

    Build one with :meth:`from_arrays` or :meth:`empty`; change one with
    :meth:`with_walls` or :meth:`replace`, which return new mazes.
    """

    width: int
    height: int
    horizontal: bytes = field(repr=False)
    vertical: bytes = field(repr=False)
    start: Cell = (0, 0)
    goals: frozenset[Cell] = frozenset()
    start_heading: Heading = None  # type: ignore[assignment]  # None: face the open side

    def __post_init__(self) -> None:
        w, h = self.width, self.height
        if not (MIN_SIZE <= w <= MAX_SIZE and MIN_SIZE <= h <= MAX_SIZE):
            raise InvalidMazeError(f"maze size {w}x{h} is outside {MIN_SIZE}x{MIN_SIZE}..{MAX_SIZE}x{MAX_SIZE}")
        if len(self.horizontal) != (h + 1) * w or len(self.vertical) != h * (w + 1):
            raise InvalidMazeError("wall arrays do not match the maze size")
        start = (int(self.start[0]), int(self.start[1]))
        if not self.contains(start):
            raise InvalidMazeError(f"start cell {start} is outside the {w}x{h} maze")
        goals = frozenset((int(x), int(y)) for x, y in self.goals) or classic_goals(w, h)
        outside = sorted(g for g in goals if not self.contains(g))
        if outside:
            raise InvalidMazeError(f"goal cell {outside[0]} is outside the {w}x{h} maze")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goals", goals)
        heading = self.start_heading
        if heading is None:
            # Face the first open side that leads to a cell: never out through a gap in
            # the outer boundary.
            heading = next((d for d in Heading if self.is_open(start, d)
                            and self.contains(self.neighbour(start, d))), Heading.NORTH)
        object.__setattr__(self, "start_heading", Heading(heading))

    # ----------------------------------------------------------------- building

    @classmethod
    def from_arrays(cls, horizontal: np.ndarray, vertical: np.ndarray, *, start: Cell = (0, 0),
                    goals: Iterable[Cell] = (), start_heading: Heading | None = None) -> "Maze":
        """A maze from ``(height+1, width)`` horizontal and ``(height, width+1)`` vertical walls."""
        horizontal = np.asarray(horizontal)
        vertical = np.asarray(vertical)
        if horizontal.ndim != 2 or vertical.ndim != 2:
            raise InvalidMazeError("wall arrays must be two-dimensional")
        height, width = horizontal.shape[0] - 1, horizontal.shape[1]
        return cls(width, height,
                   _frozen_walls(horizontal, (height + 1, width), "horizontal"),
                   _frozen_walls(vertical, (height, width + 1), "vertical"),
                   start=start, goals=frozenset(goals), start_heading=start_heading)  # type: ignore[arg-type]

    @classmethod
    def empty(cls, width: int, height: int, *, inner: WallState = WallState.OPEN,
              boundary: WallState = WallState.WALL, start: Cell = (0, 0),
              goals: Iterable[Cell] = (), start_heading: Heading | None = None) -> "Maze":
        """A maze whose inner walls are all ``inner`` and whose outer boundary is ``boundary``."""
        if not (MIN_SIZE <= width <= MAX_SIZE and MIN_SIZE <= height <= MAX_SIZE):
            raise InvalidMazeError(f"maze size {width}x{height} is outside {MIN_SIZE}x{MIN_SIZE}..{MAX_SIZE}x{MAX_SIZE}")
        horizontal = np.full((height + 1, width), inner, np.uint8)
        vertical = np.full((height, width + 1), inner, np.uint8)
        horizontal[0, :] = horizontal[height, :] = boundary
        vertical[:, 0] = vertical[:, width] = boundary
        return cls.from_arrays(horizontal, vertical, start=start, goals=goals,
                               start_heading=start_heading)

    def replace(self, **changes: object) -> "Maze":
        """A copy with some fields changed (``start``, ``goals``, ``start_heading``, ...)."""
        if "goals" in changes or "start" in changes:
            changes.setdefault("start_heading", None if "start" in changes else self.start_heading)
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def with_walls(self, changes: Iterable[tuple[Cell, Heading, WallState]]) -> "Maze":
        """A copy with the given walls set; each is addressed from either of its cells."""
        horizontal = self.horizontal_array().copy()
        vertical = self.vertical_array().copy()
        for cell, heading, state in changes:
            array, index = self._locate(cell, heading, horizontal, vertical)
            array[index] = state
        return Maze.from_arrays(horizontal, vertical, start=self.start, goals=self.goals,
                                start_heading=self.start_heading)

    # ----------------------------------------------------------------- queries

    @property
    def size(self) -> tuple[int, int]:
        return (self.width, self.height)

    def contains(self, cell: Cell) -> bool:
        return 0 <= cell[0] < self.width and 0 <= cell[1] < self.height

    def cells(self) -> Iterator[Cell]:
        """Every cell, row by row from the south."""
        for y in range(self.height):
            for x in range(self.width):
                yield (x, y)

    def horizontal_array(self) -> np.ndarray:
        """A read-only ``(height+1, width)`` view of the horizontal walls."""
        return np.frombuffer(self.horizontal, np.uint8).reshape(self.height + 1, self.width)

    def vertical_array(self) -> np.ndarray:
        """A read-only ``(height, width+1)`` view of the vertical walls."""
        return np.frombuffer(self.vertical, np.uint8).reshape(self.height, self.width + 1)

    def _locate(self, cell: Cell, heading: Heading, horizontal: np.ndarray,
                vertical: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
        x, y = cell
        if not self.contains(cell):
            raise InvalidMazeError(f"cell {cell} is outside the {self.width}x{self.height} maze")
        if heading == Heading.NORTH:
            return horizontal, (y + 1, x)
        if heading == Heading.SOUTH:
            return horizontal, (y, x)
        if heading == Heading.EAST:
            return vertical, (y, x + 1)
        return vertical, (y, x)

    def wall(self, cell: Cell, heading: Heading) -> WallState:
        """The state of the wall on side ``heading`` of ``cell``."""
        x, y = cell
        w = self.width
        if not self.contains(cell):
            raise InvalidMazeError(f"cell {cell} is outside the {self.width}x{self.height} maze")
        if heading == Heading.NORTH:
            return WallState(self.horizontal[(y + 1) * w + x])
        if heading == Heading.SOUTH:
            return WallState(self.horizontal[y * w + x])
        if heading == Heading.EAST:
            return WallState(self.vertical[y * (w + 1) + x + 1])
        return WallState(self.vertical[y * (w + 1) + x])

    def is_open(self, cell: Cell, heading: Heading) -> bool:
        """True when the wall is known to be absent (unknown walls are not open)."""
        return self.wall(cell, heading) == WallState.OPEN

    def neighbour(self, cell: Cell, heading: Heading) -> Cell:
        return (cell[0] + heading.dx, cell[1] + heading.dy)

    def open_moves(self, cell: Cell) -> Iterator[tuple[Heading, Cell]]:
        """Each heading with a known-open wall out of ``cell`` that leads to a cell in the grid."""
        for heading in Heading:
            nxt = self.neighbour(cell, heading)
            if self.contains(nxt) and self.is_open(cell, heading):
                yield heading, nxt

    def known(self) -> "Maze":
        """This maze with every unknown wall taken as a wall: what a planner may rely on
        (the maze itself when nothing is unknown, which is the usual case)."""
        if not self.has_unknown_walls():
            return self
        h = self.horizontal_array().copy()
        v = self.vertical_array().copy()
        h[h == WallState.UNKNOWN] = WallState.WALL
        v[v == WallState.UNKNOWN] = WallState.WALL
        return Maze.from_arrays(h, v, start=self.start, goals=self.goals,
                                start_heading=self.start_heading)

    def has_unknown_walls(self) -> bool:
        return WallState.UNKNOWN in self.horizontal or WallState.UNKNOWN in self.vertical


def reachable_cells(maze: Maze) -> frozenset[Cell]:
    """Every cell reachable from the start through known-open walls."""
    seen = {maze.start}
    frontier = [maze.start]
    while frontier:
        cell = frontier.pop()
        for _, nxt in maze.open_moves(cell):
            if nxt not in seen:
                seen.add(nxt)
                frontier.append(nxt)
    return frozenset(seen)
