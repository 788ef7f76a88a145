"""The observation: one flat float32 vector per env, its layout documented as data.

For a W x H maze and A actions the vector is, in order (``layout(w, h, a)`` gives the
offsets; every policy checkpoint stores it):

=============  ==========  ==========================================================
name           length      meaning
=============  ==========  ==========================================================
cell           H*W         one-hot of the mouse's cell, index y*W + x
heading        4           one-hot N, E, S, W
feasible       4           1 where the side is open: ahead, right, behind, left
lookahead      4           free cells ahead in those four directions / (longest side - 1)
walls          4*H*W       1 where open; channel-major [heading N,E,S,W][y][x]
bfs            H*W         cells to the nearest goal / (H*W); 1 where unreachable
goal           H*W         1 on goal cells
speed          1           current speed, m/s (0 under the pivot profile)
previous       A+1         one-hot previous action; index A = none yet
=============  ==========  ==========================================================

The first five entries are the seed's state (cell, heading, local feasibility, forward
lookahead, flattened wall map); ``bfs`` is the seed's shaping field; ``speed`` and
``previous`` its motion context. Nothing in it is the planner's answer: no time-to-go
of any state appears.
"""

from __future__ import annotations

import numpy as np

from planner.rl.sim import UNREACHABLE, BatchSim, MazePool


def layout(width: int, height: int, n_actions: int) -> list[tuple[str, int, int]]:
    """[(name, offset, length)] of the observation fields."""
    n = width * height
    fields = [("cell", n), ("heading", 4), ("feasible", 4), ("lookahead", 4), ("walls", 4 * n),
              ("bfs", n), ("goal", n), ("speed", 1), ("previous", n_actions + 1)]
    out, offset = [], 0
    for name, length in fields:
        out.append((name, offset, length))
        offset += length
    return out


def size(width: int, height: int, n_actions: int) -> int:
    name, offset, length = layout(width, height, n_actions)[-1]
    return offset + length


def field_slices(width: int, height: int, n_actions: int) -> dict[str, slice]:
    return {name: slice(o, o + n) for name, o, n in layout(width, height, n_actions)}


def maze_features(pool: MazePool) -> np.ndarray:
    """(M, 6*H*W) float32: the static part (walls, bfs, goal) of each pool maze."""
    m = len(pool)
    w, h = pool.size
    walls = pool.open.transpose(0, 3, 1, 2).reshape(m, -1)
    bfs = np.where(pool.bfs >= UNREACHABLE, 1.0, pool.bfs / (w * h)).reshape(m, -1)
    return np.concatenate([walls, bfs, pool.goal.reshape(m, -1)], axis=1).astype(np.float32)


def observe(sim: BatchSim, static: np.ndarray | None = None) -> np.ndarray:
    """(B, size) float32 observations of every env of ``sim``."""
    return observe_states(sim.pool, sim.maze, sim.x, sim.y, sim.h, sim.prev, sim.n_actions, static)


def observe_states(pool: MazePool, maze: np.ndarray, x: np.ndarray, y: np.ndarray, h: np.ndarray,
                   prev: np.ndarray, n_actions: int, static: np.ndarray | None = None) -> np.ndarray:
    """(N, size) float32 observations of N states (pool maze index, x, y, heading, previous
    action or -1), e.g. the final states of truncated episodes that PPO bootstraps from."""
    w, h_ = pool.size
    a = n_actions
    if static is None:
        static = maze_features(pool)
    b = len(maze)
    idx = np.arange(b)
    s = field_slices(w, h_, a)
    obs = np.zeros((b, size(w, h_, a)), np.float32)
    obs[idx, s["cell"].start + y * w + x] = 1.0
    obs[idx, s["heading"].start + h] = 1.0
    run = pool.run[maze, y, x]
    rel = (h[:, None] + np.arange(4)[None, :]) % 4
    rel_run = run[idx[:, None], rel]
    obs[:, s["feasible"]] = rel_run > 0
    obs[:, s["lookahead"]] = rel_run / max(max(w, h_) - 1, 1)
    obs[:, s["walls"].start:s["goal"].stop] = static[maze]
    obs[idx, s["previous"].start + np.where(prev < 0, a, prev)] = 1.0
    return obs
