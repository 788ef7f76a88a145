"""The tabular baseline: exact value iteration over (cell, heading) for one known maze.

Under the pivot profile every command runs from rest to rest, so the motion context
carries nothing and the state is just (cell, heading): value iteration over it with the
sim's actions and times is exact. It is the RL problem solved without learning, and a
check on the fastest-time planner (``tests/test_rl.py`` compares the two).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.commands import Command
from planner.maze import Maze
from planner.rl.sim import DX, DY, N_TURNS, TURN_QUARTERS, MazeTables, action_table, action_times
from planner.timing import TimingModel


@dataclass(frozen=True)
class TabularSolution:
    """Time-to-go of every (y, x, heading) (inf: no way to a goal), the greedy program
    from the start and its time."""

    time_to_go: np.ndarray
    program: tuple[Command, ...]
    time_s: float
    sweeps: int


def q_values(tables: MazeTables, times: np.ndarray, value: np.ndarray) -> np.ndarray:
    """(H, W, 4, A) time of each action plus the value where it lands (inf where masked)."""
    h, w, _ = tables.open.shape
    n_actions = times.shape[0]
    kmax = n_actions - N_TURNS
    ys, xs, hs = np.meshgrid(np.arange(h), np.arange(w), np.arange(4), indexing="ij")
    q = np.full((h, w, 4, n_actions), np.inf)
    for i, quarters in enumerate(TURN_QUARTERS):
        turned = (hs + quarters) % 4
        ok = tables.run[ys, xs, turned] > 0
        q[..., i] = np.where(ok, times[i] + value[ys, xs, turned], np.inf)
    run = tables.run[ys, xs, hs]
    for k in range(1, kmax + 1):
        ok = run >= k
        ny = np.clip(ys + DY[hs] * k, 0, h - 1)
        nx = np.clip(xs + DX[hs] * k, 0, w - 1)
        q[..., N_TURNS + k - 1] = np.where(ok, times[N_TURNS + k - 1] + value[ny, nx, hs], np.inf)
    return q


def solve(maze: Maze, model: TimingModel, *, max_sweeps: int = 10_000) -> TabularSolution:
    """Value iteration to the fixed point (exact: costs are positive, so it converges in at
    most as many sweeps as the longest fastest program has commands)."""
    tables = MazeTables.of(maze)
    actions = action_table(max(maze.width, maze.height))
    times = action_times(actions, model)
    h, w = tables.goal.shape
    value = np.full((h, w, 4), np.inf)
    value[tables.goal] = 0.0
    sweeps = 0
    for sweeps in range(1, max_sweeps + 1):
        new = q_values(tables, times, value).min(axis=3)
        new[tables.goal] = 0.0
        if np.array_equal(new, value):
            break
        value = new
    x, y, heading = tables.start
    program: list[Command] = []
    q = q_values(tables, times, value)
    if np.isfinite(value[y, x, heading]):
        while not tables.goal[y, x]:
            a = int(np.argmin(q[y, x, heading]))
            program.append(actions[a])
            if a < N_TURNS:
                heading = (heading + int(TURN_QUARTERS[a])) % 4
            else:
                k = a - N_TURNS + 1
                x, y = x + int(DX[heading]) * k, y + int(DY[heading]) * k
    start_value = float(value[tables.start[1], tables.start[0], tables.start[2]])
    return TabularSolution(value, tuple(program), start_value, sweeps)
