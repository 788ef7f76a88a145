"""The RL part: sim, observation, tabular baseline, the network's planning structure, the
gymnasium adapter, PPO (tiny), checkpoints, evaluation, the CLI commands. Fast: tiny mazes,
short training, one torch thread."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner.commands import Op, format_program
from planner.route.fastest import fastest_on_route, plan_fastest
from planner.timing.program import time_program
from planner.maze.formats import load_maze
from planner.maze.generate import generate
from planner.maze import Heading, Maze, WallState
from planner.rl.evaluate import BfsGreedyAgent, OracleAgent, RandomAgent, evaluate_agent, rollout, summarise
from planner.rl.sim import N_TURNS, BatchSim, MazePool, MazeTables, RewardConfig, action_table, action_times
from planner.rl.tabular import solve
from planner.route.search import bfs
from planner.timing import load_timing
from requirements import need_module

ROOT = Path(__file__).resolve().parents[1]
CLASSIC = load_timing("classic")
torch = need_module("torch")
torch.set_num_threads(1)


def small_mazes(n=6, size=6, kind="braid"):
    return [generate(kind, size, size, seed=s, contest=True) for s in range(n)]


# --------------------------------------------------------------------------- sim

def test_action_mask_follows_the_walls():
    maze = generate("partial-braid", 8, 8, seed=3, contest=True)
    pool = MazePool.of([maze])
    sim = BatchSim(pool, action_times(action_table(8), CLASSIC), 1)
    rng = np.random.default_rng(0)
    for _ in range(200):
        mask = sim.action_mask()[0]
        cell, heading = (int(sim.x[0]), int(sim.y[0])), Heading(int(sim.h[0]))
        # Fk allowed exactly when k cells ahead are open and no goal cell is passed through.
        free, c = 0, cell
        while maze.is_open(c, heading) and maze.contains(maze.neighbour(c, heading)):
            c = maze.neighbour(c, heading)
            free += 1
            if c in maze.goals:
                break
        assert [bool(m) for m in mask[N_TURNS:]] == [k <= free for k in range(1, 8)]
        for i, turned in enumerate((heading.left, heading.right, heading.back)):
            assert mask[i] == maze.is_open(cell, turned)
        valid = np.nonzero(mask)[0]
        sim.step(np.array([rng.choice(valid)]))


def test_step_limit_truncates_and_goal_terminates():
    maze = generate("braid", 6, 6, seed=1, contest=True)
    times = action_times(action_table(6), CLASSIC)
    sim = BatchSim(MazePool.of([maze]), times, 1, max_steps=3)
    results = [sim.step(np.array([0 if sim.action_mask()[0, 0] else int(np.argmax(sim.action_mask()[0]))]))
               for _ in range(3)]
    assert not any(r.terminated[0] for r in results)
    assert results[-1].truncated[0] and not results[0].truncated[0]
    assert sim.steps[0] == 0  # reset itself
    oracle = rollout(OracleAgent(CLASSIC), [maze], CLASSIC)[0]
    assert oracle.success


def test_reward_weights():
    maze = generate("braid", 6, 6, seed=2, contest=True)
    times = action_times(action_table(6), CLASSIC)
    cfg = RewardConfig(goal=5.0, time_weight=2.0, turn_cost=0.1, progress_weight=0.5, stall=0.3, wrong_way=0.7)
    sim = BatchSim(MazePool.of([maze]), times, 1, reward=cfg)
    tables = MazeTables.of(maze)
    for _ in range(30):
        mask = sim.action_mask()[0]
        a = int(np.nonzero(mask)[0][-1])
        before = tables.bfs[sim.y[0], sim.x[0]]
        prev = int(sim.prev[0])
        r = sim.step(np.array([a]))
        fs = r.final_state[0]
        gained = before - tables.bfs[fs[2], fs[1]]
        expected = -2.0 * times[a] - 0.1 * (a < N_TURNS) + 0.5 * min(gained, 2) \
            - 0.3 * (a < N_TURNS and 0 <= prev < N_TURNS) - 0.7 * (gained < 0) + 5.0 * r.terminated[0]
        assert r.reward[0] == pytest.approx(expected)
        if r.terminated[0]:
            break


def test_sim_time_is_the_planners_program_time():
    mazes = small_mazes(4, 8)
    for run, maze in zip(rollout(BfsGreedyAgent(), mazes, CLASSIC), mazes):
        assert run.success
        assert run.sim_time_s == pytest.approx(time_program(run.program, CLASSIC).time_s, abs=1e-9)


# --------------------------------------------------------------------------- tabular

@pytest.mark.parametrize("kind", ["perfect", "braid", "partial-braid", "labyrinth"])
def test_value_iteration_equals_the_fastest_planner(kind):
    for seed in range(3):
        maze = generate(kind, 8, 8, seed=seed, contest=True)
        solution = solve(maze, CLASSIC)
        assert solution.time_s == pytest.approx(plan_fastest(maze, CLASSIC, "pivot").time_s, abs=1e-9)
        assert time_program(solution.program, CLASSIC).time_s == pytest.approx(solution.time_s, abs=1e-9)


def test_value_iteration_on_the_headline_maze():
    maze = load_maze(ROOT / "mazes" / "headline.txt")
    for preset in ("classic", "stuart"):
        model = load_timing(preset)
        assert solve(maze, model).time_s == pytest.approx(plan_fastest(maze, model, "pivot").time_s, abs=1e-9)


# --------------------------------------------------------------------------- network

def test_network_with_the_true_costs_computes_the_exact_values():
    from planner.rl.observation import maze_features
    from planner.rl.policy import MazePolicy
    mazes = small_mazes(3, 8, "partial-braid")
    times = action_times(action_table(8), CLASSIC)
    policy = MazePolicy(8, 8, len(times), iterations=80)
    with torch.no_grad():
        inv = lambda v: torch.log(torch.expm1(torch.as_tensor(v, dtype=torch.float32)))  # noqa: E731
        policy.raw_turn_cost.copy_(inv(times[:N_TURNS]))
        policy.raw_step_cost.copy_(inv(np.diff(times[N_TURNS:], prepend=0.0)))
        plan = policy.plan(torch.as_tensor(maze_features(MazePool.of(mazes))))
    for i, maze in enumerate(mazes):
        exact = torch.as_tensor(solve(maze, CLASSIC).time_to_go).permute(2, 0, 1)
        finite = torch.isfinite(exact)
        assert torch.allclose(-plan.v[i][finite].double(), exact[finite], atol=1e-4)


def test_forward_masks_invalid_actions_and_checkpoints_round_trip(tmp_path):
    from planner.rl import observation
    from planner.rl.policy import MASKED_LOGIT, MazePolicy, PolicyMeta, load_policy, save_policy
    mazes = small_mazes(2, 6)
    pool = MazePool.of(mazes)
    actions = action_table(6)
    sim = BatchSim(pool, action_times(actions, CLASSIC), 2)
    obs = torch.as_tensor(observation.observe(sim))
    mask = torch.as_tensor(sim.action_mask())
    policy = MazePolicy(6, 6, len(actions), iterations=16)
    logits = policy(obs, mask)
    assert logits.shape == mask.shape
    assert (logits[~mask] == MASKED_LOGIT).all() and (logits[mask] > MASKED_LOGIT / 2).all()
    meta = PolicyMeta(6, 6, tuple(c.text for c in actions), "classic", "pivot",
                      {"iterations": 16, "grad_iterations": 4}, tuple(observation.layout(6, 6, len(actions))))
    with torch.no_grad():
        policy.raw_turn_cost.add_(0.25)
    path = save_policy(policy, meta, tmp_path / "p")
    loaded, meta2 = load_policy(path)
    assert meta2 == meta
    assert torch.equal(loaded(obs, mask), policy(obs, mask))
    # The checkpoint is a plain state dict: weights_only loading is enough.
    assert set(torch.load(path, weights_only=True)) == set(policy.state_dict())


def test_observation_layout_is_contiguous_and_holds_no_time_to_go():
    from planner.rl.observation import layout, observe, size
    fields = layout(16, 16, 18)
    assert [f[0] for f in fields] == ["cell", "heading", "feasible", "lookahead", "walls", "bfs", "goal",
                                      "speed", "previous"]
    assert all(a[1] + a[2] == b[1] for a, b in zip(fields, fields[1:]))
    sim = BatchSim(MazePool.of(small_mazes(1, 16)), action_times(action_table(16), CLASSIC), 1)
    assert observe(sim).shape == (1, size(16, 16, 18))


# --------------------------------------------------------------------------- gymnasium

def test_gymnasium_env_passes_check_env():
    need_module("gymnasium")
    from gymnasium.utils.env_checker import check_env
    from planner.rl.gym_env import MazeEnv
    env = MazeEnv(small_mazes(3, 6), max_steps=20)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert info["action_mask"].dtype == bool
    # Time limit is truncation, never termination.
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        valid = np.nonzero(env.action_masks())[0]
        obs, reward, terminated, truncated, info = env.step(valid[0])
        steps += 1
    assert steps <= 20 and (terminated or steps == 20)


# --------------------------------------------------------------------------- PPO

def test_ppo_learns_tiny_mazes_and_is_deterministic(tmp_path):
    from planner.rl.ppo import Args, train
    args = dict(maze_set="braid@6x6*30+partial-braid:0.5@6x6*30", eval_set="braid@6x6*10", disagree_share=0.0,
                total_steps=8 * 32 * 12, num_envs=8, num_steps=32, iterations=16, eval_every=6,
                tensorboard=False, max_steps=64)
    first = train(Args(out=str(tmp_path / "a"), **args))
    second = train(Args(out=str(tmp_path / "b"), **args))
    assert first.metrics["costs"] == second.metrics["costs"]  # seeded: same run twice
    assert first.metrics["eval_success_rate"] == 1.0
    assert first.metrics["eval_median_ratio_fastest"] <= 1.05
    assert (tmp_path / "a" / "policy.pt").is_file() and (tmp_path / "a" / "log.csv").is_file()
    # Resume continues from the last checkpoint and its optimizer state.
    resumed = train(Args(out=str(tmp_path / "a"), resume=str(tmp_path / "a"), **{**args, "total_steps": 8 * 32 * 18}))
    assert resumed.metrics["update"] == 18


# --------------------------------------------------------------------------- evaluation

def test_summary_names_and_gap_closed():
    rows = [
        {"maze": "a", "success": True, "time_s": 9.0, "fastest_time_s": 8.0, "bfs_time_s": 10.0},
        {"maze": "b", "success": False, "time_s": None, "fastest_time_s": 4.0, "bfs_time_s": 5.0},
        {"maze": "c", "success": True, "time_s": 3.0, "fastest_time_s": 3.0, "bfs_time_s": 3.0},
    ]
    s = summarise(rows)
    assert s["success_rate"] == pytest.approx(2 / 3)
    assert s["gap_closed"] == pytest.approx((10 - 9 + 0) / (2 + 1))
    assert s["median_ratio_fastest"] == pytest.approx((9 / 8 + 1) / 2)
    assert s["within_1pct"] == pytest.approx(1 / 3)


def test_reference_agents_bracket_the_problem():
    mazes = small_mazes(6, 8)
    names = [f"m{i}" for i in range(6)]
    oracle = evaluate_agent(OracleAgent(CLASSIC), mazes, names, CLASSIC)
    assert oracle["summary"]["success_rate"] == 1.0
    assert oracle["summary"]["median_ratio_fastest"] == pytest.approx(1.0)
    assert oracle["summary"]["within_1pct"] == 1.0
    for row, maze in zip(oracle["mazes"], mazes):
        assert set(row) >= {"maze", "success", "time_s", "fastest_time_s", "bfs_time_s", "moves", "turns"}
        assert row["bfs_time_s"] == pytest.approx(fastest_on_route(maze, bfs(maze), CLASSIC, "pivot").time_s)
    random = evaluate_agent(RandomAgent(0), mazes, names, CLASSIC, max_steps=8)
    assert random["summary"]["success_rate"] < 1.0
    assert all(r["time_s"] is None for r in random["mazes"] if not r["success"])


def test_shipped_general_policy_plans_a_16x16_maze():
    from planner.rl.plan import PolicyError, plan_rl
    maze = generate("braid", 16, 16, seed=12345, contest=True)
    outcome = plan_rl(maze)
    assert outcome.planner == "rl" and outcome.profile == "pivot" and outcome.timing == "classic"
    assert outcome.time_s == pytest.approx(time_program(outcome.program, CLASSIC).time_s)
    assert outcome.route.end in maze.goals
    assert outcome.time_s <= 1.05 * plan_fastest(maze, CLASSIC, "pivot").time_s
    with pytest.raises(PolicyError):
        plan_rl(generate("braid", 8, 8, seed=1, contest=True))


# --------------------------------------------------------------------------- imports and CLI

def test_planner_imports_stay_light():
    code = ("import sys, planner, planner.rl, planner.rl.sim, planner.rl.ppo, planner.rl.evaluate; "
            "print(sorted(m for m in ('torch', 'gymnasium') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"


class CliResult:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def cli(*argv):
    """Run the CLI in this process (torch is imported once for the whole test run)."""
    import contextlib
    import io
    from micromouse.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return CliResult(code, out.getvalue(), err.getvalue())


def test_cli_evaluate_json_names(tmp_path):
    from planner.maze.formats import save_maze
    paths = []
    for i in range(2):
        path = tmp_path / f"m{i}.txt"
        save_maze(generate("braid", 16, 16, seed=100 + i, contest=True), path)
        paths.append(str(path))
    out = cli("evaluate", "general", *paths, "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert [r["maze"] for r in data["mazes"]] == paths
    assert set(data["summary"]) >= {"success_rate", "median_ratio_fastest", "median_ratio_bfs", "gap_closed",
                                    "within_1pct"}
    bad = cli("evaluate", "no-such-policy", *paths, "--json")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_cli_train_one_maze(tmp_path):
    out = cli("train", str(ROOT / "mazes" / "headline.txt"), "--out", str(tmp_path / "run"), "--total-steps", "768",
              "--num-envs", "8", "--num-steps", "32", "--eval-every", "3", "--iterations", "24", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert Path(data["policy"]).is_file() and Path(data["curve"]).is_file()
    meta = json.loads(Path(data["policy"]).with_suffix(".json").read_text())
    assert meta["reproduce"].startswith("micromouse train ")
    ev = cli("evaluate", data["policy"], str(ROOT / "mazes" / "headline.txt"), "--json")
    assert ev.returncode in (0, 1), ev.stderr


# --------------------------------------------------------------------------- the seed's MLP design

def test_observe_states_matches_observe():
    from planner.rl.observation import observe, observe_states
    pool = MazePool.of(small_mazes(3, 6))
    actions = action_table(6)
    sim = BatchSim(pool, action_times(actions, CLASSIC), 5, seed=2)
    rng = np.random.default_rng(0)
    for _ in range(5):
        sim.step(np.argmax(rng.random((5, len(actions))) * sim.action_mask(), axis=1))
    assert np.array_equal(observe(sim), observe_states(pool, sim.maze, sim.x, sim.y, sim.h, sim.prev, len(actions)))


def test_mlp_policy_masks_reads_only_the_seeds_fields_and_round_trips(tmp_path):
    from planner.rl import observation
    from planner.rl.evaluate import NetworkAgent
    from planner.rl.policy import MASKED_LOGIT, SEED_FIELDS, MlpPolicy, PolicyMeta, load_policy, save_policy
    pool = MazePool.of(small_mazes(2, 6))
    actions = action_table(6)
    sim = BatchSim(pool, action_times(actions, CLASSIC), 2)
    obs = torch.as_tensor(observation.observe(sim))
    mask = torch.as_tensor(sim.action_mask())
    meta = PolicyMeta(6, 6, tuple(c.text for c in actions), "classic", "pivot",
                      {"kind": "mlp", "fields": list(SEED_FIELDS), "hidden": 16, "layers": 2},
                      tuple(observation.layout(6, 6, len(actions))))
    policy = MlpPolicy(6, 6, len(actions), hidden=16)
    logits = policy(obs, mask)
    assert (logits[~mask] == MASKED_LOGIT).all() and (logits[mask] > MASKED_LOGIT / 2).all()
    # bfs, goal, speed and previous are not the seed's state: changing them changes nothing.
    s = observation.field_slices(6, 6, len(actions))
    other = obs.clone()
    other[:, s["bfs"].start:] = 0.5
    assert torch.equal(policy(other, mask), logits)
    path = save_policy(policy, meta, tmp_path / "mlp")
    loaded, meta2 = load_policy(path)
    assert meta2.architecture["kind"] == "mlp" and isinstance(loaded, MlpPolicy)
    assert torch.equal(loaded(obs, mask), logits)
    assert set(torch.load(path, weights_only=True)) == set(policy.state_dict())
    actions_taken = NetworkAgent(loaded).act(sim)
    assert mask.numpy()[np.arange(2), actions_taken].all()


def test_ppo_trains_the_mlp_architecture(tmp_path):
    from planner.rl.policy import load_policy
    from planner.rl.ppo import Args, train
    args = Args(out=str(tmp_path / "m"), architecture="mlp", hidden=32, maze_set="braid@6x6*10",
                eval_set="braid@6x6*4", disagree_share=0.0, total_steps=8 * 32 * 4, num_envs=8, num_steps=32,
                eval_every=2, tensorboard=False, max_steps=64, learning_rate=3e-4, progress_weight=0.1)
    result = train(args)
    assert result.metrics["update"] == 4 and math.isfinite(result.metrics["value_loss"])
    loaded, meta = load_policy(result.checkpoint)
    assert meta.architecture == {"kind": "mlp", "fields": ["cell", "heading", "feasible", "lookahead", "walls"],
                                 "hidden": 32, "layers": 2}
    assert (tmp_path / "m" / "log.csv").read_text().count("\n") == 3
    # The export formats are the VIN's: an mlp gets one line saying so, not a traceback.
    from micromouse.cli import main
    out = tmp_path / "m.onnx"
    assert main(["export", result.checkpoint, "--format", "onnx", "-o", str(out), "--json"]) == 2
    assert not out.exists()
    with pytest.raises(ValueError, match="architecture"):
        train(Args(out=str(tmp_path / "x"), architecture="cnn", maze_set="braid@6x6*2", eval_set="braid@6x6*1",
                   disagree_share=0.0, tensorboard=False))


def test_plan_trained_finds_the_fastest_route_on_a_small_maze(tmp_path):
    from planner.rl.plan import plan_trained
    maze = generate("braid", 6, 6, seed=4, contest=True)
    outcome = plan_trained(maze, "classic", out=tmp_path / "rl", updates=4, num_envs=8)
    fastest = plan_fastest(maze, CLASSIC, "pivot").time_s
    assert outcome.planner == "rl" and outcome.time_s is not None
    assert fastest - 1e-9 <= outcome.time_s <= 1.02 * fastest
    assert time_program(outcome.program, CLASSIC).time_s == pytest.approx(outcome.time_s)


def test_gae_stops_at_episode_ends_and_bootstraps_the_last_step():
    import numpy as np
    from planner.rl.ppo import gae

    rewards = np.array([[1.0], [1.0], [1.0]])
    values = np.array([[0.5], [0.5], [0.5]])
    dones = np.array([[0.0], [1.0], [0.0]])      # the episode ends after step 1
    advantages, returns = gae(rewards, values, dones, np.array([2.0]), gamma=0.5, lam=1.0)
    # step 2 bootstraps the next value; step 1 ends its episode; step 0 sees step 1's return
    assert returns[2, 0] == 1.0 + 0.5 * 2.0
    assert returns[1, 0] == 1.0
    assert returns[0, 0] == 1.0 + 0.5 * 1.0
    assert np.allclose(advantages, returns - values)


def test_the_sim_times_actions_with_the_planner_s_tables():
    """Each action's time is the pivot profile's timing-table number for that command (the
    one plan_fastest weighs), and equal to its duration from rest to rest."""
    from planner.rl.mazesets import randomised_models
    from planner.timing import MotionContext, duration
    from planner.timing.tables import motion_tables

    actions = action_table(16)
    for model in (CLASSIC, load_timing("kerikun-halfsize"), *randomised_models(CLASSIC, 0.3, 4, seed=1)):
        times = action_times(actions, model)
        assert times.tolist() == [duration(c, MotionContext(0.0, 0.0, None), model) for c in actions]
        tables = motion_tables(model, "pivot")
        for a, command in enumerate(actions):
            if command.op == Op.FORWARD and tables.cruise[(0.0, 0.0)][0][command.count] is None:
                assert times[a] == tables.straights[(0.0, 0.0)][0, command.count]
            elif command.op != Op.FORWARD:
                assert times[a] == tables.moves[(command.op, 0.0, False)]
