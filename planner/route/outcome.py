"""What every planner reports, in the names scripts rely on, and why there is no route.

Below the plan facade (:mod:`planner.plan`) so that the planners, the comparison and the RL
planner can all report in these words without importing the facade that runs them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from planner.commands import Command, count_turns, format_program, turn_degrees
from planner.errors import NoRouteError
from planner.maze import Maze
from planner.route.model import Route
from planner.route.search import bfs
from planner.timing.profiles import DEFAULT_PROFILE
from planner.words import cell_text, cells_text, plural

__all__ = ["PlanOutcome", "no_route_reason"]


@dataclass(frozen=True)
class PlanOutcome:
    """What every planner reports, in the names scripts rely on."""

    planner: str
    route: Route
    program: tuple[Command, ...]
    time_s: float | None = None
    breakdown: tuple[tuple[Command, float], ...] | None = None
    timing: str | None = None
    profile: str | None = None

    @property
    def moves(self) -> int:
        return self.route.moves

    @property
    def turns(self) -> int:
        """The program's turns: one per turning command, a 180 counting 2 (for a diagonal
        route not the zig-zag of the cells it passes)."""
        return count_turns(self.program)

    @property
    def turn_degrees(self) -> int:
        """The program's total absolute heading change, in degrees."""
        return turn_degrees(self.program)

    @property
    def summary(self) -> str:
        """One line: planner, moves, turns and, when timed, the predicted time."""
        text = f"{self.planner}: {plural(self.moves, 'move')}, {plural(self.turns, 'turn')}"
        return text if self.time_s is None else f"{text}, {self.time_s:.2f} s"

    def as_json(self, maze_path: str) -> dict[str, Any]:
        result: dict[str, Any] = {
            "maze": maze_path,
            "planner": self.planner,
            "moves": self.moves,
            "turns": self.turns,
            "turn_degrees": self.turn_degrees,
            "time_s": None if self.time_s is None else round(self.time_s, 6),
            "route": [list(cell) for cell in self.route.cells],
            "program": format_program(self.program),
            "timing": self.timing,
            "profile": self.profile,
        }
        if self.breakdown is not None:
            result["breakdown"] = [{"command": c.text, "time_s": round(t, 6)}
                                   for c, t in self.breakdown]
        return result


def no_route_reason(maze: Maze, profile: str | None = None) -> str:
    """Why there is no route, the same words in every command: the walls, or the profile."""
    try:
        bfs(maze.known())
    except NoRouteError:
        text = (f"no route from start {cell_text(maze.start)} to the goal {cells_text(maze.goals)} through "
                "known-open walls")
        if maze.has_unknown_walls():
            text += " (unknown walls are taken as walls)"
        return text
    return (f"the {profile or DEFAULT_PROFILE} profile's commands cannot run any route from "
            f"start {cell_text(maze.start)} to the goal {cells_text(maze.goals)}")
