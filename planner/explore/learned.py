"""The learned search policy: masked PPO on a partially observed exploration sim (torch).

**The sim** (:class:`SearchSim`) is the RL sim's core (:mod:`planner.rl.sim`: its action
table ``L R U F1..F(n-1)``, each command timed from rest to rest by the TimingModel, the
pivot profile) with the truth hidden: B mice, each with its own flat known map
(:mod:`planner.explore.sensing` layout) that starts with the boundary and the start cell
and grows by sensing (front, left, right on entering a cell). An episode is the search
phase: start to any goal cell; reward ``-dt`` per command and ``+goal`` on arrival;
truncated (not terminated) after ``max_steps`` commands.

**Masking** is by the *known* walls only: a turn is masked when the side it turns to is
known closed, ``Fk`` when a known-closed wall (or a goal cell before the end) lies in the
next k cells; unknown walls count as open (the optimistic map). A straight that meets a
wall it assumed open *stops short*: the mouse senses the front wall of every cell it
enters, so it stops in the cell whose front wall it has just seen closed, and the command
is timed as the straight it actually ran. With the classic sensors every wall a straight
crosses has been sensed before the mouse reaches it, so a crash cannot happen; with a
sensor set lacking ``front`` a straight can drive into an unsensed wall: that is a
*crash*, and it ends the episode as a failure (a real crash ends the run).

**The policy** (:class:`SearchPolicy`) is the RL value-iteration network
(:class:`planner.rl.policy.MazePolicy`) reading only what the mouse has sensed: the
optimistic map (unknown walls open), a known/unknown channel per wall side, the BFS cell
distance on the optimistic map, and the target cells. One more learned positive number
prices each *unknown* wall a straight crosses (``unknown_cost``): how much the policy
prefers corridors it has seen to ones it hopes are open. Nothing of the timing model is
given; the costs are learned from the rewards.

**In the explorer** (:class:`LearnedSearch`, ``micromouse explore --strategy rl``) the
policy is a :class:`~planner.explore.strategies.Strategy`: at every cell it plans on the
current known map towards the phase's targets (goal, proof cells, start: the target
channel is an input, so the same policy serves all three phases) and the greedy action
names the next step (a turn: the cell that side; a straight: the cell ahead).
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from planner.errors import PlannerError
from planner.maze import Cell, Heading, Maze, WallState
from planner.explore.sensing import (Sensors, flat_walls, initial_knowledge, open_sides_batch,
                                     sensed_indices, wall_index)
from planner.explore.strategies import Decision, Pose

POLICY_DIR = Path(__file__).with_name("policies")
ARCHITECTURE = "search-value-iteration-network"
UNREACHABLE = 10_000


# --------------------------------------------------------------------------- features

def feature_layout(width: int, height: int) -> list[tuple[str, int, int]]:
    """[(name, offset, length)] of the policy's input: ``walls`` (4*H*W, 1 where the side is
    not known closed and leads to a cell; [heading][y][x]), ``known`` (4*H*W, 1 where the
    side's wall has been sensed or is the boundary), ``bfs`` (H*W, cells to the nearest
    target on the optimistic map / (H*W), 1 where unreachable), ``target`` (H*W)."""
    n = width * height
    return [("walls", 0, 4 * n), ("known", 4 * n, 4 * n), ("bfs", 8 * n, n), ("target", 9 * n, n)]


def batch_bfs(sides: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(B, H, W) cell distances to the nearest target through open sides ``(B, H, W, 4)``;
    :data:`UNREACHABLE` where none can be reached."""
    b, h, w = target.shape
    dist = np.where(target, 0, UNREACHABLE).astype(np.int64)
    for _ in range(h * w):
        # A cell one step from a neighbour through its open side d gets that neighbour + 1.
        best = dist.copy()
        padded = np.pad(dist, ((0, 0), (1, 1), (1, 1)), constant_values=UNREACHABLE)
        neighbours = (padded[:, 2:, 1:-1], padded[:, 1:-1, 2:], padded[:, :-2, 1:-1], padded[:, 1:-1, :-2])
        for d, nb in enumerate(neighbours):
            best = np.where(sides[..., d], np.minimum(best, nb + 1), best)
        if np.array_equal(best, dist):
            break
        dist = best
    return dist


def search_features(known: np.ndarray, target: np.ndarray, width: int, height: int) -> np.ndarray:
    """(B, 10*H*W) float32 policy inputs from (B, walls) flat known maps and (B, H, W)
    target masks (:func:`feature_layout`)."""
    b = known.shape[0]
    sides = open_sides_batch(known, width, height, unknown_open=True)            # (B, H, W, 4)
    sensed = np.where(known != WallState.UNKNOWN, WallState.OPEN, WallState.WALL)
    known_sides = open_sides_batch(sensed, width, height)
    n = width * height
    bfs = batch_bfs(sides, target)
    out = np.empty((b, 10 * n), np.float32)
    out[:, :4 * n] = sides.transpose(0, 3, 1, 2).reshape(b, -1)
    out[:, 4 * n:8 * n] = known_sides.transpose(0, 3, 1, 2).reshape(b, -1)
    out[:, 8 * n:9 * n] = np.where(bfs >= UNREACHABLE, 1.0, bfs / n).reshape(b, -1)
    out[:, 9 * n:] = target.reshape(b, -1)
    return out


