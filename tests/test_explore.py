"""The search run's core: sensing arithmetic, strategies, the explorer's phases and times."""

from __future__ import annotations

import numpy as np
import pytest

from planner.commands import Command, Op, forward
from planner.maze.generate import generate
from planner.maze import Heading, Maze, WallState
from planner.timing import load_timing
from planner.explore import (ExploreConfig, FastestSearch, FloodFill, Phase, Pose, Sensors,
                             explore, flood_distances, initial_knowledge, optimistic,
                             step_commands)
from planner.explore.sensing import (flat_walls, lattice_wall_index, observe, sensed_indices,
                                     wall_at, wall_index, wall_count)
from planner.maze.formats import parse_maze
from samples import CLEAN

STUART = load_timing("stuart")
CLASSIC = load_timing("classic")


def small_mazes():
    return [generate(kind, 8, 8, seed=seed, contest=True)
            for kind, seed in (("perfect", 1), ("braid", 2), ("partial-braid", 3))]


def test_flat_wall_index_addresses_every_wall_like_the_maze():
    maze = generate("braid", 7, 5, seed=4)
    flat = flat_walls(maze)
    assert flat.shape == (wall_count(7, 5),)
    for x, y in maze.cells():
        for heading in Heading:
            index = wall_at(7, 5, x, y, heading)
            assert index == int(wall_index(7, 5, x, y, int(heading)))
            assert flat[index] == maze.wall((x, y), heading)
            # the lattice point of the same wall names the same index
            px, py = 2 * x + 1 + heading.dx, 2 * y + 1 + heading.dy
            assert lattice_wall_index(7, 5, px, py) == index
    assert lattice_wall_index(7, 5, 1, 1) is None and lattice_wall_index(7, 5, 2, 2) is None


def test_batched_observation_equals_one_mouse_at_a_time():
    mazes = small_mazes()
    truth = np.stack([flat_walls(m) for m in mazes])
    known = np.full_like(truth, WallState.UNKNOWN)
    xs, ys, hs = np.array([0, 3, 7]), np.array([0, 4, 2]), np.array([0, 1, 3])
    sensors = Sensors()
    batch = observe(known, truth, sensed_indices(8, 8, xs, ys, hs, sensors))
    for row, maze in enumerate(mazes):
        one = observe(known[row], truth[row], sensed_indices(8, 8, xs[row], ys[row], hs[row], sensors))
        assert np.array_equal(batch[row], one)
        # exactly front, left and right are now known, and equal the truth
        cell, heading = (int(xs[row]), int(ys[row])), Heading(int(hs[row]))
        for side in Heading:
            index = wall_at(8, 8, *cell, side)
            expected = maze.wall(cell, side) if side != heading.back else WallState.UNKNOWN
            assert one[index] == expected


def test_sensors_are_configurable_and_checked():
    assert Sensors.parse("front").quarter_turns == (0,)
    assert Sensors().text == "front,right,left"
    with pytest.raises(ValueError):
        Sensors.parse("front,up")


def test_the_mouse_starts_knowing_the_boundary_and_the_start_cell():
    truth = small_mazes()[0]
    known = initial_knowledge(truth)
    for x, y in truth.cells():
        for heading in Heading:
            on_boundary = not truth.contains(truth.neighbour((x, y), heading))
            state = known.wall((x, y), heading)
            if on_boundary or (x, y) == truth.start or truth.neighbour((x, y), heading) == truth.start:
                assert state == truth.wall((x, y), heading)
            else:
                assert state == WallState.UNKNOWN


def test_flood_fill_takes_unknown_walls_as_open():
    known = Maze.empty(4, 4, inner=WallState.UNKNOWN)
    distance = flood_distances(known, frozenset({(3, 3)}))
    assert distance[0, 0] == 6 and distance[3, 3] == 0
    walled = known.with_walls([((0, 0), Heading.NORTH, WallState.WALL), ((0, 0), Heading.EAST, WallState.WALL)])
    assert np.isinf(flood_distances(walled, frozenset({(3, 3)}))[0, 0])
    decision = FloodFill().decide(known, Pose((0, 0), Heading.NORTH), frozenset({(3, 3)}), None)
    assert decision.heading == Heading.NORTH  # ahead first among equals
    assert optimistic(known).has_unknown_walls() is False


def test_step_commands_per_search_profile():
    n = Heading.NORTH
    assert step_commands(n, Heading.NORTH, "pivot") == (forward(1),)
    assert step_commands(n, Heading.EAST, "pivot") == (Command(Op.PIVOT_RIGHT), forward(1))
    assert step_commands(n, Heading.WEST, "smooth") == (Command(Op.SEARCH90_LEFT),)
    assert step_commands(n, Heading.SOUTH, "smooth") == (Command(Op.PIVOT_AROUND), forward(1))


