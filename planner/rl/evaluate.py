"""Roll a policy out on known mazes and compare it with BFS and the fastest-time planner.

Agents (anything with ``act(sim) -> actions``): a trained network (:class:`NetworkAgent`,
greedy: the most likely valid action), and three references: :class:`RandomAgent` (a
random valid action), :class:`BfsGreedyAgent` (the floor: the longest straight that keeps
lowering the BFS distance, else a pivot towards a nearer cell) and :class:`OracleAgent`
(the labelled upper reference: exact value iteration, i.e. the planner's answer).

Per maze: ``maze``, ``success``, ``time_s`` (``None`` when failed), ``fastest_time_s``,
``bfs_time_s`` (the BFS route run as fast as the profile allows), ``moves``, ``turns``,
``program``, ``route`` (cells visited), ``outcome`` (``goal``, ``timeout``, or ``no_route`` for a
maze with no route from the start to the goal: the policy is not run there, and ``program``,
``route`` and every time are ``None``). Summary: ``maze_count``, ``no_route_count``, and over the
other mazes ``success_rate``, ``median_ratio_fastest``, ``median_ratio_bfs`` (over successes),
``gap_closed`` = sum(t_bfs - t_policy) / sum(t_bfs - t_fastest) over the mazes where BFS is
slower than the fastest route (a failure counts as t_bfs), and ``within_1pct``.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

from planner.commands import Command, format_program
from planner.errors import NoRouteError
from planner.route.fastest import fastest_on_route, plan_fastest
from planner.timing.program import time_program
from planner.maze import Maze
from planner.route import Route
from planner.rl.sim import DX, DY, N_TURNS, TURN_QUARTERS, BatchSim, MazePool, action_table
from planner.rl.mazesets import time_tables
from planner.route.search import bfs
from planner.timing import TimingModel


class Agent(Protocol):
    def act(self, sim: BatchSim) -> np.ndarray: ...


@dataclass(frozen=True)
class Rollout:
    success: bool
    program: tuple[Command, ...]
    cells: tuple[tuple[int, int], ...]
    sim_time_s: float


class RandomAgent:
    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, sim: BatchSim) -> np.ndarray:
        mask = sim.action_mask()
        return np.argmax(self.rng.random(mask.shape) * mask, axis=1)


class BfsGreedyAgent:
    """Follow BFS distances greedily, running each straight as far as the distance keeps
    falling (the BFS route as fast as the commands allow, without any look at time)."""

    def act(self, sim: BatchSim) -> np.ndarray:
        mask = sim.action_mask()
        out = np.zeros(sim.batch, np.int64)
        pool = sim.pool
        for i in range(sim.batch):
            m, x, y, h = sim.maze[i], sim.x[i], sim.y[i], sim.h[i]
            dist = pool.bfs[m]
            d0 = dist[y, x]
            k = 0
            while mask[i, N_TURNS + k] and dist[y + DY[h] * (k + 1), x + DX[h] * (k + 1)] == d0 - (k + 1):
                k += 1
                if k == sim.kmax:
                    break
            if k:
                out[i] = N_TURNS + k - 1
                continue
            best, choice = None, 0
            for a, q in enumerate(TURN_QUARTERS):
                nh = (h + q) % 4
                if mask[i, a]:
                    dn = dist[y + DY[nh], x + DX[nh]]
                    if best is None or dn < best:
                        best, choice = dn, a
            out[i] = choice
        return out


class OracleAgent:
    """The exact answer (value iteration with the true times): an upper reference only."""

    def __init__(self, model: TimingModel) -> None:
        self.model = model
        self._q: dict[int, np.ndarray] = {}

    def act(self, sim: BatchSim) -> np.ndarray:
        from planner.rl.tabular import q_values, solve
        out = np.zeros(sim.batch, np.int64)
        times = sim.time_tables[0]
        for i in range(sim.batch):
            m = int(sim.maze[i])
            if m not in self._q:
                from planner.rl.sim import MazeTables
                sol = solve(sim.pool.mazes[m], self.model)
                self._q[m] = q_values(MazeTables.of(sim.pool.mazes[m]), times, sol.time_to_go)
            out[i] = int(np.argmin(self._q[m][sim.y[i], sim.x[i], sim.h[i]]))
        return out


class NetworkAgent:
    """A :class:`planner.rl.policy.MazePolicy`, greedy (argmax of the masked logits); the
    plan of each pool maze is computed once. An :class:`planner.rl.policy.MlpPolicy` is
    run on the flat observation of every step."""

    def __init__(self, policy: Any, batch_plans: int = 32) -> None:
        self.policy = policy
        self.batch_plans = batch_plans
        self._pool: MazePool | None = None

    def _plans(self, pool: MazePool) -> None:
        import torch
        from planner.rl.observation import maze_features
        static = torch.as_tensor(maze_features(pool))
        qs, vs = [], []
        with torch.no_grad():
            for i in range(0, len(pool), self.batch_plans):
                plan = self.policy.plan(static[i:i + self.batch_plans])
                qs.append(plan.q)
                vs.append(plan.v)
        self.q = torch.cat(qs)
        self._pool = pool

    def act(self, sim: BatchSim) -> np.ndarray:
        import torch
        if not hasattr(self.policy, "plan"):  # an MLP over the flat observation
            from planner.rl.observation import observe
            with torch.no_grad():
                logits = self.policy(torch.as_tensor(observe(sim)), torch.as_tensor(sim.action_mask()))
            return logits.argmax(dim=1).numpy()
        if self._pool is not sim.pool:
            self._plans(sim.pool)
        mask = torch.as_tensor(sim.action_mask())
        q = self.q[torch.as_tensor(sim.maze), torch.as_tensor(sim.h), torch.as_tensor(sim.y),
                   torch.as_tensor(sim.x)]
        q = torch.where(mask, q, torch.full_like(q, -float("inf")))
        return q.argmax(dim=1).numpy()


def rollout(agent: Agent, mazes: Sequence[Maze], model: TimingModel, *, max_steps: int = 1024,
            pool: MazePool | None = None) -> list[Rollout]:
    """One greedy episode per maze, all mazes stepped together."""
    pool = pool or MazePool.of(mazes)
    w, h = pool.size
    actions = action_table(max(w, h))
    sim = BatchSim(pool, time_tables(actions, model), len(mazes), max_steps=max_steps)
    sim.reset_envs(np.arange(len(mazes)), np.arange(len(mazes)))
    done = np.zeros(len(mazes), bool)
    success = np.zeros(len(mazes), bool)
    times = np.zeros(len(mazes))
    programs: list[list[Command]] = [[] for _ in mazes]
    cells: list[list[tuple[int, int]]] = [[(int(sim.x[i]), int(sim.y[i]))] for i in range(len(mazes))]
    while not done.all():
        a = agent.act(sim)
        before = (sim.x.copy(), sim.y.copy())
        result = sim.step(a)
        for i in np.nonzero(~done)[0]:
            command = actions[int(a[i])]
            programs[i].append(command)
            if a[i] >= N_TURNS:
                _, x1, y1, h1 = result.final_state[i]
                x0, y0 = int(before[0][i]), int(before[1][i])
                for j in range(1, int(a[i]) - N_TURNS + 2):
                    cells[i].append((x0 + int(DX[h1]) * j, y0 + int(DY[h1]) * j))
            if result.terminated[i] or result.truncated[i]:
                done[i] = True
                success[i] = bool(result.terminated[i])
                times[i] = result.final_time[i]
    return [Rollout(bool(success[i]), tuple(programs[i]), tuple(cells[i]), float(times[i]))
            for i in range(len(mazes))]


def reference_times(maze: Maze, model: TimingModel, profile: str = "pivot") -> tuple[float | None, float | None]:
    """(fastest time, BFS route run as fast as possible), ``None`` where no route."""
    try:
        fastest = plan_fastest(maze, model, profile).time_s
    except NoRouteError:
        return None, None
    try:
        slow = fastest_on_route(maze, bfs(maze.known()), model, profile).time_s
    except NoRouteError:
        slow = None
    return fastest, slow


def evaluate_agent(agent: Agent, mazes: Sequence[Maze], names: Sequence[str], model: TimingModel, *,
                   profile: str = "pivot", max_steps: int = 1024,
                   references: Sequence[tuple[float | None, float | None]] | None = None) -> dict[str, Any]:
    """``{"mazes": [...], "summary": {...}}`` (names as in the module docstring)."""
    if profile != "pivot":
        raise ValueError(f"the RL sim runs the pivot profile only, not {profile!r}")
    refs = list(references) if references is not None else [reference_times(m, model, profile) for m in mazes]
    # a maze without a route is not a test of the policy: it is not run there (a run would
    # only time out after max_steps commands of wandering) and is left out of the rates
    routed = [i for i, (fastest, _) in enumerate(refs) if fastest is not None]
    runs = dict(zip(routed, rollout(agent, [mazes[i] for i in routed], model, max_steps=max_steps))) if routed else {}
    rows = []
    for i, (name, maze, (fastest, slow)) in enumerate(zip(names, mazes, refs)):
        if i not in runs:
            rows.append({"maze": name, "success": False, "outcome": "no_route", "time_s": None,
                         "fastest_time_s": None, "bfs_time_s": None, "moves": None, "turns": None,
                         "program": None, "route": None})
            continue
        run = runs[i]
        row: dict[str, Any] = {"maze": name, "success": run.success, "outcome": "goal" if run.success else "timeout",
                               "time_s": None, "fastest_time_s": fastest, "bfs_time_s": slow,
                               "moves": None, "turns": None, "program": format_program(run.program),
                               "route": [list(c) for c in run.cells]}
        if run.success:
            route = Route(run.cells, maze.start_heading)
            row.update(time_s=time_program(run.program, model).time_s, moves=route.moves, turns=route.turns)
        rows.append(row)
    return {"mazes": rows, "summary": summarise(rows)}


def summarise(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The summary of per-maze rows (names as in the module docstring); mazes with no route
    (``outcome`` ``no_route``) are counted in ``no_route_count`` and left out of every rate."""
    no_route = [r for r in rows if r.get("outcome") == "no_route"]
    rows = [r for r in rows if r.get("outcome") != "no_route"]
    n = len(rows)
    ok = [r for r in rows if r["success"]]
    ratio_fastest = [r["time_s"] / r["fastest_time_s"] for r in ok if r["fastest_time_s"]]
    ratio_bfs = [r["time_s"] / r["bfs_time_s"] for r in ok if r["bfs_time_s"]]
    gap = saved = 0.0
    for r in rows:
        if r["bfs_time_s"] is None or r["fastest_time_s"] is None:
            continue
        if r["bfs_time_s"] - r["fastest_time_s"] > 1e-9:
            gap += r["bfs_time_s"] - r["fastest_time_s"]
            t = r["time_s"] if r["success"] else r["bfs_time_s"]
            saved += r["bfs_time_s"] - t
    within = [r for r in ok if r["fastest_time_s"] and r["time_s"] <= 1.01 * r["fastest_time_s"]]
    return {"maze_count": n + len(no_route), "no_route_count": len(no_route),
            "success_rate": len(ok) / n if n else None,
            "crash_rate": 0.0 if n else None, "timeout_rate": (n - len(ok)) / n if n else None,
            "median_ratio_fastest": statistics.median(ratio_fastest) if ratio_fastest else None,
            "median_ratio_bfs": statistics.median(ratio_bfs) if ratio_bfs else None,
            "gap_closed": saved / gap if gap > 0 else None,
            "within_1pct": len(within) / n if n else None,
            "mean_time_s": statistics.fmean(r["time_s"] for r in ok) if ok else None}
