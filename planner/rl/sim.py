"""A batched numpy sim: B mice, each in its own known maze, stepping the pivot profile's
commands under a TimingModel.

The world is the planner's: a command runs from rest to rest (the pivot profile never
carries speed into a pivot, and a straight exits at the entry speed of what follows, which
under ``pivot`` is rest), so each command's time is ``planner.timing.duration`` of that
command from rest, the same number :func:`planner.timing.program.time_program` adds up; the
sim reads it from the pivot profile's timing tables (:func:`planner.timing.tables.motion_tables`),
the very numbers the fastest planner weighs its edges with.

Actions (:data:`ACTIONS` for a maze of size n: ``L R U F1 .. F(n-1)``):

* ``L``/``R``/``U``: pivot 90 left / 90 right / 180 in place; masked when the side it
  turns to is walled (turning to face a wall is never on a fastest route);
* ``Fk``: k cells ahead; masked when any of the next k cells is blocked, and a straight
  cannot run *through* a goal cell (a run ends at the first goal cell it reaches, as the
  planners' routes do).

The episode ends (terminates) when the mouse reaches a goal cell (the timing model would
append a STOP only if the mouse were moving, which it never is here); it is truncated (not
terminated) after ``max_steps`` commands. Envs reset themselves on either, drawing the next
maze from the pool (:class:`MazePool`) with the sim's own seeded generator.

Reward, each weight in :class:`RewardConfig`: ``goal`` on arrival, ``-time_weight * dt``,
``-turn_cost`` per pivot, ``+progress_weight * min(BFS cells gained, 2)``, ``-stall`` for a
pivot right after a pivot, ``-wrong_way`` for a command that ends farther (in BFS cells)
from the goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from planner.commands import Command, Op, forward
from planner.maze import Maze
from planner.route.search import open_sides
from planner.timing import MotionContext, TimingModel, duration
from planner.timing.tables import MotionTables, motion_tables

DX = np.array([0, 1, 0, -1], np.int64)
DY = np.array([1, 0, -1, 0], np.int64)
N_TURNS = 3
TURN_QUARTERS = np.array([3, 1, 2], np.int64)  # L, R, U as quarter turns clockwise
UNREACHABLE = 10_000


def action_table(size: int) -> tuple[Command, ...]:
    """The commands of the action indices for mazes whose longer side is ``size``."""
    return (Command(Op.PIVOT_LEFT), Command(Op.PIVOT_RIGHT), Command(Op.PIVOT_AROUND),
            *(forward(k) for k in range(1, max(size, 2))))


def action_times(actions: Sequence[Command], model: TimingModel) -> np.ndarray:
    """Seconds each action takes from rest, to rest, under ``model``: the pivot profile's
    timing tables (the fastest planner's own numbers) wherever they timed that very command."""
    tables = motion_tables(model, "pivot")
    return np.array([_rest_time(c, tables) for c in actions], np.float64)


def _rest_time(command: Command, tables: MotionTables) -> float:
    """``duration`` of ``command`` from rest to rest: the tables' number where they hold that
    command; timed here otherwise (a straight at a cruise speed the tables would not ask for,
    as where a randomised model's top speed is above its listed speeds, or longer than the
    tables, or a command the pivot profile does not use)."""
    op, k = command.op, command.count
    if op.is_straight and k <= tables.max_length:
        row = 1 if op == Op.DIAGONAL else 0
        t = float(tables.straights[(0.0, 0.0)][row, k])
        if tables.cruise[(0.0, 0.0)][row][k] == command.speed and math.isfinite(t):
            return t
    elif op in tables.pivots or op == Op.STOP:
        return tables.moves[(op, 0.0, False)]
    return duration(command, MotionContext(0.0, 0.0, None), tables.model)


# --------------------------------------------------------------------------- maze tables

@dataclass(frozen=True)
class MazeTables:
    """What the sim needs of one maze, as arrays indexed [y, x(, heading)]."""

    open: np.ndarray      # (H, W, 4) bool: side open
    run: np.ndarray       # (H, W, 4) int: free cells ahead, ending at the first goal cell
    bfs: np.ndarray       # (H, W) int: cells to the nearest goal, UNREACHABLE if none
    goal: np.ndarray      # (H, W) bool
    start: tuple[int, int, int]  # x, y, heading

    @classmethod
    def of(cls, maze: Maze) -> "MazeTables":
        maze = maze.known()
        sides = open_sides(maze)
        h, w = maze.height, maze.width
        goal = np.zeros((h, w), bool)
        for x, y in maze.goals:
            goal[y, x] = True
        run = np.zeros((h, w, 4), np.int64)
        for d in range(4):
            # Walk back from the far side so run[c] = 1 + run[next] when open and next is
            # not a goal (a straight stops at the first goal cell).
            xs = range(w - 1, -1, -1) if DX[d] > 0 else range(w)
            ys = range(h - 1, -1, -1) if DY[d] > 0 else range(h)
            order = [(x, y) for y in ys for x in xs]
            for x, y in order:
                if sides[y, x, d]:
                    nx, ny = x + DX[d], y + DY[d]
                    run[y, x, d] = 1 + (0 if goal[ny, nx] else run[ny, nx, d])
        bfs = _bfs_distance(sides, goal)
        start = (maze.start[0], maze.start[1], int(maze.start_heading))
        return cls(sides, run, bfs, goal, start)


def _bfs_distance(sides: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Cell-count distance from every cell to the nearest goal cell (the seed's shaping field)."""
    h, w = goal.shape
    dist = np.full((h, w), UNREACHABLE, np.int64)
    frontier = [(int(x), int(y)) for y, x in zip(*np.nonzero(goal))]
    for x, y in frontier:
        dist[y, x] = 0
    while frontier:
        nxt = []
        for x, y in frontier:
            for d in range(4):
                # Reverse step: a neighbour that can move into (x, y).
                px, py = x - DX[d], y - DY[d]
                if 0 <= px < w and 0 <= py < h and sides[py, px, d] and dist[py, px] == UNREACHABLE:
                    dist[py, px] = dist[y, x] + 1
                    nxt.append((px, py))
        frontier = nxt
    return dist


@dataclass(frozen=True)
class MazePool:
    """Mazes of one size stacked for the sim, each with a timing table per episode draw."""

    mazes: tuple[Maze, ...]
    open: np.ndarray   # (M, H, W, 4)
    run: np.ndarray    # (M, H, W, 4)
    bfs: np.ndarray    # (M, H, W)
    goal: np.ndarray   # (M, H, W)
    start: np.ndarray  # (M, 3) x, y, heading

    @classmethod
    def of(cls, mazes: Sequence[Maze]) -> "MazePool":
        if not mazes:
            raise ValueError("a maze pool needs at least one maze")
        sizes = {m.size for m in mazes}
        if len(sizes) != 1:
            raise ValueError(f"a maze pool holds mazes of one size, not {sorted(sizes)}")
        tables = [MazeTables.of(m) for m in mazes]
        return cls(tuple(mazes), np.stack([t.open for t in tables]), np.stack([t.run for t in tables]),
                   np.stack([t.bfs for t in tables]), np.stack([t.goal for t in tables]),
                   np.array([t.start for t in tables], np.int64))

    @property
    def size(self) -> tuple[int, int]:
        """(width, height)."""
        return (self.open.shape[2], self.open.shape[1])

    def __len__(self) -> int:
        return self.open.shape[0]


# --------------------------------------------------------------------------- the sim

@dataclass(frozen=True)
class RewardConfig:
    """Reward weights (the seed's terms; each can be switched off with 0)."""

    goal: float = 1.0
    time_weight: float = 1.0
    turn_cost: float = 0.0
    progress_weight: float = 0.0
    stall: float = 0.0
    wrong_way: float = 0.0


@dataclass
class StepResult:
    """What one batched step returns; ``final_*`` describe the episodes that just ended
    (valid where ``terminated | truncated``), since those envs have already been reset."""

    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    dt: np.ndarray
    final_time: np.ndarray
    final_steps: np.ndarray
    final_state: np.ndarray  # (B, 4): maze index, x, y, heading before the reset


@dataclass
class BatchSim:
    """B envs over one :class:`MazePool`; state in plain arrays for speed.

    ``time_tables``: (T, A) seconds per action, one row drawn per episode (one row: no
    domain randomisation). ``maze_order``: 'random' draws mazes uniformly with the sim's
    generator; a callable curriculum can replace ``draw_mazes``.
    """

    pool: MazePool
    time_tables: np.ndarray
    batch: int
    max_steps: int = 256
    reward: RewardConfig = field(default_factory=RewardConfig)
    seed: int = 0
    maze_weights: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.time_tables = np.atleast_2d(np.asarray(self.time_tables, np.float64))
        w, h = self.pool.size
        self.n_actions = self.time_tables.shape[1]
        self.kmax = self.n_actions - N_TURNS
        if self.kmax < max(w, h) - 1:
            raise ValueError(f"{self.n_actions} actions cannot cross a {w}x{h} maze")
        self.rng = np.random.default_rng(self.seed)
        b = self.batch
        self.maze = np.zeros(b, np.int64)
        self.x = np.zeros(b, np.int64)
        self.y = np.zeros(b, np.int64)
        self.h = np.zeros(b, np.int64)
        self.steps = np.zeros(b, np.int64)
        self.elapsed = np.zeros(b, np.float64)
        self.prev = np.full(b, -1, np.int64)
        self.table = np.zeros(b, np.int64)
        self._k = np.arange(1, self.kmax + 1)
        self.reset_envs(np.arange(b))

    # ------------------------------------------------------------------ resets

    def draw_mazes(self, n: int) -> np.ndarray:
        m = len(self.pool)
        if self.maze_weights is None:
            return self.rng.integers(0, m, n)
        p = np.asarray(self.maze_weights, np.float64)
        return self.rng.choice(m, n, p=p / p.sum())

    def reset_envs(self, envs: np.ndarray, mazes: np.ndarray | None = None) -> None:
        """Start new episodes in ``envs`` (on ``mazes``, else drawn)."""
        if envs.size == 0:
            return
        chosen = self.draw_mazes(envs.size) if mazes is None else np.asarray(mazes, np.int64)
        self.maze[envs] = chosen
        start = self.pool.start[chosen]
        self.x[envs], self.y[envs], self.h[envs] = start[:, 0], start[:, 1], start[:, 2]
        self.steps[envs] = 0
        self.elapsed[envs] = 0.0
        self.prev[envs] = -1
        self.table[envs] = self.rng.integers(0, self.time_tables.shape[0], envs.size)

    # ------------------------------------------------------------------ queries

    def runs(self) -> np.ndarray:
        """(B, 4) free cells ahead in each absolute heading."""
        return self.pool.run[self.maze, self.y, self.x]

    def action_mask(self) -> np.ndarray:
        """(B, A) bool: which actions the walls allow."""
        run = self.runs()
        b = np.arange(self.batch)
        mask = np.empty((self.batch, self.n_actions), bool)
        for i, q in enumerate(TURN_QUARTERS):
            mask[:, i] = run[b, (self.h + q) % 4] > 0
        mask[:, N_TURNS:] = self._k[None, :] <= run[b, self.h][:, None]
        return mask

    # ------------------------------------------------------------------ step

    def step(self, actions: np.ndarray) -> StepResult:
        """Apply one action per env (must be valid: see :meth:`action_mask`)."""
        a = np.asarray(actions, np.int64)
        is_turn = a < N_TURNS
        quarters = TURN_QUARTERS[np.minimum(a, N_TURNS - 1)]
        k = np.where(is_turn, 0, a - (N_TURNS - 1))
        pool = self.pool
        bfs_before = pool.bfs[self.maze, self.y, self.x]
        self.h = np.where(is_turn, (self.h + quarters) % 4, self.h)
        self.x = self.x + DX[self.h] * k
        self.y = self.y + DY[self.h] * k
        dt = self.time_tables[self.table, a]
        self.elapsed += dt
        self.steps += 1
        bfs_after = pool.bfs[self.maze, self.y, self.x]
        terminated = pool.goal[self.maze, self.y, self.x]
        truncated = ~terminated & (self.steps >= self.max_steps)
        cfg = self.reward
        gained = (bfs_before - bfs_after).astype(np.float64)
        reward = -cfg.time_weight * dt
        if cfg.turn_cost:
            reward -= cfg.turn_cost * is_turn
        if cfg.progress_weight:
            reward += cfg.progress_weight * np.minimum(gained, 2.0)
        if cfg.stall:
            reward -= cfg.stall * (is_turn & (self.prev >= 0) & (self.prev < N_TURNS))
        if cfg.wrong_way:
            reward -= cfg.wrong_way * (gained < 0)
        reward += cfg.goal * terminated
        self.prev = a.copy()
        done = terminated | truncated
        final_state = np.stack([self.maze, self.x, self.y, self.h], axis=1)
        result = StepResult(reward, terminated, truncated, dt, self.elapsed.copy(), self.steps.copy(),
                            final_state)
        self.reset_envs(np.nonzero(done)[0])
        return result
