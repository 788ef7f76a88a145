"""Problems found in a maze: a stable code, one line for a person, and the cells involved.

Codes are part of the public interface (``micromouse maze check --json`` prints them), so
they never change meaning:

``wall-disagreement``  the two sides of one wall say different things (binary ``.maz`` and
                       ``.num`` store each inner wall twice); the model keeps it as a wall.
``open-boundary``      a wall of the outer boundary is missing.
``unknown-boundary``   a wall of the outer boundary is unknown (kerikun's ``.``).
``no-route``           no route from the start to any goal cell through known-open walls.
``post-without-wall``  an inner post touches no wall (classic contest rule; half-size rules
                       have none); posts whose four cells are all goal cells are exempt (the
                       centre post of a 2x2 goal, the four inside a 3x3 goal).
``unknown-walls``      walls not yet known (kerikun's ``.``); planners take them as walls.
``start-not-enclosed`` the start cell has more than one open side (contest rule: the start
                       is walled on three sides).
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.maze.model import Cell

WALL_DISAGREEMENT = "wall-disagreement"
OPEN_BOUNDARY = "open-boundary"
UNKNOWN_BOUNDARY = "unknown-boundary"
NO_ROUTE = "no-route"
POST_WITHOUT_WALL = "post-without-wall"
UNKNOWN_WALLS = "unknown-walls"
START_NOT_ENCLOSED = "start-not-enclosed"

CODES = (WALL_DISAGREEMENT, OPEN_BOUNDARY, UNKNOWN_BOUNDARY, NO_ROUTE, POST_WITHOUT_WALL,
         UNKNOWN_WALLS, START_NOT_ENCLOSED)


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a maze: ``code`` (stable, see the module docs), ``message`` (one
    line for a person) and the ``cells`` it concerns, sorted, possibly none."""

    code: str
    message: str
    cells: tuple[Cell, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "cells", tuple((int(x), int(y)) for x, y in self.cells))

    def to_json(self) -> dict[str, object]:
        return {"code": self.code, "message": self.message,
                "cells": [list(cell) for cell in self.cells]}
