"""``micromouse plan MAZE``: the route from start to goal and its program.

``--planner bfs`` gives the fewest moves, ``dijkstra`` the cheapest under a per-cell and
per-quarter-turn cost, ``fastest`` the exact minimum of predicted time under a timing model.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

from planner.commands import Command, format_program
from planner.profiles import PROFILES as _PLANNER_PROFILES
from planner.maze import Maze
from planner.route import Route

PLANNERS = ("bfs", "dijkstra", "fastest")
PROFILES = tuple(_PLANNER_PROFILES)  # the names; planner.profiles is import-light


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("plan", help="plan a route from start to goal",
                            description=__doc__)
    parser.add_argument("maze", metavar="MAZE", help="maze file (text grid, .maz or .num)")
    parser.add_argument("--planner", choices=PLANNERS, default="bfs")
    parser.add_argument("--timing", metavar="PRESET|FILE",
                        help="timing model (stuart, kerikun-halfsize, classic or a TOML file); "
                             "fills time_s. Default for --planner fastest: stuart")
    parser.add_argument("--profile", choices=PROFILES, default="pivot",
                        help="command set the route is run with (default pivot); with bfs or "
                             "dijkstra and --timing, their route is run as fast as it allows")
    parser.add_argument("--turn-cost", type=float, default=1.0, metavar="CELLS",
                        help="dijkstra: cost of a quarter turn, in cell moves (default 1)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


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
    def summary(self) -> str:
        """One line: planner, moves, turns and, when timed, the predicted time."""
        text = f"{self.planner}: {self.route.moves} moves, {self.route.turns} turns"
        return text if self.time_s is None else f"{text}, {self.time_s:.2f} s"

    def as_json(self, maze_path: str) -> dict[str, Any]:
        result: dict[str, Any] = {
            "maze": maze_path,
            "planner": self.planner,
            "moves": self.route.moves,
            "turns": self.route.turns,
            "time_s": None if self.time_s is None else round(self.time_s, 6),
            "route": [list(cell) for cell in self.route.cells],
            "program": format_program(self.program),
        }
        if self.timing is not None:
            result["timing"] = self.timing
            result["profile"] = self.profile
        if self.breakdown is not None:
            result["breakdown"] = [{"command": c.text, "time_s": round(t, 6)}
                                   for c, t in self.breakdown]
        return result


def plan(maze: Maze, planner: str, *, timing: str | None = None, profile: str = "pivot",
         turn_cost: float = 1.0) -> PlanOutcome:
    """Run one planner on the known part of ``maze`` (unknown walls count as walls)."""
    from planner import search

    known = maze.known()
    if planner == "fastest":
        from planner.fastest import plan_fastest
        from planner.timing import load_timing

        timing = timing or "stuart"
        best = plan_fastest(known, load_timing(timing), profile)
        return PlanOutcome("fastest", best.route, best.program, best.time_s, best.breakdown,
                           timing, profile)
    if planner == "bfs":
        route = search.bfs(known)
    else:
        route = search.dijkstra(known, turn_cost=turn_cost).route
    if timing is None:
        return PlanOutcome(planner, route, route.pivot_program())
    from planner.fastest import fastest_on_route
    from planner.timing import load_timing

    # The same route, run as fast as the profile's commands allow.
    run = fastest_on_route(known, route, load_timing(timing), profile)
    return PlanOutcome(planner, route, run.program, run.time_s, run.breakdown, timing, profile)


def run(args: argparse.Namespace) -> int:
    from micromouse.output import print_json
    from planner.formats import load_maze

    maze = load_maze(args.maze)
    outcome = plan(maze, args.planner, timing=args.timing, profile=args.profile,
                   turn_cost=args.turn_cost)
    if args.json:
        print_json(outcome.as_json(args.maze))
        return 0
    route = outcome.route
    time_text = "" if outcome.time_s is None else f", predicted {outcome.time_s:.3f} s ({outcome.timing}, {outcome.profile})"
    print(f"{args.maze}: {maze.width}x{maze.height}, start {maze.start} facing "
          f"{maze.start_heading.name.lower()}, goal {sorted(maze.goals)}")
    print(f"{outcome.planner}: {route.moves} moves, {route.turns} turns{time_text}")
    print("route:   " + " ".join(f"({x},{y})" for x, y in route.cells))
    print("program: " + format_program(outcome.program))
    return 0
