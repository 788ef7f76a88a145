"""The plan facade: one call runs any planner and reports in the names every command uses.

``bfs`` gives the fewest moves (then fewest turns), ``dijkstra`` the cheapest under a per-cell
and per-quarter-turn cost, ``fastest`` the exact minimum of predicted time under a timing model.
Options a planner would ignore are refused, so nothing is silently dropped.

The top of ``planner``: the one module that knows every planner, the RL policy included, so
nothing in ``planner`` imports it (the planners report through :mod:`planner.route.outcome`).
"""

from __future__ import annotations

from planner.errors import NoRouteError, PlanOptionError
from planner.maze import Maze
from planner.route.outcome import PlanOutcome, no_route_reason
from planner.timing.profiles import DEFAULT_PROFILE

__all__ = ["DEFAULT_PROFILE", "DEFAULT_TIMING", "DEFAULT_TURN_COST", "PLANNERS", "PlanOutcome",
           "check_options", "no_route_reason", "plan"]

PLANNERS = ("bfs", "dijkstra", "fastest", "rl")
DEFAULT_TIMING = "stuart"
DEFAULT_TURN_COST = 1.0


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
    from planner.route import search

    known = maze.known()
    if planner == "fastest":
        from planner.route.fastest import plan_fastest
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
    from planner.route.fastest import fastest_on_route
    from planner.timing import load_timing

    profile = profile or DEFAULT_PROFILE
    run = fastest_on_route(known, route, load_timing(timing), profile)
    return PlanOutcome(planner, route, run.program, run.time_s, run.breakdown, timing, profile)
