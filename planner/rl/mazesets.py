"""Maze sets for training and evaluation, curricula, and timing domain randomisation.

A set is drawn from the generators of :mod:`planner.maze.generate` by a spec string, one or more
``kind[:fraction]@WxH*count`` parts joined by ``+``, e.g. ``braid@16x16*200+partial-braid:0.3@16x16*200``
(contest rules on by default). The extra kind ``open:p`` is a braid with a share p of
its remaining inner walls knocked out at random (never the start cell's walls nor the goal
room's), for the long straights and open areas of contest mazes that the plain
generators rarely draw. ``disagree_share`` keeps that share of the set from mazes
where the fastest route is faster than the BFS route run as fast as the profile allows
(time and distance disagree): only 14% of generated mazes are such, against 62% of contest
mazes, and a policy learns nothing about time from the others.

A curriculum orders a set by difficulty (the start's BFS distance, then dead ends) and
samples from the easiest share first, widening to the whole set (easy-to-medium curricula
trained the most robust policies in the seeds).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from planner.errors import InvalidMazeError, NoRouteError, PlannerError
from planner.maze import Maze, WallState
from planner.maze.generate import MAZE_KINDS, generate
from planner.rl.sim import MazeTables, action_times
from planner.commands import Command
from planner.timing import Straight, TimingModel, replace_params


class MazeSetSpecError(PlannerError, ValueError):
    """A maze set spec that does not parse, or names mazes that cannot be generated;
    ``part`` is the part of the spec at fault (``None``: the whole spec), ``reason`` what is
    wrong, ``path`` a maze file at odds with the set (``None`` when none is)."""

    def __init__(self, reason: str, *, part: str | None = None, path: str | None = None) -> None:
        self.reason, self.part, self.path = reason, part, path
        super().__init__(reason if part is None else f"maze set part {part!r}: {reason}")


@dataclass(frozen=True)
class SetPart:
    kind: str
    width: int
    height: int
    count: int
    braid_fraction: float = 0.5


def parse_spec(spec: str) -> tuple[SetPart, ...]:
    """The parts of ``spec`` (``kind[:fraction]@WxH*count`` joined by ``+``), syntax only."""
    parts = []
    for text in spec.split("+"):
        match = re.fullmatch(r"\s*([a-z-]+)(?::([0-9.]+))?@(\d+)x(\d+)\*(\d+)\s*", text)
        if not match or match[1] not in (*MAZE_KINDS, "open"):
            raise MazeSetSpecError(f"expected kind[:fraction]@WxH*count with kind one of "
                                   f"{', '.join(MAZE_KINDS)}, open", part=text.strip())
        try:
            fraction = float(match[2]) if match[2] else 0.5
        except ValueError:
            raise MazeSetSpecError(f"{match[2]!r} is not a number", part=text.strip()) from None
        parts.append(SetPart(match[1], int(match[3]), int(match[4]), int(match[5]), fraction))
    return tuple(parts)


def check_spec(spec: str, *, contest: bool = True) -> tuple[SetPart, ...]:
    """The parts of ``spec``, each checked before any maze is drawn: a count of at least one,
    a fraction in [0, 1], a size the generators make, and one size for the whole set (the
    sim steps mazes of one size). Raises :class:`MazeSetSpecError` naming the part."""
    parts = parse_spec(spec)
    for part, text in zip(parts, spec.split("+")):
        text = text.strip()
        if part.count < 1:
            raise MazeSetSpecError("the count must be at least 1", part=text)
        if not 0.0 <= part.braid_fraction <= 1.0:
            raise MazeSetSpecError(f"the fraction must be between 0 and 1, not {part.braid_fraction:g}",
                                   part=text)
        try:  # one draw per part: the generators' own checks of size and kind
            _draw(part, 0, contest)
        except InvalidMazeError as error:
            raise MazeSetSpecError(str(error), part=text) from None
    sizes = sorted({f"{p.width}x{p.height}" for p in parts})
    if len(sizes) > 1:
        raise MazeSetSpecError(f"every part must have the same size, not {', '.join(sizes)}")
    return parts


def time_disagrees(maze: Maze, model: TimingModel, profile: str = "pivot") -> bool:
    """Whether the fastest route beats the BFS route run as fast as possible."""
    from planner.route.compare import compare_maze
    c = compare_maze(maze, model, profile)
    return c.saved_s is not None and c.saved_s > 1e-9


def generate_set(spec: str, *, seed: int, contest: bool = True, model: TimingModel | None = None,
                 disagree_share: float = 0.0, max_draws: int = 20) -> list[Maze]:
    """The mazes of ``spec`` with seeds from ``seed`` on; with ``disagree_share`` > 0 (needs
    ``model``) that share of each part is redrawn until time and distance disagree."""
    mazes: list[Maze] = []
    next_seed = seed
    for part in check_spec(spec, contest=contest):
        want_disagree = int(round(part.count * disagree_share))
        for i in range(part.count):
            draws = max_draws if i < want_disagree else 1
            maze = None
            for _ in range(draws):
                maze = _draw(part, next_seed, contest)
                next_seed += 1
                if draws == 1 or model is None or time_disagrees(maze, model):
                    break
            assert maze is not None
            mazes.append(maze)
    return mazes


def _draw(part: SetPart, seed: int, contest: bool) -> Maze:
    if part.kind != "open":
        return generate(part.kind, part.width, part.height, seed=seed, contest=contest,
                        braid_fraction=part.braid_fraction)
    return open_up(generate("braid", part.width, part.height, seed=seed, contest=contest),
                   part.braid_fraction, seed=seed)


def open_up(maze: Maze, share: float, *, seed: int) -> Maze:
    """``maze`` with a share of its inner walls removed at random, keeping the start
    cell's walls and the walls round the goal cells."""
    rng = np.random.default_rng(seed + 7_777_777)
    hor = maze.horizontal_array().copy()
    ver = maze.vertical_array().copy()
    protected_h = np.zeros_like(hor, bool)
    protected_v = np.zeros_like(ver, bool)
    protected_h[0, :] = protected_h[-1, :] = True
    protected_v[:, 0] = protected_v[:, -1] = True
    for x, y in [maze.start, *maze.goals]:
        protected_h[y, x] = protected_h[y + 1, x] = True
        protected_v[y, x] = protected_v[y, x + 1] = True
    for arr, prot in ((hor, protected_h), (ver, protected_v)):
        knock = (arr == WallState.WALL) & ~prot & (rng.random(arr.shape) < share)
        arr[knock] = WallState.OPEN
    return Maze.from_arrays(hor, ver, start=maze.start, goals=maze.goals, start_heading=maze.start_heading)