@pytest.mark.parametrize("strategy", ["floodfill", "fastest"])
def test_a_finished_search_proves_the_fast_run_optimal(strategy):
    """The stopping rule's promise: once proven, the fast run on the known map is the fast
    run with the whole maze known; and the mouse only ever learned true walls."""
    for truth in small_mazes():
        chosen = FloodFill() if strategy == "floodfill" else FastestSearch(CLASSIC, "smooth")
        result = explore(truth, chosen, ExploreConfig(CLASSIC))
        assert result.success, result.state.failure
        assert result.fast_run_time_s == pytest.approx(result.optimal_fast_run_time_s)
        assert result.explore_time_s >= result.search_time_s > 0
        assert result.return_time_s >= 0
        state = result.state
        assert state.path[0] == truth.start and state.path[-1] == truth.start
        assert any(cell in truth.goals for cell in state.path)
        for a, b in zip(state.path, state.path[1:]):
            assert truth.is_open(a, Heading.between(a, b))
        known, real = flat_walls(state.known), flat_walls(truth)
        seen = known != WallState.UNKNOWN
        assert np.array_equal(known[seen], real[seen])
        assert result.cells_visited == len(set(state.path)) <= 64
        assert state.bumps == 0  # front, left and right sensors see every wall it crosses


def test_fastest_search_replans_only_when_a_wall_breaks_its_plan():
    truth = small_mazes()[0]
    result = explore(truth, FastestSearch(CLASSIC, "pivot"), ExploreConfig(CLASSIC, search_profile="pivot"))
    assert result.success
    assert 0 < result.state.replans < result.state.steps
    flood = explore(truth, FloodFill(), ExploreConfig(CLASSIC))
    assert flood.state.replans == flood.state.steps  # flood-fill decides afresh every cell


def test_search_time_is_the_timing_model_of_the_commands_run():
    """Stuart's model is per cell and per quarter turn: a corridor searched with pivots
    costs exactly its cells and turns."""
    maze = parse_maze(CLEAN.encode()).maze
    result = explore(maze, FloodFill(), ExploreConfig(STUART, search_profile="pivot"))
    assert result.success
    commands = result.state.commands[0]
    cells = sum(c.count for c in commands if c.op == Op.FORWARD)
    quarters = sum({Op.PIVOT_LEFT: 1, Op.PIVOT_RIGHT: 1, Op.PIVOT_AROUND: 2}.get(c.op, 0) for c in commands)
    first_goal = next(i for i, cell in enumerate(result.state.path) if cell in maze.goals)
    assert cells == first_goal > 0  # one F1 per step of the search phase
    assert result.search_time_s == pytest.approx(cells * 0.7753958333 + quarters * 1.8348958333, rel=1e-6)


def test_an_unreachable_goal_fails_cleanly():
    maze = Maze.empty(4, 4).with_walls([((1, 1), Heading.NORTH, WallState.WALL),
                                        ((1, 1), Heading.SOUTH, WallState.WALL),
                                        ((1, 1), Heading.EAST, WallState.WALL),
                                        ((1, 1), Heading.WEST, WallState.WALL)]).replace(goals=[(1, 1)])
    for strategy in (FloodFill(), FastestSearch(CLASSIC)):
        result = explore(maze, strategy, ExploreConfig(CLASSIC))
        assert not result.success and result.search_time_s is None
        assert result.state.phase == Phase.FAILED and "no route" in result.state.failure
        assert result.optimal_fast_run_time_s is None


def test_a_step_limit_ends_a_run_that_cannot_finish():
    truth = small_mazes()[1]
    result = explore(truth, FloodFill(), ExploreConfig(CLASSIC, max_steps=5))
    assert not result.success and "gave up" in result.state.failure
    assert result.state.steps == 5


def test_a_front_only_mouse_bumps_into_walls_it_could_not_see_and_still_learns():
    truth = small_mazes()[0]
    result = explore(truth, FloodFill(), ExploreConfig(CLASSIC, sensors=Sensors.parse("front")))
    known, real = flat_walls(result.state.known), flat_walls(truth)
    seen = known != WallState.UNKNOWN
    assert np.array_equal(known[seen], real[seen])
    assert result.state.bumps > 0


def test_batched_open_sides_match_the_planners_layout():
    from planner.route.search import open_sides
    from planner.explore.sensing import open_sides_batch

    mazes = small_mazes()
    truth = np.stack([flat_walls(m) for m in mazes])
    sides = open_sides_batch(truth, 8, 8)
    for row, maze in enumerate(mazes):
        assert np.array_equal(sides[row], open_sides(maze))
    known = initial_knowledge(mazes[0])
    optimistic_sides = open_sides_batch(flat_walls(known)[None], 8, 8, unknown_open=True)[0]
    assert np.array_equal(optimistic_sides, open_sides(optimistic(known)))
