"""What the mouse knows and senses, as flat wall arrays a batched sim can share.

Every wall of a ``W x H`` maze has one index in a flat array: the ``(H+1) x W`` horizontal
walls row by row (the wall south of cell ``(x, y)`` is ``y*W + x``, row ``H`` the north
boundary), then the ``H x (W+1)`` vertical walls (the wall west of ``(x, y)`` is
``(H+1)*W + y*(W+1) + x``). That is ``Maze.horizontal + Maze.vertical`` byte for byte, so
a maze converts both ways without copying wall by wall.

The functions here take numpy arrays of poses and work the same for one mouse or a batch
(the RL sim's ``(B,)`` poses against ``(B, walls)`` maps): :func:`wall_index` addresses
walls, :func:`sensed_indices` names the walls a mouse senses on entering a cell and
:func:`observe` copies them from the hidden truth into the mouse's map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from planner.errors import InvalidMazeError
from planner.maze import Cell, Heading, Maze, WallState

SIDES = ("front", "right", "back", "left")
"""Sensor sides relative to the heading, in quarter turns clockwise from the front."""


@dataclass(frozen=True)
class Sensors:
    """Which walls of a cell the mouse senses when it enters it: sides relative to its
    heading (``front``, ``right``, ``back``, ``left``). The classic set is front, left,
    right; the wall behind is the one it came through, known open already."""

    sides: frozenset[str] = frozenset({"front", "left", "right"})

    def __post_init__(self) -> None:
        sides = frozenset(str(side).lower() for side in self.sides)
        _refuse_unknown(sorted(sides))
        if not sides:
            raise InvalidMazeError("a mouse needs at least one wall sensor")
        object.__setattr__(self, "sides", sides)

    @classmethod
    def parse(cls, text: str) -> "Sensors":
        """``"front,left,right"`` -> Sensors."""
        names = [part.strip().lower() for part in text.split(",") if part.strip()]
        _refuse_unknown(names)  # named in the order given
        return cls(frozenset(names))

    @property
    def quarter_turns(self) -> tuple[int, ...]:
        """The sensed sides as quarter turns clockwise from the heading."""
        return tuple(SIDES.index(side) for side in SIDES if side in self.sides)

    @property
    def text(self) -> str:
        return ",".join(side for side in SIDES if side in self.sides)


def _refuse_unknown(names: Iterable[str]) -> None:
    """Refuse every name that is not a sensor side, all of them in one message."""
    unknown = list(dict.fromkeys(name for name in names if name not in SIDES))
    if unknown:
        listed = ", ".join(repr(name) for name in unknown)
        raise InvalidMazeError(f"unknown sensor side{'s' if len(unknown) > 1 else ''} {listed} "
                               f"(the sides are {', '.join(SIDES)})")


def wall_count(width: int, height: int) -> int:
    return (height + 1) * width + height * (width + 1)


def wall_index(width: int, height: int, x: np.ndarray | int, y: np.ndarray | int,
               heading: np.ndarray | int) -> np.ndarray:
    """The flat index of the wall on side ``heading`` (0..3, north clockwise) of cell
    ``(x, y)``; every argument may be an array (broadcast together)."""
    x, y, heading = np.asarray(x), np.asarray(y), np.asarray(heading) % 4
    horizontal = (y + (heading == Heading.NORTH)) * width + x
    vertical = (height + 1) * width + y * (width + 1) + x + (heading == Heading.EAST)
    return np.where(heading % 2 == 0, horizontal, vertical)


def wall_at(width: int, height: int, x: int, y: int, heading: int) -> int:
    """:func:`wall_index` for one wall, in plain Python (the scalar path is hot)."""
    heading %= 4
    if heading == 0:
        return (y + 1) * width + x
    if heading == 2:
        return y * width + x
    return (height + 1) * width + y * (width + 1) + x + (heading == 1)


def lattice_wall_index(width: int, height: int, px: int, py: int) -> int | None:
    """The flat index of the wall at half-cell lattice point ``(px, py)`` (cell ``(x, y)``'s
    centre is ``(2x+1, 2y+1)``, as in :mod:`planner.maze.lattice`); ``None`` at a centre or post."""
    if px % 2 == 0 and py % 2 == 1:
        return (height + 1) * width + (py - 1) // 2 * (width + 1) + px // 2
    if px % 2 == 1 and py % 2 == 0:
        return py // 2 * width + (px - 1) // 2
    return None


def sensed_indices(width: int, height: int, x: np.ndarray | int, y: np.ndarray | int,
                   heading: np.ndarray | int, sensors: Sensors) -> np.ndarray:
    """``(..., len(sensors))`` flat indices of the walls sensed in cell ``(x, y)`` facing
    ``heading``."""
    turns = np.asarray(sensors.quarter_turns)
    heading = np.asarray(heading)[..., None] + turns
    return wall_index(width, height, np.asarray(x)[..., None], np.asarray(y)[..., None], heading)


def observe(known: np.ndarray, truth: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """A copy of ``known`` with the walls at ``indices`` copied from ``truth``: for one map
    ``(walls,)`` with ``(k,)`` indices, or a batch ``(B, walls)`` with ``(B, k)``."""
    known = known.copy()
    if known.ndim == 1:
        known[indices] = truth[indices]
    else:
        rows = np.arange(known.shape[0])[:, None]
        known[rows, indices] = truth[rows, indices]
    return known


def flat_walls(maze: Maze) -> np.ndarray:
    """The maze's walls as one read-only flat array (the layout above)."""
    return np.frombuffer(maze.horizontal + maze.vertical, np.uint8)


