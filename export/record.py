"""Recorded states: observations (and the sim's action masks) met by mice walking mazes,
the inputs the exported forms of a policy are checked on against the torch policy."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from planner.maze import Maze


@dataclass(frozen=True)
class RecordedStates:
    observations: np.ndarray   # (N, D) float32
    masks: np.ndarray          # (N, A) bool: the sim's action mask
    mazes: np.ndarray          # (N,) index into the maze list


def record_states(mazes: Sequence[Maze], count: int, *, seed: int = 0, batch: int = 256,
                  max_steps: int = 64) -> RecordedStates:
    """``count`` states from ``batch`` mice taking random valid actions (episodes of at most
    ``max_steps`` commands, each on a maze drawn from ``mazes``, all one size)."""
    from planner.rl.observation import observe
    from planner.rl.sim import BatchSim, MazePool, action_table
    from planner.rl.mazesets import time_tables
    from planner.timing import load_timing

    pool = MazePool.of([m.known() for m in mazes])
    w, h = pool.size
    times = time_tables(action_table(max(w, h)), load_timing("classic"))
    sim = BatchSim(pool, times, batch, max_steps=max_steps, seed=seed)
    rng = np.random.default_rng(seed)
    obs, masks, which = [], [], []
    total = 0
    while total < count:
        mask = sim.action_mask()
        obs.append(observe(sim))
        masks.append(mask)
        which.append(sim.maze.copy())
        total += sim.batch
        sim.step(np.argmax(rng.random(mask.shape) * mask, axis=1))
    return RecordedStates(np.concatenate(obs)[:count], np.concatenate(masks)[:count],
                          np.concatenate(which)[:count])


def torch_actions(policy: object, states: RecordedStates, *, chunk: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """(greedy actions, logits) of the torch policy on ``states``: the argmax of the masked
    Q as :class:`planner.rl.evaluate.NetworkAgent` takes it, and ``policy(obs, mask)``."""
    import torch
    actions, logits = [], []
    with torch.no_grad():
        for i in range(0, len(states.observations), chunk):
            obs = torch.as_tensor(states.observations[i:i + chunk])
            mask = torch.as_tensor(states.masks[i:i + chunk])
            static, x, y, heading = policy._state(obs)                       # type: ignore[attr-defined]
            plan = policy.plan(static)                                        # type: ignore[attr-defined]
            q = plan.q[torch.arange(obs.shape[0]), heading, y, x]
            actions.append(torch.where(mask, q, torch.full_like(q, -float("inf"))).argmax(dim=1).numpy())
            logits.append(policy.head(plan, torch.arange(obs.shape[0]), x, y, heading, mask)[0].numpy())  # type: ignore[attr-defined]
    return np.concatenate(actions), np.concatenate(logits)


def contest_mazes(folder: object, size: tuple[int, int] = (16, 16)) -> list[tuple[str, Maze]]:
    """(path, maze) of every readable maze file below ``folder`` of ``size`` with a route from
    start to goal, once per layout (the same walls appear under several names), sorted by path."""
    from export.program import maze_digest
    from planner.errors import PlannerError
    from planner.maze.formats import find_maze_files, load_maze
    from planner.route.search import bfs
    seen: set[str] = set()
    out = []
    for path in find_maze_files(str(folder)):
        try:
            maze = load_maze(path)
            if maze.size != size:
                continue
            bfs(maze.known())
        except (PlannerError, ValueError, OSError):
            continue
        digest = maze_digest(maze)
        if digest not in seen:
            seen.add(digest)
            out.append((str(path), maze))
    return out
