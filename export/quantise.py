"""The policy network with int8 weights, evaluated in integers only (the C routine's twin).

The network of :mod:`planner.rl.policy` is a value-iteration network: its decision depends
on A learned action costs and one learned heuristic weight (the temperature scales the
logits but never changes the argmax; the value head does not act). Those A + 1 weights are
stored as int8 with one scale per channel:

* channel 0, ``turn``: the pivot costs L, R, U;
* channel 1, ``straight``: the costs of F1 .. Fk;
* channel 2, ``heuristic``: the weight of the BFS distance in the starting value.

For each channel ``scale = max(weights) / 127`` and ``q = round(weight / scale)``; the
weights are positive (softplus), so q is in 0..127. The value iteration runs in int32
"units" ``u = min(scale) / 16``: each channel has an integer multiplier
``M = round(scale / u * 2**16)`` and a weight becomes ``(q * M + 2**15) >> 16`` units (an
int64 product, once per plan). Everything after that is int32 additions, comparisons and
table look-ups:

* a maze is one byte per cell, bits N=1 E=2 S=4 W=8 where that side is open and 16 on a
  goal cell, plus the BFS distance of each cell to the nearest goal (``W*H`` where none);
* ``V0 = 0`` on goal cells, else ``-H * bfs`` (H the heuristic in units);
* ``iterations - 1`` backups (fewer when one changes nothing: the rest would repeat it)
  ``V(h, c) = max_a Q(h, c, a)`` (0 on goal cells) with
  ``Q = V(next) - cost_a`` for an allowed action and :data:`NEG` for a forbidden one (the
  sim's mask rule: a pivot needs the side it turns to open, ``Fk`` k open cells with no goal
  before the last);
* the action in (cell, heading) is the first index of the largest Q among allowed actions.

:class:`Int8Policy` computes exactly this in numpy (int64, with a check that int32 never
overflows); the generated C (:mod:`export.c`) computes it in int32, and a test compares the
two on recorded states.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from export.errors import ExportError

SHIFT = 16
NEG = -(1 << 28)
UNIT_DIVISOR = 16
CHANNELS = ("turn", "straight", "heuristic")
N_TURNS = 3
TURN_QUARTERS = (3, 1, 2)      # L, R, U as clockwise quarter turns (planner.rl.sim)
DX = (0, 1, 0, -1)
DY = (1, 0, -1, 0)
INT32_MAX = (1 << 31) - 1


class QuantisationError(ExportError, ValueError):
    """Weights that the int8 form cannot hold (non-positive, or int32 would overflow)."""


@dataclass(frozen=True)
class Int8Policy:
    """A value-iteration policy's int8 weights and the integer plan that uses them."""

    width: int
    height: int
    actions: tuple[str, ...]
    iterations: int
    weights: np.ndarray       # (A + 1,) int8: costs of the actions, then the heuristic
    channel: np.ndarray       # (A + 1,) uint8: the channel of each weight
    scales: tuple[float, ...]  # float scale of each channel (weight = q * scale)
    multipliers: np.ndarray   # (3,) int64: units = (q * M + 2**15) >> 16

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @property
    def unit(self) -> float:
        """Seconds (the cost's unit) per accumulator unit."""
        return min(self.scales) / UNIT_DIVISOR

    def units(self) -> np.ndarray:
        """(A + 1,) int64 each weight in accumulator units (what the C routine computes)."""
        q = self.weights.astype(np.int64)
        m = self.multipliers[self.channel.astype(np.int64)]
        return (q * m + (1 << (SHIFT - 1))) >> SHIFT

    def dequantised(self) -> np.ndarray:
        """(A + 1,) float: the weights the int8 numbers stand for."""
        return self.weights.astype(np.float64) * np.asarray(self.scales)[self.channel.astype(np.int64)]

    # ------------------------------------------------------------------ the integer plan

    def _geometry(self) -> tuple[np.ndarray, np.ndarray]:
        w, h, n, kmax = self.width, self.height, self.width * self.height, self.n_actions - N_TURNS
        ahead = np.full((4, n, kmax + 1), n, np.int64)
        for d in range(4):
            for y in range(h):
                for x in range(w):
                    for j in range(kmax + 1):
                        cx, cy = x + DX[d] * j, y + DY[d] * j
                        if 0 <= cx < w and 0 <= cy < h:
                            ahead[d, y * w + x, j] = cy * w + cx
        turn_to = (np.arange(4)[:, None] + np.asarray(TURN_QUARTERS)[None, :]) % 4
        return ahead, turn_to

    def allowed(self, cells: np.ndarray) -> np.ndarray:
        """(M, 4, n, A) bool: the actions the walls allow, for mazes ``cells`` (M, n) uint8."""
        m, n = cells.shape
        kmax = self.n_actions - N_TURNS
        ahead, turn_to = self._geometry()
        open_ = ((cells[:, None, :] >> np.arange(4)[None, :, None]) & 1).astype(bool)   # (M, 4, n)
        goal = (cells & 16) > 0
        open_p = np.concatenate([open_, np.zeros((m, 4, 1), bool)], axis=2)
        goal_p = np.concatenate([goal, np.zeros((m, 1), bool)], axis=1)
        d = np.arange(4)[:, None, None]
        open_ahead = open_p[:, d, ahead[:, :, :kmax]]                                   # (M, 4, n, kmax)
        goal_ahead = goal_p[:, ahead[:, :, 1:]]
        ok = open_ahead & np.concatenate([np.ones((m, 4, n, 1), bool), ~goal_ahead[..., :-1]], axis=3)
        can_go = np.cumprod(ok, axis=3).astype(bool)
        turn_ok = open_[:, turn_to, :].transpose(0, 1, 3, 2)                            # (M, 4, n, 3)
        return np.concatenate([turn_ok, can_go], axis=3)

    def q_values(self, cells: np.ndarray, bfs: np.ndarray) -> np.ndarray:
        """(M, 4, n, A) int64 Q of every state (NEG where forbidden), from the value after
        ``iterations - 1`` integer backups."""
        m, n = cells.shape
        kmax = self.n_actions - N_TURNS
        ahead, turn_to = self._geometry()
        allowed = self.allowed(cells)
        goal = ((cells & 16) > 0)[:, None, :]
        units = self.units()
        cost, heuristic = units[:-1], int(units[-1])
        bound = heuristic * n + (self.iterations + 1) * int(cost.max()) - NEG
        if bound > INT32_MAX:
            raise QuantisationError(f"the int8 weights overflow int32 in the plan (bound {bound})")
        v = np.where(goal, 0, -heuristic * bfs.astype(np.int64)[:, None, :]).astype(np.int64)
        v = np.broadcast_to(v, (m, 4, n)).copy()
        d = np.arange(4)[:, None, None]
        fwd = ahead[:, :, 1:]

        def q_of(v: np.ndarray) -> np.ndarray:
            v_p = np.concatenate([v, np.full((m, 4, 1), NEG, np.int64)], axis=2)
            q_fwd = v_p[:, d, fwd] - cost[N_TURNS:]
            q_turn = v[:, turn_to, :].transpose(0, 1, 3, 2) - cost[:N_TURNS]
            return np.where(allowed, np.concatenate([q_turn, q_fwd], axis=3), NEG)

        for _ in range(max(self.iterations - 1, 0)):
            new = np.where(goal, 0, q_of(v).max(axis=3))
            if np.array_equal(new, v):
                break          # every later backup would repeat this one
            v = new
        return q_of(v)

    def entries(self, cells: np.ndarray, bfs: np.ndarray) -> np.ndarray:
        """(M, 4, H, W) uint8 lookup-table entries (see :mod:`export.table`)."""
        from export.table import GOAL, NONE
        m, n = cells.shape
        q = self.q_values(cells, bfs)
        allowed = self.allowed(cells)
        best = np.where(allowed, q, np.iinfo(np.int64).min).argmax(axis=3).astype(np.uint8)
        best[~allowed.any(axis=3)] = NONE
        goal = np.broadcast_to(((cells & 16) > 0)[:, None, :], best.shape)
        best[goal] = GOAL
        return best.reshape(m, 4, self.height, self.width)

    def act(self, observations: np.ndarray) -> np.ndarray:
        """(B,) int64 actions for float observations (B, D): one integer plan per distinct
        maze among the rows (the plan depends on the maze only)."""
        cells, bfs, x, y, heading = integer_inputs(observations, self.width, self.height, self.n_actions)
        keys, inverse = np.unique(np.concatenate([cells, bfs.astype(np.uint16).view(np.uint8)], axis=1),
                                  axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        n = self.width * self.height
        table = self.entries(keys[:, :n], keys[:, n:].copy().view(np.uint16).astype(np.int64))
        return table[inverse, heading, y, x].astype(np.int64)


def integer_inputs(observations: np.ndarray, width: int, height: int, n_actions: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(cells (B, n) uint8, bfs (B, n) int64, x, y, heading) of float observations: what
    the integer routine takes (the observation's fields are whole numbers in disguise)."""
    from planner.rl.observation import field_slices
    s = field_slices(width, height, n_actions)
    n = width * height
    obs = np.asarray(observations, np.float32)
    walls = obs[:, s["walls"]].reshape(-1, 4, n) > 0.5
    cells = np.zeros((obs.shape[0], n), np.uint8)
    for d in range(4):
        cells |= (walls[:, d, :].astype(np.uint8) << d)
    cells |= (obs[:, s["goal"]] > 0.5).astype(np.uint8) << 4
    bfs = np.rint(obs[:, s["bfs"]].astype(np.float64) * n).astype(np.int64)
    cell = obs[:, s["cell"]].argmax(axis=1)
    heading = obs[:, s["heading"]].argmax(axis=1)
    return cells, bfs, cell % width, cell // width, heading


def maze_inputs(maze: Any) -> tuple[np.ndarray, np.ndarray]:
    """(cells (1, n) uint8, bfs (1, n) int64) of a known maze."""
    from planner.rl.sim import UNREACHABLE, MazeTables
    tables = MazeTables.of(maze)
    n = maze.width * maze.height
    cells = np.zeros(n, np.uint8)
    for d in range(4):
        cells |= tables.open[:, :, d].reshape(-1).astype(np.uint8) << d
    cells |= tables.goal.reshape(-1).astype(np.uint8) << 4
    bfs = np.where(tables.bfs >= UNREACHABLE, n, tables.bfs).reshape(-1).astype(np.int64)
    return cells[None, :], bfs[None, :]


def quantise(policy: Any, actions: tuple[str, ...]) -> Int8Policy:
    """The int8 form of a :class:`planner.rl.policy.MazePolicy`."""
    import torch
    with torch.no_grad():
        costs = policy.costs().double().numpy()
        heuristic = float(torch.nn.functional.softplus(policy.raw_heuristic).double())
    weights = np.concatenate([costs, [heuristic]])
    if not np.all(np.isfinite(weights)) or np.any(weights <= 0):
        raise QuantisationError("the policy's costs and heuristic must be positive")
    channel = np.array([0] * N_TURNS + [1] * (len(costs) - N_TURNS) + [2], np.uint8)
    scales = tuple(float(weights[channel == g].max()) / 127.0 for g in range(3))
    q = np.clip(np.rint(weights / np.asarray(scales)[channel]), 0, 127).astype(np.int8)
    unit = min(scales) / UNIT_DIVISOR
    multipliers = np.array([int(round(s / unit * (1 << SHIFT))) for s in scales], np.int64)
    if multipliers.max() > INT32_MAX:
        raise QuantisationError("the channel scales are too far apart for an int32 multiplier")
    return Int8Policy(policy.width, policy.height, tuple(actions), int(policy.iterations), q, channel,
                      scales, multipliers)


def agreement(int8: Int8Policy, policy: Any, mazes: Any) -> dict[str, Any]:
    """The int8 policy's action against the float policy's over every (cell, heading) of
    ``mazes`` that is not a goal and has an allowed action: ``states``, ``agree``, ``rate``."""
    from export.table import GOAL, NONE, network_entries
    states = agree = 0
    for maze in mazes:
        known = maze.known()
        cells, bfs = maze_inputs(known)
        ours = int8.entries(cells, bfs)[0]
        theirs = network_entries(policy, known)
        live = theirs < GOAL
        states += int(live.sum())
        agree += int((ours[live] == theirs[live]).sum())
        assert not ((ours == NONE) != (theirs == NONE)).any()
    return {"states": states, "agree": agree, "rate": agree / states if states else None}
