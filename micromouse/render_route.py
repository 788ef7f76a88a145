"""What the pictures draw of a route: the path the mouse runs, and one colour per planner.

The path comes from the planner's half-cell lattice (:func:`planner.maze.lattice.command_steps`,
the one definition of where each command goes): the lattice points a program sweeps, less
the cell centres where the walk turns a corner without a pivot. There the mouse does not
reach the centre: a smooth turn (FS90, F90, F45, ...) and every diagonal step cut the corner
on the chord between the two wall midpoints, the 45 degree line through the posts' gap. A
pivot turns at the centre, so a pivot route stays a staircase of cell centres.

Picture coordinates are cells: lattice point ``(X, Y)`` is drawn at ``(X / 2, Y / 2)``, so the
centre of cell ``(x, y)`` is ``(x + 0.5, y + 0.5)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Sequence

from planner.commands import Command
from planner.maze.lattice import Pose, command_steps
from planner.route import Route

if TYPE_CHECKING:
    from planner.plan import PlanOutcome

#: One colour per planner and per explore phase, in every picture (maze show --compare,
#: demo, loop, evaluate --png, explore --png). ``policy`` is the rl planner's colour (the
#: policy evaluate draws), ``fast run`` the fastest planner's (explore's fast run is one).
#: The search path is shaded from ``search`` (its first step) to ``explore`` (its last).
COLOURS: dict[str, str] = {
    "bfs": "#1f77b4",        # blue
    "dijkstra": "#9467bd",   # purple
    "fastest": "#d62728",    # red
    "rl": "#2ca02c",         # green
    "policy": "#2ca02c",     # the rl planner's
    "search": "#17becf",     # cyan: the search path's first step ...
    "explore": "#e377c2",    # ... shading to pink at its last
    "return": "#8c564b",     # brown
    "fast run": "#d62728",   # the fastest planner's
}
FALLBACK_COLOURS = ("#7f7f7f", "#bcbd22", "#ff7f0e", "#000080")
"""For a route of no known planner (a caller's own label)."""

Point = tuple[float, float]


def colour(kind: str, index: int = 0) -> str:
    """The colour of planner or phase ``kind`` (a fallback by ``index`` for any other)."""
    return COLOURS.get(kind, FALLBACK_COLOURS[index % len(FALLBACK_COLOURS)])


@dataclass(frozen=True)
class RouteLine:
    """One route as drawn: its legend text, the planner or phase that picks its colour,
    and its polyline in picture coordinates."""

    label: str
    kind: str
    points: tuple[Point, ...]


@dataclass(frozen=True)
class Walk:
    """The lattice points a program sweeps, with the half steps walked to reach each, and
    which of them the drawn path passes (``drawn``: indices into ``points``)."""

    points: tuple[tuple[int, int], ...]
    drawn: tuple[int, ...]

    def drawn_points(self, first: int = 0, last: int | None = None) -> tuple[Point, ...]:
        """The drawn path between half steps ``first`` and ``last`` (inclusive), in picture
        coordinates, starting at the last drawn point at or before ``first``."""
        last = len(self.points) - 1 if last is None else last
        before = [i for i in self.drawn if i <= first]
        start = before[-1] if before else first
        return tuple(_picture(self.points[i]) for i in self.drawn if start <= i <= last)


def _picture(point: tuple[int, int]) -> Point:
    return (point[0] / 2, point[1] / 2)


def walk(program: Iterable[Command], pose: Pose) -> Walk | None:
    """The walk of ``program`` from ``pose`` on the lattice, or ``None`` where a command
    cannot start at its pose (the caller then draws cell centres). Walls are not checked:
    a picture draws what was run."""
    x, y, heading = pose
    points = [(x, y)]
    pivots: set[int] = set()
    for command in program:
        steps = command_steps(command, (x, y, heading))
        if steps is None:
            return None
        if command.op.is_pivot:
            pivots.add(len(points) - 1)
        for dx, dy in steps[0]:
            x, y = x + dx, y + dy
            points.append((x, y))
        heading = steps[1]
    drawn = []
    for i, (px, py) in enumerate(points):
        if 0 < i < len(points) - 1 and px % 2 == 1 and py % 2 == 1 and i not in pivots:
            before = (px - points[i - 1][0], py - points[i - 1][1])
            after = (points[i + 1][0] - px, points[i + 1][1] - py)
            if before[0] * after[0] + before[1] * after[1] == 0:
                continue  # a corner at a cell centre without a pivot: the mouse cuts it
        drawn.append(i)
    return Walk(tuple(points), tuple(drawn))


def cell_centres(route: Route) -> tuple[Point, ...]:
    """A route's cell centres (the drawing for a route that has no program)."""
    return tuple((x + 0.5, y + 0.5) for x, y in route.cells)


def start_of(route: Route) -> Pose:
    x, y = route.start
    return (2 * x + 1, 2 * y + 1, 2 * int(route.start_heading))


def program_points(program: Sequence[Command], route: Route) -> tuple[Point, ...]:
    """The drawn path of ``program`` run from ``route``'s start: the route's cell centres
    when the program cannot be walked from there."""
    walked = walk(program, start_of(route))
    return cell_centres(route) if walked is None else walked.drawn_points()


def route_line(label: str, kind: str, route: Route,
               program: Sequence[Command] | None = None) -> RouteLine:
    """A route drawn as ``program`` runs it (as pivots between cells when no program)."""
    return RouteLine(label, kind, program_points(route.pivot_program() if program is None
                                                 else program, route))


def outcome_line(outcome: "PlanOutcome", label: str | None = None) -> RouteLine:
    """A planner's outcome drawn as its program runs, coloured by its planner."""
    return route_line(label or outcome.summary, outcome.planner, outcome.route, outcome.program)

