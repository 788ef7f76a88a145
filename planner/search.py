"""Shortest routes: BFS (fewest moves) and Dijkstra (any non-negative step costs).

Both search the graph of (cell, heading) states, so ties between equally short routes break
the same way every time: fewer turns first (90 degrees = 1, 180 = 2), then the order
N, E, S, W of the first differing step. Only known-open walls are passed; unknown walls
count as walls. The route ends at the first goal cell reached.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Callable

from planner.errors import InvalidMazeError, NoRouteError
from planner.maze import Cell, Heading, Maze
from planner.route import Route

StepCost = Callable[[Cell, Heading], float]
"""The cost of leaving ``cell`` towards ``heading`` (into the neighbouring cell)."""


@dataclass(frozen=True)
class SearchResult:
    route: Route
    cost: float


def _turn_units(a: Heading, b: Heading) -> int:
    quarters = (b - a) % 4
    return min(quarters, 4 - quarters)


def _search(maze: Maze, step_cost: StepCost | None, turn_cost: float) -> SearchResult:
    goals = maze.goals
    start = (maze.start, maze.start_heading)
    best: dict[tuple[Cell, Heading], tuple[float, int]] = {start: (0.0, 0)}
    parent: dict[tuple[Cell, Heading], tuple[Cell, Heading] | None] = {start: None}
    queue: list[tuple[float, int, int, Cell, Heading]] = [(0.0, 0, 0, maze.start, maze.start_heading)]
    order = 0
    while queue:
        cost, turns, _, cell, heading = heapq.heappop(queue)
        state = (cell, heading)
        if best[state] < (cost, turns):
            continue
        if cell in goals:
            return SearchResult(_unwind(parent, state, maze.start_heading), cost)
        for move, nxt in maze.open_moves(cell):
            units = _turn_units(heading, move)
            step = 1.0 if step_cost is None else float(step_cost(cell, move))
            if not step >= 0 or math.isinf(step):
                raise InvalidMazeError(f"step cost {step} out of {cell} {move.name} is not a finite non-negative number")
            key = (cost + step + turn_cost * units, turns + units)
            target = (nxt, move)
            if target not in best or key < best[target]:
                best[target] = key
                parent[target] = state
                order += 1
                heapq.heappush(queue, (key[0], key[1], order, nxt, move))
    raise NoRouteError(f"no route from start {maze.start} to the goal {sorted(goals)}")


def _unwind(parent: dict, state: tuple[Cell, Heading], start_heading: Heading) -> Route:
    cells = []
    node = state
    while node is not None:
        cells.append(node[0])
        node = parent[node]
    return Route(tuple(reversed(cells)), start_heading)


def bfs(maze: Maze) -> Route:
    """The route with the fewest cell-to-cell moves (fewest turns among those)."""
    return _search(maze, None, 0.0).route


def dijkstra(maze: Maze, step_cost: StepCost | None = None, *, turn_cost: float = 0.0) -> SearchResult:
    """The cheapest route where each step costs ``step_cost(cell, heading)`` and each quarter
    turn ``turn_cost``; fewer turns break ties. Costs must be non-negative."""
    if not turn_cost >= 0 or math.isinf(turn_cost):
        raise InvalidMazeError(f"turn cost {turn_cost} is not a finite non-negative number")
    return _search(maze, step_cost, turn_cost)


def reachable_cells(maze: Maze) -> frozenset[Cell]:
    """Every cell reachable from the start through known-open walls."""
    seen = {maze.start}
    frontier = [maze.start]
    while frontier:
        cell = frontier.pop()
        for _, nxt in maze.open_moves(cell):
            if nxt not in seen:
                seen.add(nxt)
                frontier.append(nxt)
    return frozenset(seen)
