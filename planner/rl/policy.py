"""The policy network: a value-iteration network over the whole wall map (torch).

Why this shape: the decision is global (a route choice over the whole map), which local
features cannot see; an MLP over the seed's flat features reached the goal on 1 of 386
contest mazes. A value-iteration network (Tamar et al., 2016) computes value-iteration-like
quantities inside the network, from the observation alone, with learned parameters:

* the *transition structure* is read from the observation's wall map: from (cell, heading)
  a pivot changes the heading, ``Fk`` lands k cells ahead where the walls allow it (the
  same rule as the sim's action mask, computed from ``walls`` and ``goal`` in torch);
* each action's *cost* is a learned positive number (pivots ``softplus(raw_turn_cost)``,
  ``Fk`` the sum of k learned positive increments, so longer is never cheaper); nothing of
  the timing model is given to the network, it learns the costs from the rewards (the value
  loss regresses the network's value onto observed returns, which are minus elapsed time);
* ``V_0`` is minus a learned weight times the observation's BFS distance (an allowed
  feature), so that states the ``iterations`` Bellman backups have not yet reached still
  point towards the goal; goal cells have value 0;
* ``iterations`` hard-max Bellman backups ``V(s) = max_a [-cost_a + V(next(s, a))]``; the
  gradient flows through the last ``grad_iterations`` only (the earlier ones are a fixed
  lookahead), which keeps training memory flat;
* logits = Q(s, a) / temperature at the mouse's (cell, heading), masked actions set to
  :data:`MASKED_LOGIT`; the critic is ``value_scale * V(s) + value_bias``.

The observation holds no time-to-go: the network plans with its own learned costs, and
whether those costs match the timing model is what training decides. ``forward(obs, mask)
-> logits`` is the whole policy; :meth:`plan` / :meth:`head` split it so that a rollout can
compute a maze's plan once while the weights are fixed.

Checkpoints: a plain ``state_dict`` (``torch.save``) beside a JSON metadata file
(observation layout, action table, timing preset, profile, maze size, the command that
made it); loaded with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, NamedTuple

import torch
from torch import nn
from torch.nn import functional as F

from planner.rl import observation
# The metadata and the file lookup live in a torch-free module (a command checks a policy's
# size before importing torch); they are re-exported here under their old names.
from planner.rl.checkpoint import (FORMAT, FORMAT_VERSION, POLICY_DIR, PolicyError, PolicyMeta,  # noqa: F401
                                   policy_path, read_meta)
from planner.rl.sim import N_TURNS, TURN_QUARTERS

MASKED_LOGIT = -1e9
_NEG = -1e4          # value of "no way there" inside the network (finite: keeps gradients clean)


def _inverse_softplus(y: float) -> float:
    return math.log(math.expm1(y))


def iterate_backups(backup: Any, v: torch.Tensor, frozen: torch.Tensor | None, iterations: int,
                    grad_iterations: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``iterations`` Bellman backups of ``v``; only the last ``grad_iterations`` carry
    gradients, the first ones run without (and are reused when ``frozen`` is given).
    Returns (q of the last backup, the values, the frozen values)."""
    n_frozen = max(iterations - grad_iterations, 0)
    if frozen is None:
        with torch.no_grad():
            frozen = v.detach()
            for _ in range(n_frozen):
                _, frozen = backup(frozen)
    v = frozen if n_frozen else v
    q = torch.zeros(0)
    for _ in range(iterations - n_frozen):
        q, v = backup(v)
    if q.numel() == 0:
        q, _ = backup(v)
    return q, v, frozen


class Plan(NamedTuple):
    """Per maze: Q (B, 4, H, W, A) and V (B, 4, H, W), indexed [heading, y, x]; ``frozen``
    (B, 4, H*W) the value after the backups the gradient does not flow through."""

    q: torch.Tensor
    v: torch.Tensor
    frozen: torch.Tensor


