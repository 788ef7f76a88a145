"""A ``gymnasium.Env`` over the batched sim (B = 1): the standard single-env API.

``reset(seed=)`` returns ``(obs, info)``, ``step`` returns ``(obs, reward, terminated,
truncated, info)``; the step limit truncates. ``info["action_mask"]`` (and
:meth:`action_masks`, the name sb3-contrib's MaskablePPO looks for) is the wall mask. An
invalid action is not applied: the mouse stays, the step costs ``invalid_penalty`` and the
step count (so the step limit still ends the episode).
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from planner.maze import Maze
from planner.rl import observation
from planner.rl.mazesets import time_tables
from planner.rl.sim import BatchSim, MazePool, RewardConfig, action_table
from planner.timing import TimingModel, load_timing


class MazeEnv(gym.Env[np.ndarray, np.int64]):
    """One mouse in one of ``mazes`` (drawn at each reset), pivot profile."""

    metadata = {"render_modes": []}

    def __init__(self, mazes: Sequence[Maze], timing: TimingModel | str = "classic", *,
                 max_steps: int = 256, reward: RewardConfig | None = None,
                 timing_spread: float = 0.0, invalid_penalty: float = 1.0) -> None:
        super().__init__()
        model = load_timing(timing) if isinstance(timing, str) else timing
        self.pool = MazePool.of(list(mazes))
        w, h = self.pool.size
        self.actions = action_table(max(w, h))
        self.tables = time_tables(self.actions, model, spread=timing_spread)
        self.max_steps = max_steps
        self.reward_config = reward or RewardConfig()
        self.invalid_penalty = invalid_penalty
        self.static = observation.maze_features(self.pool)
        n = observation.size(w, h, len(self.actions))
        self.observation_space = spaces.Box(0.0, np.float32(max(w, h)), shape=(n,), dtype=np.float32)
        self.action_space = spaces.Discrete(len(self.actions))
        self.sim = self._new_sim(0)

    def _new_sim(self, seed: int) -> BatchSim:
        return BatchSim(self.pool, self.tables, 1, max_steps=self.max_steps, reward=self.reward_config,
                        seed=seed)

    def action_masks(self) -> np.ndarray:
        return self.sim.action_mask()[0]

    def _obs(self) -> np.ndarray:
        return observation.observe(self.sim, self.static)[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.sim = self._new_sim(int(self.np_random.integers(0, 2**31 - 1)))
        if options and "maze" in options:
            self.sim.reset_envs(np.array([0]), np.array([int(options["maze"])]))
        return self._obs(), {"action_mask": self.action_masks()}

    def step(self, action: np.int64 | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = int(action)
        mask = self.action_masks()
        if not mask[a]:
            sim = self.sim
            sim.steps += 1
            truncated = bool(sim.steps[0] >= self.max_steps)
            invalid = {"action_mask": mask, "invalid_action": True, "time_s": float(sim.elapsed[0])}
            return self._obs(), -self.invalid_penalty, False, truncated, invalid
        result = self.sim.step(np.array([a]))
        terminated, truncated = bool(result.terminated[0]), bool(result.truncated[0])
        info: dict[str, Any] = {"dt": float(result.dt[0]), "time_s": float(result.final_time[0])}
        if terminated or truncated:
            # The sim reset itself; gymnasium's caller resets explicitly, so show the final
            # state by rebuilding it on a fresh sim (the episode's last observation).
            final = result.final_state[0]
            self.sim.reset_envs(np.array([0]), np.array([final[0]]))
            self.sim.x[0], self.sim.y[0], self.sim.h[0] = final[1], final[2], final[3]
            self.sim.steps[0] = result.final_steps[0]
            self.sim.elapsed[0] = result.final_time[0]
            self.sim.prev[0] = a
        info["action_mask"] = self.action_masks()
        return self._obs(), float(result.reward[0]), terminated, truncated, info