# --------------------------------------------------------------------------- the sim

@dataclass
class SearchStep:
    """One batched step: rewards and ends; ``final_*`` for the episodes that just ended
    (those envs are already reset)."""

    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    crashed: np.ndarray
    stopped_short: np.ndarray
    final_time: np.ndarray
    final_cells: np.ndarray
    final_state: np.ndarray  # (B, 4) env's maze, x, y, heading before the reset


class SearchSim:
    """B mice searching hidden mazes of one size (see the module docstring)."""

    def __init__(self, mazes: Sequence[Maze], time_table: np.ndarray, batch: int, *,
                 max_steps: int = 512, goal_reward: float = 1.0, sensors: Sensors = Sensors(),
                 seed: int = 0) -> None:
        from planner.rl.sim import N_TURNS

        sizes = {m.size for m in mazes}
        if len(sizes) != 1:
            raise ValueError(f"a search sim holds mazes of one size, not {sorted(sizes)}")
        self.mazes = tuple(m.known() for m in mazes)
        self.width, self.height = self.mazes[0].width, self.mazes[0].height
        self.truth = np.stack([flat_walls(m) for m in self.mazes])
        self.initial = np.stack([flat_walls(initial_knowledge(m)) for m in self.mazes])
        self.goal = np.zeros((len(self.mazes), self.height, self.width), bool)
        for i, m in enumerate(self.mazes):
            for x, y in m.goals:
                self.goal[i, y, x] = True
        self.start = np.array([(m.start[0], m.start[1], int(m.start_heading)) for m in self.mazes])
        self.time_table = np.asarray(time_table, np.float64).reshape(-1)
        self.n_actions = self.time_table.size
        self.kmax = self.n_actions - N_TURNS
        if self.kmax < max(self.width, self.height) - 1:
            raise ValueError(f"{self.n_actions} actions cannot cross a {self.width}x{self.height} maze")
        self.batch, self.max_steps, self.goal_reward, self.sensors = batch, max_steps, goal_reward, sensors
        self.rng = np.random.default_rng(seed)
        self.maze = np.zeros(batch, np.int64)
        self.known = np.zeros((batch, self.truth.shape[1]), np.uint8)
        self.x, self.y, self.h = (np.zeros(batch, np.int64) for _ in range(3))
        self.steps = np.zeros(batch, np.int64)
        self.elapsed = np.zeros(batch)
        self.visited = np.zeros((batch, self.height, self.width), bool)
        self.next_maze: Callable[[int], np.ndarray] = lambda k: self.rng.integers(0, len(self.mazes), k)
        self.reset_envs(np.arange(batch))

    def reset_envs(self, envs: np.ndarray, mazes: np.ndarray | None = None) -> None:
        if envs.size == 0:
            return
        chosen = self.next_maze(envs.size) if mazes is None else np.asarray(mazes, np.int64)
        self.maze[envs] = chosen
        self.known[envs] = self.initial[chosen]
        self.x[envs], self.y[envs], self.h[envs] = self.start[chosen].T
        self.steps[envs] = 0
        self.elapsed[envs] = 0.0
        self.visited[envs] = False
        self.visited[envs, self.y[envs], self.x[envs]] = True

    def keep(self, envs: np.ndarray) -> None:
        """Drop every env but ``envs`` (in that order): an evaluation stops stepping the
        episodes that are over."""
        for name in ("maze", "known", "x", "y", "h", "steps", "elapsed", "visited"):
            setattr(self, name, getattr(self, name)[envs])
        self.batch = len(envs)

    def features(self) -> np.ndarray:
        return search_features(self.known, self.goal[self.maze], self.width, self.height)

    def action_mask(self) -> np.ndarray:
        """(B, A): turns to a side not known closed; straights through no known-closed wall
        and past no goal cell."""
        from planner.rl.sim import DX, DY, N_TURNS, TURN_QUARTERS

        w, hh = self.width, self.height
        b = np.arange(self.batch)
        sides = open_sides_batch(self.known, w, hh, unknown_open=True)
        mask = np.zeros((self.batch, self.n_actions), bool)
        for i, q in enumerate(TURN_QUARTERS):
            mask[:, i] = sides[b, self.y, self.x, (self.h + q) % 4]
        x, y = self.x.copy(), self.y.copy()
        going = np.ones(self.batch, bool)
        goal = self.goal[self.maze]
        for k in range(1, self.kmax + 1):
            going &= sides[b, y, x, self.h]
            x = np.where(going, x + DX[self.h], x)
            y = np.where(going, y + DY[self.h], y)
            mask[:, N_TURNS + k - 1] = going
            going &= ~goal[b, y, x]
        return mask

    def step(self, actions: np.ndarray) -> SearchStep:
        """Apply one valid action per env (:meth:`action_mask`)."""
        from planner.rl.sim import DX, DY, N_TURNS, TURN_QUARTERS

        a = np.asarray(actions, np.int64)
        w, hh = self.width, self.height
        b = np.arange(self.batch)
        turn = a < N_TURNS
        self.h = np.where(turn, (self.h + TURN_QUARTERS[np.minimum(a, N_TURNS - 1)]) % 4, self.h)
        want = np.where(turn, 0, a - N_TURNS + 1)
        moved = np.zeros(self.batch, np.int64)
        crashed = np.zeros(self.batch, bool)
        short = np.zeros(self.batch, bool)
        goal = self.goal[self.maze]
        truth = self.truth[self.maze]
        for k in range(1, self.kmax + 1):
            going = want >= k
            if not going.any():
                break
            ahead = wall_index(w, hh, self.x, self.y, self.h)
            state = truth[b, ahead]
            known_state = self.known[b, ahead]
            # A wall met that the map held unknown: the sensors missed it, a crash.
            crash = going & (state != WallState.OPEN)
            crashed |= crash
            self.known[b[crash], ahead[crash]] = state[crash]
            go = going & ~crash
            assert not (go & (known_state == WallState.WALL)).any(), "an action the mask forbids"
            self.known[b[go], ahead[go]] = WallState.OPEN
            self.x = np.where(go, self.x + DX[self.h], self.x)
            self.y = np.where(go, self.y + DY[self.h], self.y)
            moved += go
            rows = b[go]
            if rows.size:
                idx = sensed_indices(w, hh, self.x[rows], self.y[rows], self.h[rows], self.sensors)
                self.known[rows[:, None], idx] = truth[rows[:, None], idx]
                self.visited[rows, self.y[rows], self.x[rows]] = True
            # Stop short: the front wall just sensed closed, though the straight went on.
            front = self.known[b, wall_index(w, hh, self.x, self.y, self.h)]
            stop = go & (want > k) & (front == WallState.WALL)
            short |= stop
            want = np.where(stop | crash | (go & goal[b, self.y, self.x]), 0, want)
        dt = np.where(turn, self.time_table[np.minimum(a, self.n_actions - 1)],
                      self.time_table[np.maximum(N_TURNS + moved - 1, 0)])
        dt = np.where(~turn & (moved == 0), 0.0, dt)
        self.elapsed += dt
        self.steps += 1
        terminated = goal[b, self.y, self.x]
        truncated = ~terminated & ~crashed & (self.steps >= self.max_steps)
        reward = -dt + self.goal_reward * terminated
        done = terminated | truncated | crashed
        final_state = np.stack([self.maze, self.x, self.y, self.h], axis=1)
        result = SearchStep(reward, terminated, truncated, crashed, short, self.elapsed.copy(),
                            self.visited.reshape(self.batch, -1).sum(axis=1), final_state)
        self.reset_envs(np.nonzero(done)[0])
        return result


