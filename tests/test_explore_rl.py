"""The learned search policy: the partially observed search sim, its masking rule (known walls
only: stop short, crash without a front sensor), the policy as an explorer strategy, training."""

import json

import numpy as np
import pytest
from requirements import need_module

torch = need_module("torch")
torch.set_num_threads(1)

from micromouse.cli import main  # noqa: E402
from planner.explore import ExploreConfig, Sensors, explore  # noqa: E402
from planner.explore.learned import (LearnedSearch, SearchArgs, SearchSim, SimFloodFill,  # noqa: E402
                                     evaluate_search, load_search_policy, search_features,
                                     train_search)
from planner.explore.sensing import flat_walls, initial_knowledge, open_sides_batch  # noqa: E402
from planner.maze.formats import save_maze  # noqa: E402
from planner.maze.generate import generate  # noqa: E402
from planner.maze import Heading, Maze, WallState  # noqa: E402
from planner.rl.sim import N_TURNS, action_table, action_times  # noqa: E402
from planner.timing import load_timing  # noqa: E402

MODEL = load_timing("classic")


def table(size):
    return action_times(action_table(size), MODEL)


def corridor() -> Maze:
    """4x4, open inside but for a wall north of (0, 1); start (0, 0) facing north."""
    maze = Maze.empty(4, 4, start=(0, 0), goals=[(3, 3)], start_heading=Heading.NORTH)
    return maze.with_walls([((0, 1), Heading.NORTH, WallState.WALL), ((0, 0), Heading.EAST, WallState.WALL)])


def test_a_straight_into_a_wall_it_assumed_open_stops_short():
    sim = SearchSim([corridor()], table(4), 1)
    mask = sim.action_mask()
    assert mask[0, N_TURNS + 2]                          # F3: the wall north of (0, 1) is unknown
    step = sim.step(np.array([N_TURNS + 2]))
    assert (sim.x[0], sim.y[0]) == (0, 1)
    assert step.stopped_short[0] and not step.crashed[0]
    assert step.reward[0] == pytest.approx(-table(4)[N_TURNS])   # timed as the F1 it ran
    assert not sim.action_mask()[0, N_TURNS]             # now known closed: masked


def test_without_a_front_sensor_the_same_straight_crashes_and_ends_the_episode():
    sim = SearchSim([corridor()], table(4), 1, sensors=Sensors(frozenset({"left", "right"})))
    step = sim.step(np.array([N_TURNS + 2]))
    assert step.crashed[0] and not step.terminated[0]
    assert (sim.x[0], sim.y[0]) == (0, 0)                # the env was reset for a new episode


def test_with_the_classic_sensors_random_valid_actions_never_crash_and_the_map_stays_true():
    mazes = [generate("partial-braid", 8, 8, seed=s, contest=True) for s in range(4)]
    sim = SearchSim(mazes, table(8), 8, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(150):
        mask = sim.action_mask()
        assert mask.any(axis=1).all()
        step = sim.step(np.argmax(rng.random(mask.shape) * mask, axis=1))
        assert not step.crashed.any()
        known = sim.known != WallState.UNKNOWN
        assert (sim.known[known] == sim.truth[sim.maze][known]).all()


def test_features_show_only_what_is_sensed():
    maze = generate("braid", 8, 8, seed=5, contest=True)
    known = flat_walls(initial_knowledge(maze))[None, :]
    target = np.zeros((1, 8, 8), bool)
    target[0, 3:5, 3:5] = True
    features = search_features(known, target, 8, 8)
    n = 64
    optimistic = open_sides_batch(known, 8, 8, unknown_open=True).transpose(0, 3, 1, 2).reshape(1, -1)
    assert (features[:, :4 * n] == optimistic).all()
    assert features[0, 4 * n:8 * n].sum() < 4 * n / 4   # little is known at the start
    assert features[0, 8 * n + 3 * 8 + 3] == 0 and features[0, 9 * n + 3 * 8 + 3] == 1


def test_flood_fill_in_the_sim_always_reaches_the_goal():
    mazes = [generate(kind, 8, 8, seed=s, contest=True) for s, kind in enumerate(["perfect", "braid", "partial-braid"])]
    summary = evaluate_search(SimFloodFill(), mazes, table(8), max_steps=400)
    assert summary["success_rate"] == 1.0 and summary["crash_rate"] == 0.0


def test_the_shipped_policy_searches_a_smaller_maze_as_an_explorer_strategy():
    maze = generate("partial-braid", 8, 8, seed=11, contest=True)
    result = explore(maze, LearnedSearch.load("search"), ExploreConfig(MODEL))
    assert result.success and result.strategy == "rl"
    assert result.fast_run_time_s == pytest.approx(result.optimal_fast_run_time_s)
    with pytest.raises(ValueError, match="trained on 16x16"):
        LearnedSearch.load("search").for_size(20, 20)


def test_explore_strategy_rl_json(tmp_path, capsys):
    path = tmp_path / "m8.txt"
    save_maze(generate("braid", 8, 8, seed=4, contest=True), path)
    assert main(["explore", str(path), "--strategy", "rl", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["strategy"] == "rl" and result["success"] is True


def test_training_writes_a_loadable_policy(tmp_path):
    args = SearchArgs(out=str(tmp_path / "run"), maze_set="braid@6x6*4", eval_set="braid@6x6*2",
                      num_envs=4, num_steps=8, minibatch=16, max_updates=2, eval_every=1, max_minutes=0)
    metrics = train_search(args)
    assert metrics["update"] == 2 and 0.0 <= metrics["eval_success_rate"] <= 1.0
    policy, meta = load_search_policy(str(tmp_path / "run" / "search.pt"))
    assert meta.architecture["kind"] == "search-value-iteration-network" and policy.width == 6
    assert (tmp_path / "run" / "log.csv").read_text().count("\n") == 3
