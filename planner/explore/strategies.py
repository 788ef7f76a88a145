"""Search strategies: each a function of the known map and the pose, choosing the next cell.

A strategy answers :meth:`Strategy.decide` with the heading of the next step (into a
neighbouring cell) towards a set of target cells, assuming every unknown wall open (the
optimistic map). It may hand itself a value to remember between cells (a plan it is still
following); the explorer passes it back unchanged, so strategies stay pure.

* :class:`FloodFill`: the classic. Cell distances to the targets by breadth-first flood on
  the optimistic map, re-computed at every cell; step to the neighbour with the lowest
  distance, ahead first on ties.
* :class:`FastestSearch`: the exact fastest planner (:func:`planner.route.fastest.plan_fastest`)
  on the optimistic map, from the pose to the targets under a timing model and the search
  profile; the plan is followed cell by cell and planned again only when a sensed wall
  closes a wall it crosses (or the mouse leaves it). Closing walls only removes routes, so
  a plan that crosses no newly closed wall is still the fastest: re-planning only then is
  exact, not a heuristic.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from planner.commands import Op
from planner.errors import NoRouteError
from planner.maze import Cell, Heading, Maze, WallState
from planner.timing.profiles import PROFILES, Profile
from planner.timing import TimingModel
from planner.explore.sensing import flat_walls, lattice_wall_index, wall_index, with_flat_walls


@dataclass(frozen=True)
class Pose:
    """Where the mouse is: a cell centre and one of the four headings."""

    cell: Cell
    heading: Heading


@dataclass(frozen=True)
class Decision:
    """A strategy's answer: the heading of the next step (``None``: no route to any
    target on the optimistic map), what it wants back next time, and whether it planned."""

    heading: Heading | None
    memory: object = None
    replanned: bool = True


class Strategy(Protocol):
    """A search strategy: ``decide(known, pose, targets, memory)`` -> :class:`Decision`."""

    @property
    def name(self) -> str:
        ...

    def decide(self, known: Maze, pose: Pose, targets: frozenset[Cell], memory: object) -> Decision:
        ...


def optimistic(known: Maze) -> Maze:
    """The known map with every unknown wall taken as open (what a searching mouse hopes)."""
    if not known.has_unknown_walls():
        return known
    walls = flat_walls(known).copy()
    walls[walls == WallState.UNKNOWN] = WallState.OPEN
    return with_flat_walls(known, walls)


def passable(maze: Maze) -> np.ndarray:
    """``(width, height, 4)`` booleans: the side of each cell, by Heading, is not known
    closed and leads to a cell in the grid (unknown walls count as open)."""
    w, h = maze.width, maze.height
    xs, ys = np.meshgrid(np.arange(w), np.arange(h), indexing="ij")
    walls = flat_walls(maze)
    sides = np.stack([walls[wall_index(w, h, xs, ys, d)] != WallState.WALL for d in range(4)], axis=-1)
    sides[:, -1, Heading.NORTH] = sides[:, 0, Heading.SOUTH] = False
    sides[-1, :, Heading.EAST] = sides[0, :, Heading.WEST] = False
    return sides


def flood_distances(maze: Maze, targets: frozenset[Cell]) -> np.ndarray:
    """``(width, height)`` cell distances to the nearest target through walls that are not
    known closed (unknown walls open); ``inf`` where no target can be reached."""
    w, h = maze.width, maze.height
    sides = passable(maze).tolist()
    distance = [[-1] * h for _ in range(w)]
    queue: deque[Cell] = deque()
    for x, y in targets:
        distance[x][y] = 0
        queue.append((x, y))
    steps = [(heading.dx, heading.dy) for heading in Heading]
    while queue:
        x, y = queue.popleft()
        here = distance[x][y] + 1
        # A step from the neighbour into (x, y) crosses the same wall as the step out.
        for d, (dx, dy) in enumerate(steps):
            if sides[x][y][d]:
                nx, ny = x + dx, y + dy
                if distance[nx][ny] < 0:
                    distance[nx][ny] = here
                    queue.append((nx, ny))
    result = np.asarray(distance, float)
    result[result < 0] = np.inf
    return result


def _preference(heading: Heading) -> tuple[Heading, ...]:
    """Tie order: ahead, right, left, back."""
    return (heading, heading.right, heading.left, heading.back)


@dataclass(frozen=True)
class FloodFill:
    """Flood-fill: cell distances on the optimistic map, re-computed at every cell."""

    name: str = "floodfill"

    def decide(self, known: Maze, pose: Pose, targets: frozenset[Cell], memory: object) -> Decision:
        distance = flood_distances(known, targets)
        x, y = pose.cell
        best: tuple[float, Heading] | None = None
        for heading in _preference(pose.heading):
            nx, ny = x + heading.dx, y + heading.dy
            if not known.contains((nx, ny)) or known.wall(pose.cell, heading) == WallState.WALL:
                continue
            if distance[nx, ny] < distance[x, y] and (best is None or distance[nx, ny] < best[0]):
                best = (distance[nx, ny], heading)
        return Decision(None if best is None else best[1])


@dataclass(frozen=True)
class FollowedPlan:
    """The plan :class:`FastestSearch` is following: the cells still ahead (the first is
    where the mouse should be), the flat indices of every wall it crosses, its targets."""

    cells: tuple[Cell, ...]
    walls: frozenset[int]
    targets: frozenset[Cell]
    time_s: float


def crossed_walls(maze: Maze, points: Sequence[tuple[int, int]]) -> frozenset[int]:
    """Flat indices of the walls a lattice walk (:func:`planner.maze.lattice.trace`) crosses."""
    return frozenset(index for px, py in points
                     if (index := lattice_wall_index(maze.width, maze.height, px, py)) is not None)


def plan_to(maze: Maze, pose: Pose, targets: frozenset[Cell], model: TimingModel,
            profile: str | Profile) -> FollowedPlan | None:
    """The fastest plan on ``maze`` (open walls only) from ``pose`` to any target, as a
    plan to follow; ``None`` where no target can be reached."""
    from planner.route.fastest import plan_fastest
    from planner.maze.lattice import start_pose, trace

    problem = maze.replace(start=pose.cell, start_heading=pose.heading, goals=targets)
    try:
        plan = plan_fastest(problem, model, profile)
    except NoRouteError:
        return None
    points, _ = trace(plan.program, problem, start_pose(problem))
    return FollowedPlan(plan.route.cells, crossed_walls(maze, points), targets, plan.time_s)


def plan_broken(plan: FollowedPlan, known: Maze) -> bool:
    """Whether a wall the plan crosses is now known closed."""
    walls = flat_walls(known)
    return any(walls[index] == WallState.WALL for index in plan.walls)


SEARCH_PROFILES: dict[str, Profile] = {
    "pivot": PROFILES["pivot"],
    # The smooth set plus the in-place 180 a search mouse makes at a dead end.
    "smooth": Profile("smooth-search", PROFILES["smooth"].ops | {Op.PIVOT_AROUND},
                      "smooth plus the in-place U-turn of a search mouse at a dead end"),
}
"""The command sets a mouse searches with, by name."""


@dataclass(frozen=True)
class FastestSearch:
    """The time-aware search: follow the fastest plan on the optimistic map (``profile``
    ``pivot`` or ``smooth``, the commands the mouse searches with), re-planned when a sensed
    wall breaks it."""

    model: TimingModel
    profile: str = "smooth"
    name: str = "fastest"

    def decide(self, known: Maze, pose: Pose, targets: frozenset[Cell], memory: object) -> Decision:
        plan = memory if isinstance(memory, FollowedPlan) else None
        replanned = False
        if (plan is None or plan.targets != targets or len(plan.cells) < 2
                or plan.cells[0] != pose.cell or plan_broken(plan, known)):
            plan = plan_to(optimistic(known), pose, targets, self.model, SEARCH_PROFILES[self.profile])
            replanned = True
        if plan is None or len(plan.cells) < 2:
            return Decision(None, None, replanned)
        heading = Heading.between(plan.cells[0], plan.cells[1])
        ahead = FollowedPlan(plan.cells[1:], plan.walls, plan.targets, plan.time_s)
        return Decision(heading, ahead, replanned)
