"""BFS and Dijkstra against independent references: scipy's csgraph and brute force."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from planner.errors import InvalidMazeError, NoRouteError
from planner.maze import Heading, Maze, WallState, reachable_cells
from planner.route import Route
from planner.route.search import bfs, dijkstra


@st.composite
def random_mazes(draw, max_size=6):
    w = draw(st.integers(1, max_size))
    h = draw(st.integers(1, max_size))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    density = draw(st.floats(0.0, 0.6))
    horizontal = (rng.random((h + 1, w)) < density).astype(np.uint8)
    vertical = (rng.random((h, w + 1)) < density).astype(np.uint8)
    horizontal[0, :] = horizontal[h, :] = 1
    vertical[:, 0] = vertical[:, w] = 1
    cells = [(x, y) for x in range(w) for y in range(h)]
    start = draw(st.sampled_from(cells))
    goals = draw(st.sets(st.sampled_from(cells), min_size=1, max_size=3))
    return Maze.from_arrays(horizontal, vertical, start=start, goals=goals)


def cell_graph(maze, cost=lambda cell, heading: 1.0):
    index = {cell: i for i, cell in enumerate(maze.cells())}
    rows, cols, data = [], [], []
    for cell in maze.cells():
        for heading, nxt in maze.open_moves(cell):
            rows.append(index[cell])
            cols.append(index[nxt])
            data.append(cost(cell, heading))
    n = len(index)
    return index, csr_matrix((data, (rows, cols)), shape=(n, n))


def reference_distance(maze, cost=lambda cell, heading: 1.0):
    index, graph = cell_graph(maze, cost)
    dist = csgraph_dijkstra(graph, indices=index[maze.start])
    return min(dist[index[g]] for g in maze.goals)


def assert_valid(maze, route):
    assert route.start == maze.start and route.end in maze.goals
    assert not any(cell in maze.goals for cell in route.cells[:-1])
    for a, b in zip(route.cells, route.cells[1:]):
        assert maze.is_open(a, Heading.between(a, b))


@settings(max_examples=150, deadline=None)
@given(random_mazes())
def test_bfs_is_a_shortest_valid_route_or_says_none(maze):
    expected = reference_distance(maze)
    if not np.isfinite(expected):
        with pytest.raises(NoRouteError):
            bfs(maze)
        assert not (reachable_cells(maze) & maze.goals)
        return
    route = bfs(maze)
    assert_valid(maze, route)
    assert route.moves == expected


def simple_paths(maze, limit):
    """Every simple path from the start that ends at its first goal cell, up to ``limit`` moves."""
    def extend(path):
        if path[-1] in maze.goals:
            yield path
            return
        if len(path) > limit:
            return
        for _, nxt in maze.open_moves(path[-1]):
            if nxt not in path:
                yield from extend(path + [nxt])
    yield from extend([maze.start])


@settings(max_examples=80, deadline=None)
@given(random_mazes(max_size=4))
def test_bfs_breaks_ties_by_fewest_turns(maze):
    if not np.isfinite(reference_distance(maze)):
        return
    route = bfs(maze)
    shortest = [Route(tuple(p), maze.start_heading) for p in simple_paths(maze, route.moves)
                if len(p) - 1 == route.moves]
    assert route.turns == min(r.turns for r in shortest)


@settings(max_examples=100, deadline=None)
@given(random_mazes(), st.integers(0, 2**32 - 1))
def test_dijkstra_matches_csgraph_for_any_non_negative_step_costs(maze, seed):
    rng = np.random.default_rng(seed)
    table = {(cell, h): float(rng.integers(0, 10)) for cell in maze.cells() for h in Heading}
    cost = lambda cell, heading: table[(cell, heading)]  # noqa: E731
    expected = reference_distance(maze, cost)
    if not np.isfinite(expected):
        with pytest.raises(NoRouteError):
            dijkstra(maze, cost)
        return
    result = dijkstra(maze, cost)
    assert_valid(maze, result.route)
    assert result.cost == pytest.approx(expected)
    assert result.cost == pytest.approx(sum(cost(a, Heading.between(a, b))
                                            for a, b in zip(result.route.cells, result.route.cells[1:])))


def test_turn_cost_prefers_the_straighter_route():
    # A 3x3 open maze: to reach (2, 2) a staircase and an L are equally short.
    maze = Maze.empty(3, 3, goals=[(2, 2)])
    assert bfs(maze).turns == 1
    result = dijkstra(maze, turn_cost=5.0)
    assert result.route.turns == 1 and result.cost == 4 + 5


def test_same_input_same_route():
    maze = Maze.empty(8, 8)
    assert len({bfs(maze) for _ in range(5)}) == 1


def test_no_route_is_a_typed_lookup_error():
    maze = Maze.empty(4, 4).with_walls([((0, 0), Heading.NORTH, WallState.WALL),
                                        ((0, 0), Heading.EAST, WallState.WALL)])
    with pytest.raises(NoRouteError) as caught:
        bfs(maze)
    assert isinstance(caught.value, LookupError) and "no route" in str(caught.value)


def test_unknown_walls_block_the_route():
    maze = Maze.empty(2, 1, goals=[(1, 0)]).with_walls([((0, 0), Heading.EAST, WallState.UNKNOWN)])
    with pytest.raises(NoRouteError):
        bfs(maze)


def test_negative_costs_are_refused():
    with pytest.raises(InvalidMazeError):
        dijkstra(Maze.empty(3, 1, goals=[(2, 0)]), lambda c, h: -1.0)
    with pytest.raises(InvalidMazeError):
        dijkstra(Maze.empty(2, 2), turn_cost=-1)


def test_start_on_a_goal_is_a_zero_move_route():
    route = bfs(Maze.empty(1, 1))
    assert route.moves == 0 and route.pivot_program() == ()


def test_a_gap_in_the_boundary_leads_nowhere():
    maze = Maze.empty(2, 1, goals=[(1, 0)]).with_walls([((0, 0), Heading.EAST, WallState.WALL),
                                                         ((0, 0), Heading.WEST, WallState.OPEN),
                                                         ((1, 0), Heading.NORTH, WallState.OPEN)])
    with pytest.raises(NoRouteError):
        bfs(maze)
    assert bfs(maze.with_walls([((0, 0), Heading.EAST, WallState.OPEN)])).moves == 1
