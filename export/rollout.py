"""A policy's greedy rollout on a known maze as a program file (what ``flash`` and
``stream`` take).

:func:`rollout_program_file` is the one function both ``micromouse export POLICY --format
program --maze M`` and ``micromouse plan M --planner rl -o OUT`` use: the rollout of
:func:`planner.rl.plan.plan_rl` compiled by :func:`export.program.compile_program`
(consecutive straights merged), with planner ``rl``, the policy's timing preset (or
``timing``), the maze's digest and the predicted time in the header.
"""

from __future__ import annotations

import os
from pathlib import Path

from export.program import ProgramFile, program_file_from_plan
from planner.maze import Maze


def rollout_program_file(maze: Maze, maze_path: str, policy: str | os.PathLike[str] = "general", *,
                         timing: str | None = None, max_steps: int = 256) -> ProgramFile:
    """The program file of ``policy``'s greedy rollout on ``maze`` (raises
    ``planner.errors.NoRouteError`` when the policy does not reach the goal)."""
    from planner.rl.plan import plan_rl
    outcome = plan_rl(maze, Path(policy) if not isinstance(policy, str) else policy, timing=timing,
                      max_steps=max_steps)
    return program_file_from_plan(outcome, maze, maze_path)
