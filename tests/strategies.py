"""Hypothesis strategies for the project's value types, shared by every test module.

``mazes()`` draws valid :class:`planner.maze.Maze` values: random inner walls, a closed
outer boundary, a random start and either the classic goal or a random set of goal cells
that leaves out the start (so every format that stores marks can hold the maze exactly).
The start heading is left for the Maze to derive, as the readers do.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from planner.maze import Maze, WallState, classic_goals


@st.composite
def mazes(draw: st.DrawFn, min_size: int = 1, max_size: int = 8, unknown: bool = False,
          square: bool = False) -> Maze:
    """A random valid maze of ``min_size``..``max_size`` cells a side (``square``: N x N);
    ``unknown`` lets inner walls be UNKNOWN too."""
    width = draw(st.integers(min_size, max_size))
    height = width if square else draw(st.integers(min_size, max_size))
    states = [WallState.OPEN, WallState.WALL] + ([WallState.UNKNOWN] if unknown else [])
    wall = st.sampled_from(states)
    horizontal = np.array(draw(st.lists(wall, min_size=(height + 1) * width,
                                        max_size=(height + 1) * width)),
                          np.uint8).reshape(height + 1, width)
    vertical = np.array(draw(st.lists(wall, min_size=height * (width + 1),
                                      max_size=height * (width + 1))),
                        np.uint8).reshape(height, width + 1)
    horizontal[0, :] = horizontal[height, :] = WallState.WALL
    vertical[:, 0] = vertical[:, width] = WallState.WALL
    cells = [(x, y) for y in range(height) for x in range(width)]
    start = draw(st.sampled_from(cells))
    others = [c for c in cells if c != start]
    classic = classic_goals(width, height)
    if not others or draw(st.booleans()) and start not in classic:
        goals = classic
    else:
        goals = frozenset(draw(st.lists(st.sampled_from(others), min_size=1,
                                        max_size=min(9, len(others)), unique=True)))
    return Maze.from_arrays(horizontal, vertical, start=start, goals=goals)
