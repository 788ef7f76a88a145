"""The plan facade: one call runs any planner and reports in the names every command uses.

``bfs`` gives the fewest moves (then fewest turns), ``dijkstra`` the cheapest under a per-cell
and per-quarter-turn cost, ``fastest`` the exact minimum of predicted time under a timing model.
Options a planner would ignore are refused, so nothing is silently dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from planner.commands import Command, count_turns, format_program, turn_degrees
from planner.errors import NoRouteError, PlanOptionError
from planner.maze import Maze
from planner.words import cell_text, cells_text, plural
from planner.route import Route

PLANNERS = ("bfs", "dijkstra", "fastest", "rl")
DEFAULT_TIMING = "stuart"
DEFAULT_PROFILE = "pivot"
DEFAULT_TURN_COST = 1.0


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


def check_options(planner: str, *, timing: str | None, profile: str | None,
                  turn_cost: float | None, policy: str | None = None) -> None:
    """Refuse a combination where ``planner`` would ignore an option it was given."""
    if planner not in PLANNERS:
        raise PlanOptionError(f"unknown planner {planner!r}; choose from {', '.join(PLANNERS)}")
    if turn_cost is not None and planner != "dijkstra":
        raise PlanOptionError(f"a turn cost applies to the dijkstra planner only, not {planner}")
    if policy is not None and planner != "rl":
        raise PlanOptionError(f"a policy applies to the rl planner only, not {planner}")
    if profile is not None and timing is None and planner not in ("fastest", "rl"):
        raise PlanOptionError(f"a profile changes {planner}'s result only with a timing model: "
                              "give a timing model too")


def no_route_reason(maze: Maze, profile: str | None = None) -> str:
    """Why there is no route, the same words in every command: the walls, or the profile."""
    from planner import search

    try:
        search.bfs(maze.known())
    except NoRouteError:
        text = (f"no route from start {cell_text(maze.start)} to the goal {cells_text(maze.goals)} through "
                "known-open walls")
        if maze.has_unknown_walls():
            text += " (unknown walls are taken as walls)"
        return text
    return (f"the {profile or DEFAULT_PROFILE} profile's commands cannot run any route from "
            f"start {cell_text(maze.start)} to the goal {cells_text(maze.goals)}")


def plan(maze: Maze, planner: str, *, timing: str | None = None, profile: str | None = None,
         turn_cost: float | None = None, policy: str | None = None) -> PlanOutcome:
    """Run one planner on the known part of ``maze`` (unknown walls count as walls).

    With a timing model, ``bfs`` and ``dijkstra`` report their own route run as fast as the
    profile's commands allow, so shortest and fastest are compared on equal commands.
    """
    check_options(planner, timing=timing, profile=profile, turn_cost=turn_cost, policy=policy)
    if planner == "rl":
        from planner.rl.plan import plan_rl

        # the policy's own words when it fails: it is not a fact about the maze's walls
        return plan_rl(maze, policy or "general", timing=timing, profile=profile)
    try:
        return _plan(maze, planner, timing=timing, profile=profile, turn_cost=turn_cost)
    except NoRouteError:
        raise NoRouteError(no_route_reason(maze, profile)) from None


def _plan(maze: Maze, planner: str, *, timing: str | None, profile: str | None,
          turn_cost: float | None) -> PlanOutcome:
    from planner import search

    known = maze.known()
    if planner == "fastest":
        from planner.fastest import plan_fastest
        from planner.timing import load_timing

        timing = timing or DEFAULT_TIMING
        profile = profile or DEFAULT_PROFILE
        best = plan_fastest(known, load_timing(timing), profile)
        return PlanOutcome("fastest", best.route, best.program, best.time_s, best.breakdown,
                           timing, profile)
    if planner == "bfs":
        route = search.bfs(known)
    else:
        route = search.dijkstra(known, turn_cost=DEFAULT_TURN_COST if turn_cost is None
                                else turn_cost).route
    if timing is None:
        return PlanOutcome(planner, route, route.pivot_program())
    from planner.fastest import fastest_on_route
    from planner.timing import load_timing

    profile = profile or DEFAULT_PROFILE
    run = fastest_on_route(known, route, load_timing(timing), profile)
    return PlanOutcome(planner, route, run.program, run.time_s, run.breakdown, timing, profile)
