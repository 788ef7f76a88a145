"""``plan_rl``: a route from a trained policy, in the plan facade's terms.

The policy is rolled out greedily (its most likely valid action at each step) on the known
maze; the program is the policy's own commands, timed by the same
:func:`planner.timing.program.time_program` as every planner. ``planner.plan`` can offer it as
``--planner rl``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from planner.errors import NoRouteError
from planner.timing.program import time_program
from planner.maze import Maze
from planner.route.outcome import PlanOutcome, no_route_reason
from planner.rl.checkpoint import PolicyError, check_fits, read_meta
from planner.route import Route
from planner.route.search import bfs
from planner.rl.evaluate import NetworkAgent

if TYPE_CHECKING:
    from planner.rl.checkpoint import PolicyMeta


def load_agent(policy: str | Path, iterations: int | None = None) -> tuple[NetworkAgent, "PolicyMeta"]:
    """(NetworkAgent, PolicyMeta) for a shipped policy name or a .pt/.json path; a file that
    cannot be used is one :class:`PolicyError` naming it and what is wrong with it."""
    from planner.rl.policy import load_policy
    network, meta = load_policy(policy, iterations)
    return NetworkAgent(network), meta


def plan_rl(maze: Maze, policy: str | Path = "general", *, timing: str | None = None,
            profile: str | None = None, max_steps: int = 1024) -> PlanOutcome:
    """Roll ``policy`` out on ``maze``: a :class:`PlanOutcome` with planner ``"rl"``, the
    policy's program timed under ``timing`` (default: the policy's own preset). Raises
    :class:`NoRouteError` when the policy does not reach the goal within ``max_steps``
    commands, :class:`PolicyError` for a policy that does not fit the maze."""
    from planner.rl.evaluate import rollout
    from planner.timing import load_timing

    _, meta = read_meta(policy)  # the JSON only: refuse a misfit before torch is loaded
    profile = profile or meta.profile
    if profile != "pivot":
        raise PolicyError(f"the RL policies run the pivot profile only, not {profile!r}")
    check_fits(policy, meta, maze.size)
    known = maze.known()
    try:  # a maze without a route is said so at once, as every planner says it
        bfs(known)
    except NoRouteError:
        raise NoRouteError(no_route_reason(maze, profile)) from None
    agent, meta = load_agent(policy)
    timing = timing or meta.timing
    model = load_timing(timing)
    run = rollout(agent, [known], model, max_steps=max_steps)[0]
    if not run.success:
        raise NoRouteError(f"policy {policy!r} did not reach the goal within {max_steps} commands")
    timed = time_program(run.program, model)
    return PlanOutcome("rl", Route(run.cells, known.start_heading), timed.program, timed.time_s,
                       timed.breakdown, timing, profile)


def plan_trained(maze: Maze, timing: str, *, out: str | Path, updates: int = 20, seed: int = 0,
                 num_envs: int = 32) -> PlanOutcome:
    """Train a fresh value-iteration-network policy on ``maze`` alone with ``timing``'s step
    times (``updates`` masked-PPO updates of ``num_envs`` x 64 steps; checkpoints under
    ``out``) and roll it out: the per-maze policy of the closed loop's ``--rl``."""
    from planner.rl.ppo import Args, train

    known = maze.known()
    args = Args(out=str(out), seed=seed, timing=timing, total_steps=updates * num_envs * 64, num_envs=num_envs,
                num_steps=64, max_steps=256, max_updates=updates, eval_every=max(1, updates // 4),
                tensorboard=False)
    result = train(args, mazes=[known])
    return plan_rl(known, result.checkpoint, timing=timing, max_steps=256)
