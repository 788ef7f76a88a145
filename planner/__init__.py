"""Layer 0: mazes, timing models, the planners, RL and the search run. Imports nothing else of
the project (see DESIGN.md); heavy dependencies (scipy, numba, torch) load lazily.

The rooms, lowest first; each imports only its own room and those below it
(``tests/test_import_graph.py``):

* ``commands``, ``errors``, ``files``, ``words``: the motion Command vocabulary every room
  shares, the one error tree, atomic writes, the words of messages;
* :mod:`planner.maze`: the maze model, its file formats, checks, generators and the half-cell
  lattice of where each command goes; knows nothing of timing;
* :mod:`planner.timing`: the timing model and its presets, profiles, the time of a program,
  the telemetry schema, the calibration run plan and the fit of a model to telemetry;
* :mod:`planner.route`: routes and the planners that find them (BFS/Dijkstra, the exact
  fastest planner), the comparison of shortest and fastest;
* :mod:`planner.rl`: the batched sim, masked PPO, policies and their evaluation;
* :mod:`planner.explore`: the search run in a maze the mouse does not know, and the mms client;
* :mod:`planner.plan`: the one call that runs any planner, RL included (the top).

The names below are the ones users and the README import as ``from planner import ...``.
"""

from planner.errors import (InvalidMazeError, MazeFileError, MazeFormatError, NoRouteError,
                            PlannerError, TimingModelError)
from planner.maze import Cell, Heading, Maze, WallState, classic_goals

__all__ = ["Cell", "Heading", "InvalidMazeError", "Maze", "MazeFileError", "MazeFormatError",
           "NoRouteError", "PlannerError", "TimingModelError", "WallState", "classic_goals"]
