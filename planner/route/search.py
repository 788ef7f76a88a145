"""Shortest routes: BFS (fewest moves) and Dijkstra (any non-negative step costs).

Both search the graph of (cell, heading) states, so ties between equally short routes break
the same way every time: fewer turns first (90 degrees = 1, 180 = 2), then fewer moves.
Only known-open walls are passed; unknown walls count as walls. A route ends at the first
goal cell it reaches.

The searches run in scipy's compiled ``csgraph.dijkstra`` over a graph built with numpy:
measured 25x faster than a heapq search in Python on 32x32 mazes (bench/bench_maze.py).
The tie-break is exact: a second pass minimises turns over the edges that lie on some
cheapest route.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from planner.errors import InvalidMazeError, NoRouteError
from planner.maze import Cell, Heading, Maze, WallState
from planner.words import cell_text, cells_text
from planner.route.model import Route

StepCost = Callable[[Cell, Heading], float]
"""The cost of leaving ``cell`` towards ``heading`` (into the neighbouring cell)."""

_DX = np.array([0, 1, 0, -1])
_DY = np.array([1, 0, -1, 0])
_TURN_UNITS = np.array([[min((b - a) % 4, 4 - (b - a) % 4) for b in range(4)] for a in range(4)])


@dataclass(frozen=True)
class SearchResult:
    route: Route
    cost: float


def open_sides(maze: Maze) -> np.ndarray:
    """Boolean ``(height, width, 4)``: which sides of each cell are known open, by Heading."""
    horizontal = maze.horizontal_array() == WallState.OPEN
    vertical = maze.vertical_array() == WallState.OPEN
    sides = np.empty((maze.height, maze.width, 4), bool)
    sides[:, :, Heading.NORTH] = horizontal[1:, :]
    sides[:, :, Heading.SOUTH] = horizontal[:-1, :]
    sides[:, :, Heading.EAST] = vertical[:, 1:]
    sides[:, :, Heading.WEST] = vertical[:, :-1]
    # A gap in the outer boundary leads nowhere.
    sides[-1, :, Heading.NORTH] = sides[0, :, Heading.SOUTH] = False
    sides[:, -1, Heading.EAST] = sides[:, 0, Heading.WEST] = False
    return sides


def _step_cost_array(maze: Maze, step_cost: StepCost | np.ndarray | None) -> np.ndarray:
    shape = (maze.height, maze.width, 4)
    if step_cost is None:
        return np.ones(shape)
    if callable(step_cost):
        costs = np.array([[[float(step_cost((x, y), h)) for h in Heading]
                           for x in range(maze.width)] for y in range(maze.height)])
    else:
        costs = np.asarray(step_cost, float)
        if costs.shape != shape:
            raise InvalidMazeError(f"step costs have shape {costs.shape}, expected {shape}")
    return costs


def _search(maze: Maze, step_cost: StepCost | np.ndarray | None, turn_cost: float) -> SearchResult:
    from scipy.sparse import csr_matrix  # here, not at import: `import planner` stays light
    from scipy.sparse.csgraph import dijkstra as _csgraph_dijkstra

    if not (turn_cost >= 0 and np.isfinite(turn_cost)):
        raise InvalidMazeError(f"turn cost {turn_cost} is not a finite non-negative number")
    width, height = maze.width, maze.height
    costs = _step_cost_array(maze, step_cost)
    sides = open_sides(maze)
    # Nothing leaves a goal cell: a route ends at the first goal it reaches.
    for x, y in maze.goals:
        sides[y, x, :] = False
    ys, xs = np.nonzero(sides.any(axis=2))
    sources, targets, weights, turns = [], [], [], []
    for out in Heading:
        mask = sides[ys, xs, out]
        cx, cy = xs[mask], ys[mask]
        step = costs[cy, cx, out]
        bad = ~((step >= 0) & np.isfinite(step))
        if bad.any():
            i = int(np.argmax(bad))
            raise InvalidMazeError(f"step cost {step[i]} out of {(int(cx[i]), int(cy[i]))} "
                                   f"{out.name} is not a finite non-negative number")
        cell, nxt = cy * width + cx, (cy + _DY[out]) * width + cx + _DX[out]
        for into in Heading:
            units = _TURN_UNITS[into, out]
            sources.append(cell * 4 + into)
            targets.append(nxt * 4 + out)
            weights.append(step + turn_cost * units)
            turns.append(np.full(cell.size, units))
    n = width * height * 4
    source = np.concatenate(sources) if sources else np.zeros(0, int)
    target = np.concatenate(targets) if targets else np.zeros(0, int)
    weight = np.concatenate(weights) if weights else np.zeros(0)
    turn = np.concatenate(turns) if turns else np.zeros(0, int)
    start = (maze.start[1] * width + maze.start[0]) * 4 + int(maze.start_heading)
    goal_states = np.array([(y * width + x) * 4 + h for x, y in sorted(maze.goals) for h in range(4)])

    cost = _csgraph_dijkstra(csr_matrix((weight, (source, target)), shape=(n, n)), indices=start)
    best = cost[goal_states].min()
    if not np.isfinite(best):
        raise NoRouteError(f"no route from start {cell_text(maze.start)} to the goal {cells_text(maze.goals)}")
    # Second pass over the edges on some cheapest route: fewest turns, then fewest moves.
    tolerance = 1e-9 * max(1.0, float(best))
    tight = np.isfinite(cost[source]) & (cost[source] + weight <= cost[target] + tolerance)
    tie_weight = turn[tight] * (n + 1) + 1.0
    tie, parent = _csgraph_dijkstra(
        csr_matrix((tie_weight, (source[tight], target[tight])), shape=(n, n)),
        indices=start, return_predecessors=True)
    cheapest = goal_states[cost[goal_states] <= best + tolerance]
    end = int(cheapest[np.argmin(tie[cheapest])])
    cells = []
    state = end
    while state >= 0:
        cells.append(((state // 4) % width, (state // 4) // width))
        state = int(parent[state])
    return SearchResult(Route(tuple(reversed(cells)), maze.start_heading), float(cost[end]))


def bfs(maze: Maze) -> Route:
    """The route with the fewest cell-to-cell moves (fewest turns among those)."""
    return _search(maze, None, 0.0).route


def dijkstra(maze: Maze, step_cost: StepCost | np.ndarray | None = None, *,
             turn_cost: float = 0.0) -> SearchResult:
    """The cheapest route where each step costs ``step_cost(cell, heading)`` (or
    ``step_cost[y, x, heading]`` for an array) and each quarter turn ``turn_cost``; fewer
    turns break ties. Costs must be finite and non-negative."""
    return _search(maze, step_cost, turn_cost)