def with_flat_walls(maze: Maze, walls: np.ndarray) -> Maze:
    """``maze`` (size, start, goals) with its walls replaced by the flat array ``walls``."""
    split = (maze.height + 1) * maze.width
    walls = np.asarray(walls, np.uint8)
    if walls.shape != (wall_count(maze.width, maze.height),):
        raise InvalidMazeError(f"a {maze.width}x{maze.height} maze has {wall_count(maze.width, maze.height)} walls, got {walls.shape}")
    return Maze(maze.width, maze.height, walls[:split].tobytes(), walls[split:].tobytes(),
                start=maze.start, goals=maze.goals, start_heading=maze.start_heading)


def initial_knowledge(truth: Maze) -> Maze:
    """What a mouse knows before it moves: the outer boundary and the start cell's walls
    (copied from ``truth``); every other wall unknown."""
    known = Maze.empty(truth.width, truth.height, inner=WallState.UNKNOWN,
                       start=truth.start, goals=truth.goals, start_heading=truth.start_heading)
    boundary = []
    for x in range(truth.width):
        boundary += [((x, 0), Heading.SOUTH), ((x, truth.height - 1), Heading.NORTH)]
    for y in range(truth.height):
        boundary += [((0, y), Heading.WEST), ((truth.width - 1, y), Heading.EAST)]
    start_walls = [(truth.start, heading) for heading in Heading]
    return known.with_walls((cell, heading, truth.wall(cell, heading))
                            for cell, heading in boundary + start_walls)


def sensed_walls(truth: Maze, cell: Cell, heading: Heading, sensors: Sensors
                 ) -> tuple[tuple[Cell, Heading, WallState], ...]:
    """The walls a mouse entering ``cell`` facing ``heading`` senses in ``truth``."""
    return tuple((cell, heading.turned(turns), truth.wall(cell, heading.turned(turns)))
                 for turns in sensors.quarter_turns)


def apply_walls(known: Maze, walls: Iterable[tuple[Cell, Heading, WallState]], *,
                overwrite: bool = False) -> tuple[Maze, tuple[int, ...]]:
    """``known`` with the sensed ``walls`` set, and the flat indices of walls that changed.
    A wall already known keeps its state (the first reading stands) unless ``overwrite``
    (a crash proves a wall the sensors missed)."""
    flat = flat_walls(known)
    changed: dict[int, WallState] = {}
    for cell, heading, state in walls:
        index = wall_at(known.width, known.height, cell[0], cell[1], int(heading))
        if (overwrite or flat[index] == WallState.UNKNOWN) and flat[index] != state:
            changed[index] = WallState(state)
    if not changed:
        return known, ()
    updated = flat.copy()
    for index, state in changed.items():
        updated[index] = state
    return with_flat_walls(known, updated), tuple(sorted(changed))


def open_sides_batch(walls: np.ndarray, width: int, height: int, *, unknown_open: bool = False
                     ) -> np.ndarray:
    """``(B, height, width, 4)`` booleans from ``(B, walls)`` flat maps: which side of each
    cell (by Heading) is open and leads to a cell, the layout of :func:`planner.route.search.open_sides`
    that the RL sim's tables (``planner.rl.sim``) are built on, so a batched exploration sim
    can feed the same tables its partial maps. ``unknown_open``: count unknown walls open
    (the optimistic map) rather than closed (the known map)."""
    walls = np.asarray(walls)
    split = (height + 1) * width
    open_ = (walls == WallState.OPEN) | (unknown_open & (walls == WallState.UNKNOWN))
    horizontal = open_[:, :split].reshape(-1, height + 1, width)
    vertical = open_[:, split:].reshape(-1, height, width + 1)
    sides = np.empty((walls.shape[0], height, width, 4), bool)
    sides[..., Heading.NORTH] = horizontal[:, 1:, :]
    sides[..., Heading.SOUTH] = horizontal[:, :-1, :]
    sides[..., Heading.EAST] = vertical[:, :, 1:]
    sides[..., Heading.WEST] = vertical[:, :, :-1]
    sides[:, -1, :, Heading.NORTH] = sides[:, 0, :, Heading.SOUTH] = False
    sides[:, :, -1, Heading.EAST] = sides[:, :, 0, Heading.WEST] = False
    return sides