# --------------------------------------------------------------------------- the policy

def _policy_class() -> Any:
    """:class:`SearchPolicy`, built on first use so that importing this module stays light."""
    global _SEARCH_POLICY
    if _SEARCH_POLICY is not None:
        return _SEARCH_POLICY
    import torch
    from torch import nn
    from torch.nn import functional as F

    from planner.rl.policy import _NEG, MazePolicy, Plan, _inverse_softplus, iterate_backups
    from planner.rl.sim import N_TURNS

    class SearchPolicy(MazePolicy):
        """:class:`planner.rl.policy.MazePolicy` over the sensed map, with a learned cost
        per unknown wall a straight crosses. ``plan(static)`` takes :func:`search_features`."""

        def __init__(self, width: int, height: int, n_actions: int, *, init_unknown: float = 0.05,
                     **kwargs: Any) -> None:
            super().__init__(width, height, n_actions, **kwargs)
            self.raw_unknown_cost = nn.Parameter(torch.tensor(_inverse_softplus(init_unknown)))

        def unknown_cost(self) -> torch.Tensor:
            return F.softplus(self.raw_unknown_cost)

        def plan(self, static: torch.Tensor, frozen: torch.Tensor | None = None) -> Plan:
            w, h, n, kmax = self.width, self.height, self.width * self.height, self.kmax
            b = static.shape[0]
            walls = static[:, :4 * n].reshape(b, 4, n) > 0.5
            unknown = walls & (static[:, 4 * n:8 * n].reshape(b, 4, n) < 0.5)
            bfs = static[:, 8 * n:9 * n] * n
            goal = static[:, 9 * n:10 * n] > 0.5
            pad_false = torch.zeros(b, 4, 1, dtype=torch.bool)
            walls_p = torch.cat([walls, pad_false], dim=2)
            unknown_p = torch.cat([unknown, pad_false], dim=2)
            goal_p = torch.cat([goal, torch.zeros(b, 1, dtype=torch.bool)], dim=1)
            idx = self.ahead[:, :, :kmax].reshape(1, 4, n * kmax).expand(b, 4, n * kmax)
            open_ahead = torch.gather(walls_p, 2, idx).reshape(b, 4, n, kmax)
            unknown_ahead = torch.cumsum(torch.gather(unknown_p, 2, idx).reshape(b, 4, n, kmax).float(), 3)
            target = self.ahead[:, :, 1:]
            goal_ahead = goal_p[:, target.reshape(-1)].reshape(b, 4, n, kmax)
            not_goal_before = torch.cat([torch.ones(b, 4, n, 1, dtype=torch.bool), ~goal_ahead[..., :-1]], dim=3)
            can_go = torch.cumprod((open_ahead & not_goal_before).to(torch.uint8), dim=3).bool()
            turn_to = (torch.arange(4)[:, None] + self.turn_quarters[None, :]) % 4
            turn_ok = walls[:, turn_to.reshape(-1), :].reshape(b, 4, N_TURNS, n).permute(0, 1, 3, 2)
            costs = self.costs()
            fwd_cost = costs[N_TURNS:] + self.unknown_cost() * unknown_ahead     # (B, 4, n, kmax)
            heuristic = F.softplus(self.raw_heuristic)
            v = (-heuristic * bfs)[:, None, :].expand(b, 4, n)
            goal4 = goal[:, None, :].expand(b, 4, n)
            v = torch.where(goal4, torch.zeros_like(v), v)
            fwd_index = target.reshape(1, 4, n * kmax).expand(b, 4, n * kmax)

            def backup(v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
                v_p = torch.cat([v, torch.full((b, 4, 1), _NEG)], dim=2)
                q_fwd = torch.gather(v_p, 2, fwd_index).reshape(b, 4, n, kmax) - fwd_cost
                q_fwd = torch.where(can_go, q_fwd, torch.full_like(q_fwd, _NEG))
                q_turn = v[:, turn_to.reshape(-1), :].reshape(b, 4, N_TURNS, n).permute(0, 1, 3, 2) - costs[:N_TURNS]
                q_turn = torch.where(turn_ok, q_turn, torch.full_like(q_turn, _NEG))
                q = torch.cat([q_turn, q_fwd], dim=3)
                return q, torch.where(goal4, torch.zeros_like(v), q.max(dim=3).values)

            q, v, frozen = iterate_backups(backup, v, frozen, self.iterations, self.grad_iterations)
            return Plan(q.reshape(b, 4, h, w, self.n_actions), v.reshape(b, 4, h, w), frozen)

    _SEARCH_POLICY = SearchPolicy
    return SearchPolicy


_SEARCH_POLICY: Any = None


RUN_ITERATIONS = 48
"""Backups a trained policy runs with (its ``run_iterations``; training runs fewer, with the
BFS heuristic beyond them): with the 16 it trains with, a greedy search loops on a few
mazes where the horizon cuts a detour short (3 timeouts of 24 held-apart mazes; none at 40)."""


def build_search_policy(meta: Any, iterations: int | None = None) -> Any:
    arch = meta.architecture
    if arch.get("kind") != ARCHITECTURE:
        raise ValueError(f"not a search policy (architecture {arch.get('kind')!r})")
    return _policy_class()(meta.width, meta.height, len(meta.actions),
                           iterations=iterations or int(arch.get("run_iterations", arch.get("iterations", 16))),
                           grad_iterations=int(arch.get("grad_iterations", 4)))


class SearchPolicyError(PlannerError, ValueError):
    """A search policy that cannot be loaded (missing, not one, damaged), or that cannot run
    the maze at hand; ``path`` names its file when there is one."""

    def __init__(self, message: str, *, path: str | None = None) -> None:
        super().__init__(message)
        self.path = path


def search_policy_path(name_or_path: str | Path) -> Path:
    """A shipped search policy by name (``search``), or the given path: the weights file as
    named when it exists, the ``.pt`` beside a ``.json``, else the name with ``.pt``."""
    text = str(name_or_path)
    shipped = POLICY_DIR / f"{text}.pt"
    if "/" not in text and shipped.is_file():
        return shipped
    path = Path(text)
    if path.is_file() and path.suffix != ".json":
        return path
    return path.with_suffix(".pt")


def _shipped_names() -> str:
    return ", ".join(sorted(path.stem for path in POLICY_DIR.glob("*.pt"))) or "none"


@dataclass(frozen=True)
class PolicyFile:
    """A search policy on disk, its JSON read and checked without torch: the weights file,
    the description beside it, and the maze size it was trained on."""

    path: Path
    data: dict[str, Any]
    width: int
    height: int


def search_policy_file(name_or_path: str | Path = "search") -> PolicyFile:
    """The search policy ``name_or_path`` names (see :func:`search_policy_path`), its JSON
    checked without torch, so a policy that cannot run a maze is refused before any heavy
    work. Every way it can be wrong is a :class:`SearchPolicyError` naming the file."""
    path = search_policy_path(name_or_path)
    if not path.is_file():
        raise SearchPolicyError(f"{name_or_path}: no shipped search policy of that name "
                                f"(shipped: {_shipped_names()}) and no file {path}", path=str(path))
    meta_path = path.with_suffix(".json")
    try:
        data = json.loads(meta_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SearchPolicyError(f"{path}: no {meta_path.name} beside it (a search policy is a state "
                                f"dict with its JSON description, as training writes them)",
                                path=str(path)) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise SearchPolicyError(f"{meta_path}: not a policy description ({error})", path=str(meta_path)) from None
    kind = data.get("architecture", {}).get("kind") if isinstance(data, dict) and isinstance(
        data.get("architecture"), dict) else None
    if kind != ARCHITECTURE:
        raise SearchPolicyError(f"{meta_path}: not a search policy description (architecture "
                                f"{kind!r}; a search policy's is {ARCHITECTURE!r})", path=str(meta_path))
    try:
        width, height = int(data["width"]), int(data["height"])
    except (KeyError, TypeError, ValueError):
        raise SearchPolicyError(f"{meta_path}: no maze size (width, height)", path=str(meta_path)) from None
    return PolicyFile(path, data, width, height)


def check_policy_size(trained: Any, width: int, height: int) -> None:
    """Refuse a ``width x height`` maze larger than the policy (anything with ``width`` and
    ``height``: a :class:`PolicyFile`, a loaded policy) was trained on: its straights beyond
    those lengths were never priced. Smaller ones run (:meth:`LearnedSearch.for_size`)."""
    if max(width, height) > max(trained.width, trained.height):
        raise SearchPolicyError(f"the search policy was trained on {trained.width}x{trained.height} mazes; "
                                f"it cannot run a {width}x{height} one (straights it never priced): "
                                f"use --strategy floodfill or fastest")


def load_search_policy(name_or_path: str | Path = "search", iterations: int | None = None) -> tuple[Any, Any]:
    """(policy, meta) from a state dict loaded with ``weights_only=True`` and its JSON."""
    import torch
    from planner.rl.policy import PolicyMeta

    found = search_policy_file(name_or_path)
    path = found.path
    try:
        meta = PolicyMeta.from_json(found.data)
    except (KeyError, TypeError, ValueError) as error:
        raise SearchPolicyError(f"{path.with_suffix('.json')}: not a policy description ({error})",
                                path=str(path.with_suffix(".json"))) from None
    torch.set_num_threads(1)
    policy = build_search_policy(meta, iterations)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # torch raises many kinds for a damaged or foreign file
        raise SearchPolicyError(f"{path}: not a state dict of tensors (torch.load with "
                                f"weights_only cannot read it)", path=str(path)) from None
    try:
        policy.load_state_dict(state)
    except Exception as error:  # missing or extra keys, tensors of another shape
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise SearchPolicyError(f"{path}: not the weights its {path.with_suffix('.json').name} "
                                f"describes ({first})", path=str(path)) from None
    policy.eval()
    return policy, meta


# --------------------------------------------------------------------------- as a strategy

class LearnedSearch:
    """The search policy as an explorer :class:`~planner.explore.strategies.Strategy`:
    greedy over the valid actions at the pose, on the current known map, towards the
    phase's targets; the first cell of the chosen command is the next step."""

    name = "rl"

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self._sized: dict[tuple[int, int], Any] = {(policy.width, policy.height): policy}

    def for_size(self, width: int, height: int) -> Any:
        """The policy for a ``width x height`` maze: the trained one, or for a maze no longer
        than it was trained on, the same learned numbers on the smaller grid (the straights'
        costs cut to the longest straight there)."""
        if (width, height) not in self._sized:
            import torch

            trained = self.policy
            self.check_size(width, height)
            from planner.rl.sim import N_TURNS

            kmax = max(width, height, 2) - 1
            sized = _policy_class()(width, height, N_TURNS + kmax, iterations=trained.iterations,
                                    grad_iterations=trained.grad_iterations)
            state = dict(trained.state_dict())
            state["raw_step_cost"] = state["raw_step_cost"][:kmax].clone()
            sized.load_state_dict(state)
            sized.eval()
            with torch.no_grad():
                self._sized[(width, height)] = sized
        return self._sized[(width, height)]

    def check_size(self, width: int, height: int) -> None:
        """Refuse (:class:`SearchPolicyError`) a maze larger than the policy was trained on."""
        check_policy_size(self.policy, width, height)

    @classmethod
    def load(cls, name_or_path: str | Path = "search", iterations: int | None = None) -> "LearnedSearch":
        return cls(load_search_policy(name_or_path, iterations)[0])

    def decide(self, known: Maze, pose: Pose, targets: frozenset[Cell], memory: object) -> Decision:
        import torch
        from planner.rl.sim import N_TURNS, TURN_QUARTERS

        w, h = known.width, known.height
        policy = self.for_size(w, h)
        target = np.zeros((1, h, w), bool)
        for x, y in targets:
            target[0, y, x] = True
        walls = flat_walls(known)[None, :]
        static = search_features(walls, target, w, h)
        sides = open_sides_batch(walls, w, h, unknown_open=True)[0]
        (x, y), heading = pose.cell, int(pose.heading)
        mask = np.zeros(policy.n_actions, bool)
        for i, q in enumerate(TURN_QUARTERS):
            mask[i] = sides[y, x, (heading + q) % 4]
        mask[N_TURNS:] = sides[y, x, heading]  # the first cell is all a decision commits to
        if not mask.any():
            return Decision(None)
        with torch.no_grad():
            plan = policy.plan(torch.as_tensor(static))
            logits, _ = policy.head(plan, torch.tensor([0]), torch.tensor([x]), torch.tensor([y]),
                                         torch.tensor([heading]), torch.as_tensor(mask)[None, :])
        action = int(logits[0].argmax())
        turn = 0 if action >= N_TURNS else int(TURN_QUARTERS[action])
        return Decision(Heading((heading + turn) % 4))


# --------------------------------------------------------------------------- training

@dataclass
class SearchArgs:
    """Training configuration of the search policy (``bench/train_search.py`` flags)."""

    out: str = "runs/search"
    seed: int = 0
    timing: str = "classic"
    maze_set: str = ("braid@16x16*300+partial-braid:0.3@16x16*300+partial-braid:0.7@16x16*300"
                     "+perfect@16x16*100")
    eval_set: str = "braid@16x16*8+partial-braid:0.5@16x16*8+perfect@16x16*8"
    eval_seed: int = 1_000_000
    num_envs: int = 32
    num_steps: int = 16
    max_steps: int = 512
    learning_rate: float = 0.01
    gamma: float = 1.0
    gae_lambda: float = 0.95
    update_epochs: int = 2
    minibatch: int = 128
    clip_coef: float = 0.2
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    iterations: int = 16
    grad_iterations: int = 4
    goal_reward: float = 1.0
    eval_every: int = 15
    max_minutes: float = 20.0
    max_updates: int = 0
    reproduce: str = ""
    history: list[dict[str, Any]] = field(default_factory=list)


class SimFloodFill:
    """The flood-fill baseline as a sim agent: step to the neighbour with the lowest cell
    distance on the optimistic map (ahead, right, left, back on ties): ``F1`` when it is
    ahead, else the pivot to face it (the next step then goes ``F1``)."""

    def act(self, sim: SearchSim) -> np.ndarray:
        from planner.rl.sim import DX, DY, N_TURNS

        b = np.arange(sim.batch)
        sides = open_sides_batch(sim.known, sim.width, sim.height, unknown_open=True)
        dist = batch_bfs(sides, sim.goal[sim.maze])
        best = np.full(sim.batch, UNREACHABLE + 1)
        choice = np.zeros(sim.batch, np.int64)
        for turn, action in ((0, N_TURNS), (1, 1), (3, 0), (2, 2)):   # ahead, right, left, back
            heading = (sim.h + turn) % 4
            nx = np.clip(sim.x + DX[heading], 0, sim.width - 1)
            ny = np.clip(sim.y + DY[heading], 0, sim.height - 1)
            d = np.where(sides[b, sim.y, sim.x, heading], dist[b, ny, nx], UNREACHABLE + 1)
            better = d < best
            best = np.where(better, d, best)
            choice = np.where(better, action, choice)
        return choice


class PolicyAgent:
    """A search policy as a greedy sim agent."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy

    def act(self, sim: SearchSim) -> np.ndarray:
        import torch

        with torch.no_grad():
            plan = self.policy.plan(torch.as_tensor(sim.features()))
            logits, _ = self.policy.head(plan, torch.arange(sim.batch), torch.as_tensor(sim.x),
                                         torch.as_tensor(sim.y), torch.as_tensor(sim.h),
                                         torch.as_tensor(sim.action_mask()))
        return logits.argmax(dim=1).numpy()


def evaluate_search(policy: Any, mazes: Sequence[Maze], time_table: np.ndarray, *, max_steps: int = 512,
                    sensors: Sensors = Sensors(), per_maze: bool = False) -> dict[str, Any]:
    """Greedy search episodes, one per maze, batched: success, crash and timeout rates,
    median search time (sim seconds, start to goal) and cells visited. ``policy``: a
    :class:`SearchPolicy`, or any agent with ``act(sim) -> actions`` (:class:`SimFloodFill`)."""
    agent = policy if hasattr(policy, "act") else PolicyAgent(policy)
    sim = SearchSim(mazes, time_table, len(mazes), max_steps=max_steps, sensors=sensors)
    sim.reset_envs(np.arange(len(mazes)), np.arange(len(mazes)))
    outcome = np.full(len(mazes), "", object)
    times = np.full(len(mazes), math.nan)
    cells = np.zeros(len(mazes), np.int64)
    live = np.arange(len(mazes))          # the maze of each env still searching
    while live.size:
        step = sim.step(agent.act(sim))
        ended = step.terminated | step.truncated | step.crashed
        for j in np.nonzero(ended)[0]:
            i = live[j]
            outcome[i] = "goal" if step.terminated[j] else ("crash" if step.crashed[j] else "timeout")
            times[i], cells[i] = step.final_time[j], step.final_cells[j]
        if ended.any():
            sim.keep(np.nonzero(~ended)[0])
            live = live[~ended]
    ok = outcome == "goal"
    if per_maze:
        return {"outcome": outcome.tolist(), "search_time_s": times.tolist(), "cells_visited": cells.tolist()}
    return {"success_rate": float(ok.mean()), "crash_rate": float((outcome == "crash").mean()),
            "timeout_rate": float((outcome == "timeout").mean()),
            "median_search_time_s": float(np.median(times[ok])) if ok.any() else None,
            "median_cells_visited": float(np.median(cells[ok])) if ok.any() else None}


def train_search(args: SearchArgs, *, on_progress: Callable[[dict[str, Any]], None] | None = None
                 ) -> dict[str, Any]:
    """Masked PPO (CleanRL's shape; truncation bootstrapped, not terminal) on
    :class:`SearchSim`; writes ``out/search.pt`` (best by evaluation), ``out/last.pt``,
    their JSON, ``out/log.csv``."""
    import torch
    from planner.rl.mazesets import generate_set
    from planner.rl.policy import PolicyMeta, save_policy
    from planner.rl.ppo import gae
    from planner.rl.sim import action_table, action_times
    from planner.timing import load_timing

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    started = time.monotonic()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = load_timing(args.timing)
    train_mazes = generate_set(args.maze_set, seed=args.seed)
    eval_mazes = generate_set(args.eval_set, seed=args.eval_seed)
    width, height = train_mazes[0].width, train_mazes[0].height
    actions = action_table(max(width, height))
    table = action_times(actions, model)
    sim = SearchSim(train_mazes, table, args.num_envs, max_steps=args.max_steps,
                    goal_reward=args.goal_reward, seed=args.seed)
    n = width * height
    arch = {"kind": ARCHITECTURE, "iterations": args.iterations, "grad_iterations": args.grad_iterations,
            "run_iterations": max(RUN_ITERATIONS, args.iterations)}
    settings = {k: v for k, v in asdict(args).items() if k != "history"}
    meta = PolicyMeta(width, height, tuple(c.text for c in actions), args.timing, "pivot", arch,
                      tuple(feature_layout(width, height)), args.reproduce,
                      {"args": settings, "train_mazes": len(train_mazes), "eval_mazes": len(eval_mazes),
                       "sensors": sim.sensors.text})
    policy = _policy_class()(width, height, len(actions), iterations=args.iterations,
                             grad_iterations=args.grad_iterations)
    optimizer = torch.optim.Adam(policy.parameters(), lr=args.learning_rate, eps=1e-5)
    T, B, A = args.num_steps, args.num_envs, len(actions)
    statics = np.zeros((T, B, 10 * n), np.float32)
    frozens = torch.zeros(T, B, 4, n)
    poses = np.zeros((T, B, 3), np.int64)
    masks = np.zeros((T, B, A), bool)
    acts = np.zeros((T, B), np.int64)
    logps, values, rewards, dones = (np.zeros((T, B)) for _ in range(4))
    log_file = (out / "log.csv").open("w", newline="", encoding="utf-8")
    log: Any = None
    best: tuple[float, float] | None = None
    update, global_step = 0, 0
    episodes: list[tuple[bool, float]] = []

    def values_of(static: np.ndarray, x: np.ndarray, y: np.ndarray, h: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            plan = policy.plan(torch.as_tensor(static))
            v = plan.v[torch.arange(len(x)), torch.as_tensor(h), torch.as_tensor(y), torch.as_tensor(x)]
            return (policy.value_scale * v + policy.value_bias).numpy()

    while not ((args.max_minutes and time.monotonic() - started > 60 * args.max_minutes)
               or (args.max_updates and update >= args.max_updates)):
        update += 1
        for t in range(T):
            static = sim.features()
            mask = sim.action_mask()
            statics[t], masks[t] = static, mask
            poses[t] = np.stack([sim.x, sim.y, sim.h], axis=1)
            with torch.no_grad():
                plan = policy.plan(torch.as_tensor(static))
                frozens[t] = plan.frozen
                logits, value = policy.head(plan, torch.arange(B), torch.as_tensor(sim.x), torch.as_tensor(sim.y),
                                            torch.as_tensor(sim.h), torch.as_tensor(mask))
                dist = torch.distributions.Categorical(logits=logits)
                action = dist.sample()
                logps[t], values[t] = dist.log_prob(action).numpy(), value.numpy()
            acts[t] = action.numpy()
            before_known = sim.known.copy()
            before_maze = sim.maze.copy()
            step = sim.step(acts[t])
            r = step.reward.copy()
            trunc = np.nonzero(step.truncated)[0]
            if trunc.size:
                # The value the truncated episode still had, on the map it ended with (its
                # known map before the reset is gone: the pre-step map is a close stand-in).
                fs = step.final_state[trunc]
                static_t = search_features(before_known[trunc], sim.goal[before_maze[trunc]], width, height)
                r[trunc] += args.gamma * values_of(static_t, fs[:, 1], fs[:, 2], fs[:, 3])
            rewards[t] = r
            dones[t] = step.terminated | step.truncated | step.crashed
            episodes += [(bool(step.terminated[i]), float(step.final_time[i])) for i in np.nonzero(dones[t])[0]]
            global_step += B
        next_value = values_of(sim.features(), sim.x, sim.y, sim.h)
        advantages, returns = gae(rewards, values, dones, next_value, args.gamma, args.gae_lambda)
        f_static = torch.as_tensor(statics.reshape(T * B, -1))
        f_frozen = frozens.reshape(T * B, 4, n)
        f_pose = torch.as_tensor(poses.reshape(T * B, 3))
        f_mask = torch.as_tensor(masks.reshape(T * B, A))
        f_act = torch.as_tensor(acts.reshape(-1))
        f_logp = torch.as_tensor(logps.reshape(-1), dtype=torch.float32)
        f_adv = torch.as_tensor(advantages.reshape(-1), dtype=torch.float32)
        f_ret = torch.as_tensor(returns.reshape(-1), dtype=torch.float32)
        kls = []
        for _ in range(args.update_epochs):
            order = torch.as_tensor(rng.permutation(T * B))
            for g in range(0, T * B, args.minibatch):
                rows = order[g:g + args.minibatch]
                plan = policy.plan(f_static[rows], f_frozen[rows])
                logits, value = policy.head(plan, torch.arange(rows.numel()), f_pose[rows, 0], f_pose[rows, 1],
                                            f_pose[rows, 2], f_mask[rows])
                logp_all = torch.log_softmax(logits, dim=1)
                new_logp = logp_all.gather(1, f_act[rows][:, None])[:, 0]
                log_ratio = new_logp - f_logp[rows]
                ratio = log_ratio.exp()
                adv = f_adv[rows]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_loss = 0.5 * ((value - f_ret[rows]) ** 2).mean()
                loss = pg_loss + args.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(policy.parameters(), args.max_grad_norm)
                optimizer.step()
                kls.append(float(((ratio - 1) - log_ratio).mean().detach()))
        if update % args.eval_every == 0 or update == 1:
            policy.iterations = arch["run_iterations"]      # evaluated as it will run
            summary = evaluate_search(policy, eval_mazes, table, max_steps=args.max_steps)
            policy.iterations = args.iterations
            done_eps = [e for e in episodes if e[0]]
            row = {"update": update, "step": global_step, "minutes": round((time.monotonic() - started) / 60, 2),
                   **{f"eval_{k}": v for k, v in summary.items()},
                   "train_success_rate": float(np.mean([e[0] for e in episodes])) if episodes else math.nan,
                   "train_mean_time_s": float(np.mean([e[1] for e in done_eps])) if done_eps else math.nan,
                   "policy_loss": pg_loss.item(), "value_loss": v_loss.item(), "approx_kl": float(np.mean(kls)),
                   "unknown_cost": policy.unknown_cost().item(), "temperature": policy.temperature().item(),
                   "costs": " ".join(f"{c:.3f}" for c in policy.costs().detach().tolist()[:6])}
            episodes = []
            if log is None:
                log = csv.DictWriter(log_file, fieldnames=list(row))
                log.writeheader()
            log.writerow(row)
            log_file.flush()
            args.history.append(row)
            save_policy(policy, meta, out / "last.pt")
            score = (summary["success_rate"], -(summary["median_search_time_s"] or math.inf))
            if best is None or score > best:
                best = score
                save_policy(policy, meta, out / "search.pt")
            if on_progress is not None:
                on_progress(row)
    log_file.close()
    metrics = dict(args.history[-1]) if args.history else {}
    metrics["best_checkpoint"] = str(out / "search.pt")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1, default=str) + "\n", encoding="utf-8")
    return metrics