def difficulty(maze: Maze) -> float:
    """A difficulty score: the start's BFS distance in cells (longer is harder)."""
    tables = MazeTables.of(maze)
    x, y, _ = tables.start
    return float(tables.bfs[y, x])


@dataclass(frozen=True)
class Curriculum:
    """Sample weights over a set ordered by difficulty: at training progress p in [0, 1],
    the easiest ``start + (1 - start) * min(1, p / ramp)`` share of the set is drawn from."""

    order: np.ndarray       # maze indices, easiest first
    start: float = 0.3
    ramp: float = 0.5

    @classmethod
    def of(cls, mazes: Sequence[Maze], start: float = 0.3, ramp: float = 0.5) -> "Curriculum":
        scores = np.array([difficulty(m) for m in mazes])
        return cls(np.argsort(scores, kind="stable"), start, ramp)

    def weights(self, progress: float) -> np.ndarray:
        n = len(self.order)
        share = self.start + (1.0 - self.start) * min(1.0, progress / self.ramp if self.ramp > 0 else 1.0)
        keep = max(1, int(round(share * n)))
        w = np.zeros(n)
        w[self.order[:keep]] = 1.0
        return w


def randomised_models(model: TimingModel, spread: float, count: int, *, seed: int) -> list[TimingModel]:
    """``count`` copies of ``model`` with accelerations, top speeds and pivot times each
    scaled by an independent factor drawn uniformly from [1 - spread, 1 + spread]."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        f = rng.uniform(1 - spread, 1 + spread, 4)
        o = model.orthogonal
        out.append(replace_params(model, orthogonal=Straight(o.accel * f[0], o.top_speed * f[1]),
                                  pivot90_s=model.pivot90_s * f[2], pivot180_s=model.pivot180_s * f[3],
                                  name=f"{model.name}~{spread:g}"))
    return out


def time_tables(actions: Sequence[Command], model: TimingModel, *, spread: float = 0.0,
                count: int = 16, seed: int = 0) -> np.ndarray:
    """(T, A) action times: the model's one row, or ``count`` randomised rows."""
    if spread <= 0:
        return action_times(actions, model)[None, :]
    return np.stack([action_times(actions, m) for m in randomised_models(model, spread, count, seed=seed)])


__all__ = ["Curriculum", "MazeSetSpecError", "NoRouteError", "SetPart", "check_spec", "difficulty", "generate_set",
           "parse_spec", "randomised_models", "time_disagrees", "time_tables"]
