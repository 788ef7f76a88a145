"""Shortest versus fastest: the BFS route run as fast as the profile allows, beside the
fastest route, per maze, and the savings over many mazes."""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Any, Iterable

from planner.commands import Command, format_program
from planner.errors import NoRouteError
from planner.route.outcome import no_route_reason
from planner.route.fastest import FastestPlan, fastest_on_route, plan_fastest
from planner.maze import Maze
from planner.timing.profiles import Profile, get_profile
from planner.route.search import bfs
from planner.timing import TimingModel


@dataclass(frozen=True)
class RunSummary:
    """One route as run: its size and predicted time."""

    moves: int
    turns: int
    commands: int
    time_s: float
    program: tuple[Command, ...]
    route: tuple[tuple[int, int], ...] = ()
    turn_degrees: int = 0

    @classmethod
    def of(cls, plan: FastestPlan) -> "RunSummary":
        return cls(plan.route.moves, plan.turns, len(plan.program), plan.time_s,
                   plan.program, plan.route.cells, plan.turn_degrees)

    def as_json(self, planner: str) -> dict[str, Any]:
        """The names ``plan --json`` uses for the same things."""
        return {"planner": planner, "moves": self.moves, "turns": self.turns,
                "turn_degrees": self.turn_degrees,
                "time_s": round(self.time_s, 6), "route": [list(c) for c in self.route],
                "program": format_program(self.program)}


@dataclass(frozen=True)
class Comparison:
    """One maze: the BFS route (``None`` when the profile cannot run it, e.g. it starts with
    a U-turn and the profile has no pivots) and the fastest route (``None``: no route)."""

    name: str
    bfs: RunSummary | None
    fastest: RunSummary | None
    reason: str | None = None
    """Why a route is missing (planner.plan.no_route_reason's words), None when both exist."""

    @property
    def saved_s(self) -> float | None:
        if self.bfs is None or self.fastest is None:
            return None
        return self.bfs.time_s - self.fastest.time_s

    @property
    def saved_fraction(self) -> float | None:
        saved = self.saved_s
        if saved is None or self.bfs is None or self.bfs.time_s <= 0:
            return None
        return saved / self.bfs.time_s

    def as_json(self) -> dict[str, Any]:
        saved, fraction = self.saved_s, self.saved_fraction
        return {"maze": self.name,
                "bfs": None if self.bfs is None else self.bfs.as_json("bfs"),
                "fastest": None if self.fastest is None else self.fastest.as_json("fastest"),
                "reason": self.reason,
                "saved_s": None if saved is None else round(saved, 6),
                "saved_fraction": None if fraction is None else round(fraction, 6)}


def compare_maze(maze: Maze, model: TimingModel, profile: str | Profile, name: str = "") -> Comparison:
    """BFS (fewest moves, run as fast as possible with the profile) versus fastest."""
    profile = get_profile(profile)
    known = maze.known()
    try:
        fastest = plan_fastest(known, model, profile)
    except NoRouteError:
        return Comparison(name, None, None, no_route_reason(maze, profile.name))
    try:
        shortest = fastest_on_route(known, bfs(known), model, profile)
    except NoRouteError:
        return Comparison(name, None, RunSummary.of(fastest),
                          f"the {profile.name} profile's commands cannot run the BFS route")
    return Comparison(name, RunSummary.of(shortest), RunSummary.of(fastest))


@dataclass(frozen=True)
class Summary:
    """Savings over the mazes where both routes exist."""

    maze_count: int
    """The mazes compared or tried (a count: ``mazes`` is always a list in the JSON)."""
    compared: int
    median_saved_s: float | None
    mean_saved_s: float | None
    max_saved_s: float | None
    max_saved_s_maze: str | None
    median_saved_fraction: float | None
    mean_saved_fraction: float | None
    max_saved_fraction: float | None
    max_saved_fraction_maze: str | None
    """Each maximum comes with the maze it was measured on; every figure is None when
    nothing could be compared."""

    def as_json(self) -> dict[str, Any]:
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


def summarise(comparisons: Iterable[Comparison]) -> Summary:
    rows = list(comparisons)
    saved = [(c.saved_s, c.name) for c in rows if c.saved_s is not None]
    fractions = [(c.saved_fraction, c.name) for c in rows if c.saved_fraction is not None]

    def stats(values: list[tuple[float, str]]) -> tuple[float | None, float | None, float | None, str | None]:
        if not values:
            return None, None, None, None
        numbers = [v for v, _ in values]
        top, maze = max(values, key=lambda item: item[0])
        return statistics.median(numbers), statistics.fmean(numbers), top, maze

    s, f = stats(saved), stats(fractions)
    return Summary(len(rows), len(saved), *s, *f)
