"""Policies for the export tests: a small 6x6 one (cheap enough for 10,000 states through
torch and onnxruntime) and a 16x16 one: the shipped ``general`` when the rl branch has
shipped it, else a fixed untrained value-iteration network with seeded, perturbed costs
(the export's mechanics do not depend on how good the weights are)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from planner.maze.generate import generate
from planner.maze import Maze


def seeded_policy(size: int, *, iterations: int, seed: int, ties: bool = False) -> tuple[Any, Any]:
    """(MazePolicy, PolicyMeta) with seeded, perturbed costs; ``ties``: the initial costs
    unperturbed (both pivots cost the same, every extra cell of a straight the same), so
    that many actions tie exactly and the first-index rule is exercised."""
    from planner.rl import observation
    from planner.rl.policy import MazePolicy, PolicyMeta
    from planner.rl.sim import N_TURNS, action_table
    actions = tuple(c.text for c in action_table(size))
    generator = torch.Generator().manual_seed(seed)
    policy = MazePolicy(size, size, len(actions), iterations=iterations, grad_iterations=min(4, iterations)).eval()
    if not ties:
        with torch.no_grad():
            policy.raw_turn_cost.add_(0.3 * torch.randn(N_TURNS, generator=generator))
            policy.raw_step_cost.add_(0.3 * torch.randn(len(actions) - N_TURNS, generator=generator))
    meta = PolicyMeta(size, size, actions, "classic", "pivot",
                      {"iterations": iterations, "grad_iterations": min(4, iterations)},
                      tuple(observation.layout(size, size, len(actions))), reproduce="tests/export_policies.py")
    return policy, meta


def saved(policy: Any, meta: Any, folder: Path, name: str) -> Path:
    from planner.rl.policy import save_policy
    return save_policy(policy, meta, folder / f"{name}.pt")


def policy16(folder: Path) -> tuple[Any, Any, str]:
    """(policy, meta, POLICY argument): ``general`` when shipped, else a seeded one saved in ``folder``."""
    from planner.rl.policy import load_policy, policy_path
    if policy_path("general").is_file():
        policy, meta = load_policy("general")
        return policy, meta, "general"
    policy, meta = seeded_policy(16, iterations=64, seed=16)
    return policy, meta, str(saved(policy, meta, folder, "seeded16"))


def generated(size: int, count: int, seed: int = 0) -> list[Maze]:
    return [generate("braid", size, size, seed=seed + i, contest=True) for i in range(count)]
