"""Layer 0: mazes, their file formats, generators, searches, timing models and planners.

Imports nothing else of the project (see DESIGN.md); heavy dependencies load lazily.
"""

from planner.errors import (InvalidMazeError, MazeFileError, MazeFormatError, NoRouteError,
                            PlannerError, TimingModelError)
from planner.maze import Cell, Heading, Maze, WallState, classic_goals

__all__ = ["Cell", "Heading", "InvalidMazeError", "Maze", "MazeFileError", "MazeFormatError",
           "NoRouteError", "PlannerError", "TimingModelError", "WallState", "classic_goals"]
