"""The maze: its model, its files, its checks and its generators. Knows nothing of timing.

* :mod:`~planner.maze.model`: :class:`Maze` (each wall stored once, ``OPEN``/``WALL``/
  ``UNKNOWN``), :class:`Heading`, cells, the classic goal;
* :mod:`~planner.maze.formats`: read any real maze file (text grid, binary ``.maz``, mms
  ``.num``; sniffed from the content) and write each;
* :mod:`~planner.maze.problems`: a problem found in a file or a maze, with its stable code;
* :mod:`~planner.maze.check`: the contest rules a maze must meet (``micromouse maze check``);
* :mod:`~planner.maze.generate`: seeded maze generators (perfect, braid, labyrinth, ...);
* :mod:`~planner.maze.lattice`: the half-cell lattice, where each motion command goes and
  which walls it crosses (the planner, the sim, the emulator and the explorer walk it).

The names below are the model's, so ``from planner.maze import Maze`` reads as it always did.
"""

from planner.maze.model import (MAX_SIZE, MIN_SIZE, Cell, Heading, Maze, WallState, classic_goals,
                                reachable_cells)

__all__ = ["MAX_SIZE", "MIN_SIZE", "Cell", "Heading", "Maze", "WallState", "classic_goals",
           "reachable_cells"]