class MazePolicy(nn.Module):
    """A value-iteration network policy for W x H mazes and ``n_actions`` actions
    (``L R U F1..F(n-3)``, :func:`planner.rl.sim.action_table`)."""

    def __init__(self, width: int, height: int, n_actions: int, *, iterations: int = 64,
                 grad_iterations: int = 4, init_cost: float = 0.5, init_step: float = 0.02,
                 init_heuristic: float = 0.3,
                 init_temperature: float = 0.1) -> None:
        super().__init__()
        self.width, self.height, self.n_actions = width, height, n_actions
        self.iterations, self.grad_iterations = iterations, grad_iterations
        self.kmax = n_actions - N_TURNS
        # Pivots: one cost each. Straights: F1's cost plus a positive increment per further
        # cell, so a longer straight never looks cheaper than a shorter one (the one prior
        # given; long straights are rare in training and would otherwise keep their guess).
        self.raw_turn_cost = nn.Parameter(torch.full((N_TURNS,), _inverse_softplus(init_cost)))
        steps = [_inverse_softplus(init_cost)] + [_inverse_softplus(init_step)] * (self.kmax - 1)
        self.raw_step_cost = nn.Parameter(torch.tensor(steps))
        self.raw_heuristic = nn.Parameter(torch.tensor(_inverse_softplus(init_heuristic)))
        self.log_temperature = nn.Parameter(torch.tensor(math.log(init_temperature)))
        self.value_scale = nn.Parameter(torch.tensor(1.0))
        self.value_bias = nn.Parameter(torch.tensor(0.0))
        self.slices = observation.field_slices(width, height, n_actions)
        # ahead[h, y*W+x, j]: flat index of the cell j steps ahead (j = 0..kmax), n = outside.
        n = width * height
        ahead = torch.full((4, n, self.kmax + 1), n, dtype=torch.long)
        dx, dy = (0, 1, 0, -1), (1, 0, -1, 0)
        for h in range(4):
            for y in range(height):
                for x in range(width):
                    for j in range(self.kmax + 1):
                        cx, cy = x + dx[h] * j, y + dy[h] * j
                        if 0 <= cx < width and 0 <= cy < height:
                            ahead[h, y * width + x, j] = cy * width + cx
        self.ahead: torch.Tensor
        self.turn_quarters: torch.Tensor
        self.register_buffer("ahead", ahead, persistent=False)
        self.register_buffer("turn_quarters", torch.as_tensor(TURN_QUARTERS), persistent=False)

    # ------------------------------------------------------------------ learned numbers

    def costs(self) -> torch.Tensor:
        """(A,) the learned cost of each action (seconds, if training matched the model)."""
        return torch.cat([F.softplus(self.raw_turn_cost), torch.cumsum(F.softplus(self.raw_step_cost), 0)])

    def temperature(self) -> torch.Tensor:
        return self.log_temperature.exp()

    # ------------------------------------------------------------------ the plan

    def plan(self, static: torch.Tensor, frozen: torch.Tensor | None = None) -> Plan:
        """Value iteration over the mazes of ``static`` (B, 6*H*W: the observation's
        ``walls``, ``bfs`` and ``goal`` fields, in that order). ``frozen``: reuse the value
        after the no-gradient backups from an earlier plan with the same weights (PPO's
        update does, as a target network would)."""
        w, h, n, kmax = self.width, self.height, self.width * self.height, self.kmax
        b = static.shape[0]
        walls = static[:, :4 * n].reshape(b, 4, n) > 0.5
        bfs = static[:, 4 * n:5 * n] * n
        goal = static[:, 5 * n:6 * n] > 0.5
        pad_false = torch.zeros(b, 4, 1, dtype=torch.bool)
        walls_p = torch.cat([walls, pad_false], dim=2)                     # (B, 4, n+1)
        goal_p = torch.cat([goal, torch.zeros(b, 1, dtype=torch.bool)], dim=1)  # (B, n+1)
        idx = self.ahead[:, :, :kmax].reshape(1, 4, n * kmax).expand(b, 4, n * kmax)
        open_ahead = torch.gather(walls_p, 2, idx).reshape(b, 4, n, kmax)   # open at c + j d
        target = self.ahead[:, :, 1:]                                       # (4, n, kmax)
        goal_ahead = goal_p[:, target.reshape(-1)].reshape(b, 4, n, kmax)   # goal at c + j d, j >= 1
        # A straight of k cells: open out of c, c+d, ..., c+(k-1)d; no goal before its end.
        not_goal_before = torch.cat([torch.ones(b, 4, n, 1, dtype=torch.bool),
                                     ~goal_ahead[..., :-1]], dim=3)
        can_go = torch.cumprod((open_ahead & not_goal_before).to(torch.uint8), dim=3).bool()
        turn_to = (torch.arange(4)[:, None] + self.turn_quarters[None, :]) % 4  # (4, 3)
        turn_ok = walls[:, turn_to.reshape(-1), :].reshape(b, 4, N_TURNS, n).permute(0, 1, 3, 2)
        costs = self.costs()
        heuristic = F.softplus(self.raw_heuristic)
        v = (-heuristic * bfs)[:, None, :].expand(b, 4, n)
        goal4 = goal[:, None, :].expand(b, 4, n)
        v = torch.where(goal4, torch.zeros_like(v), v)
        fwd_index = target.reshape(1, 4, n * kmax).expand(b, 4, n * kmax)

        def backup(v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            v_p = torch.cat([v, torch.full((b, 4, 1), _NEG)], dim=2)
            q_fwd = torch.gather(v_p, 2, fwd_index).reshape(b, 4, n, kmax) - costs[N_TURNS:]
            q_fwd = torch.where(can_go, q_fwd, torch.full_like(q_fwd, _NEG))
            q_turn = v[:, turn_to.reshape(-1), :].reshape(b, 4, N_TURNS, n).permute(0, 1, 3, 2) - costs[:N_TURNS]
            q_turn = torch.where(turn_ok, q_turn, torch.full_like(q_turn, _NEG))
            q = torch.cat([q_turn, q_fwd], dim=3)                           # (B, 4, n, A)
            new_v = torch.where(goal4, torch.zeros_like(v), q.max(dim=3).values)
            return q, new_v

        q, v, frozen = iterate_backups(backup, v, frozen, self.iterations, self.grad_iterations)
        return Plan(q.reshape(b, 4, h, w, self.n_actions), v.reshape(b, 4, h, w), frozen)

    def head(self, plan: Plan, index: torch.Tensor, x: torch.Tensor, y: torch.Tensor,
             heading: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Logits (N, A) and values (N,) of N states ``(plan row, x, y, heading)``."""
        q = plan.q[index, heading, y, x]
        logits = q / self.temperature()
        logits = torch.where(mask, logits, torch.full_like(logits, MASKED_LOGIT))
        value = self.value_scale * plan.v[index, heading, y, x] + self.value_bias
        return logits, value

    # ------------------------------------------------------------------ the policy

    def _state(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        s = self.slices
        static = obs[:, s["walls"].start:s["goal"].stop]
        cell = obs[:, s["cell"]].argmax(dim=1)
        heading = obs[:, s["heading"]].argmax(dim=1)
        return static, cell % self.width, cell // self.width, heading

    def forward(self, obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Logits (B, A) for observations (B, D) and action masks (B, A) bool."""
        static, x, y, heading = self._state(obs)
        logits, _ = self.head(self.plan(static), torch.arange(obs.shape[0]), x, y, heading, mask)
        return logits

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        static, x, y, heading = self._state(obs)
        mask = torch.ones(obs.shape[0], self.n_actions, dtype=torch.bool)
        _, value = self.head(self.plan(static), torch.arange(obs.shape[0]), x, y, heading, mask)
        return value


# --------------------------------------------------------------------------- checkpoints

SEED_FIELDS = ("cell", "heading", "feasible", "lookahead", "walls")


class MlpPolicy(nn.Module):
    """A plain MLP actor-critic over chosen observation fields (by default the seed's state
    ``cell, heading, feasible, lookahead, walls``): the seed's design, kept as the measured
    baseline that the value-iteration network is compared with. ``hidden`` units per layer,
    ``layers`` tanh layers, separate actor and critic trunks (CleanRL's layout)."""

    def __init__(self, width: int, height: int, n_actions: int, *, fields: tuple[str, ...] = SEED_FIELDS,
                 hidden: int = 256, layers: int = 2) -> None:
        super().__init__()
        self.width, self.height, self.n_actions = width, height, n_actions
        self.fields = tuple(fields)
        slices = observation.field_slices(width, height, n_actions)
        unknown = [f for f in self.fields if f not in slices]
        if unknown:
            raise ValueError(f"unknown observation field {unknown[0]!r}")
        index = torch.cat([torch.arange(slices[f].start, slices[f].stop) for f in self.fields])
        self.index: torch.Tensor
        self.register_buffer("index", index, persistent=False)

        def trunk(out: int, gain: float) -> nn.Sequential:
            mods: list[nn.Module] = []
            width_in = int(index.numel())
            for _ in range(layers):
                lin = nn.Linear(width_in, hidden)
                nn.init.orthogonal_(lin.weight, math.sqrt(2))
                nn.init.zeros_(lin.bias)
                mods += [lin, nn.Tanh()]
                width_in = hidden
            last = nn.Linear(width_in, out)
            nn.init.orthogonal_(last.weight, gain)
            nn.init.zeros_(last.bias)
            return nn.Sequential(*mods, last)

        self.actor = trunk(n_actions, 0.01)
        self.critic = trunk(1, 1.0)

    def forward(self, obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Logits (B, A) for observations (B, D) and action masks (B, A) bool."""
        logits = self.actor(obs[:, self.index])
        return torch.where(mask, logits, torch.full_like(logits, MASKED_LOGIT))

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(obs[:, self.index])[:, 0]


def build_policy(meta: PolicyMeta, iterations: int | None = None) -> Any:
    """The network ``meta`` describes: ``architecture.kind`` ``value-iteration-network``
    (:class:`MazePolicy`; ``iterations`` overrides its backups: the weights do not depend
    on their number, and more backups see farther) or ``mlp`` (:class:`MlpPolicy`)."""
    arch = meta.architecture
    if arch.get("kind") == "mlp":
        return MlpPolicy(meta.width, meta.height, len(meta.actions),
                         fields=tuple(arch.get("fields", SEED_FIELDS)), hidden=int(arch.get("hidden", 256)),
                         layers=int(arch.get("layers", 2)))
    return MazePolicy(meta.width, meta.height, len(meta.actions),
                      iterations=iterations or int(arch.get("iterations", 64)),
                      grad_iterations=int(arch.get("grad_iterations", 4)))


def save_policy(policy: nn.Module, meta: PolicyMeta, path: str | Path) -> Path:
    """Write ``path`` (.pt state dict) and ``path`` with .json (metadata); returns the .pt path."""
    path = Path(path).with_suffix(".pt")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".pt.tmp")
    torch.save(policy.state_dict(), tmp)
    tmp.replace(path)
    path.with_suffix(".json").write_text(json.dumps(meta.as_json(), indent=1) + "\n", encoding="utf-8")
    return path


def load_policy(name_or_path: str | Path, iterations: int | None = None, *,
                threads: int | None = 1) -> tuple[Any, PolicyMeta]:
    """Load a policy (state dict with ``weights_only=True``) and its metadata. Sets torch
    to ``threads`` threads (1: two threads on a shared 2-core machine are ~10x slower;
    ``None`` leaves torch's setting alone)."""
    weights, meta = read_meta(name_or_path)
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        policy = build_policy(meta, iterations)
    except (TypeError, ValueError) as error:
        raise PolicyError(f"{weights.with_suffix('.json')}: bad architecture: {error}",
                          path=str(weights.with_suffix(".json"))) from None
    try:
        # any failure of torch's reader (a damaged archive, a pickle weights_only refuses) is the
        # same fact for the user: this file is not a readable state dict
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as error:  # noqa: BLE001
        reason = (str(error).strip().splitlines() or [type(error).__name__])[0][:160]
        raise PolicyError(f"{weights}: cannot be read as a policy checkpoint: {reason}", path=str(weights)) from None
    try:
        policy.load_state_dict(state)
    except Exception:  # noqa: BLE001 (not a dict, other tensors: the weights are not this network's)
        raise PolicyError(f"{weights}: its weights do not fit its metadata {weights.with_suffix('.json')} "
                          f"({meta.architecture.get('kind', 'value-iteration-network')}, "
                          f"{meta.width}x{meta.height}, {len(meta.actions)} actions)", path=str(weights)) from None
    policy.eval()
    return policy, meta
