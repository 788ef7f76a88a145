"""The exact fastest-time planner, and the timing of any program.

Geometry: a lattice of half cells. Cell ``(x, y)`` has its centre at ``(2x+1, 2y+1)``; wall
midpoints are the lattice points with one even coordinate (``(2x, 2y+1)`` is the wall west
of the cell, ``(2x+1, 2y)`` the wall south of it); posts (both even) are never visited.
A pose is a lattice point and one of eight headings (0 = north, clockwise in 45 degree
steps): orthogonal headings at cell centres, diagonal headings on wall midpoints, as in
kerikun11's ``StepMapSlalom``. Every command is a walk of half steps through the lattice;
it is possible where every wall midpoint it crosses is open:

* ``F<k>``: 2k half steps ahead; ``F90``: ahead 2, aside 2 (centre to centre, one cell
  across); ``F180``: ahead 2, aside 2, back 2; ``F45``: ahead 2, aside 1 (onto a wall,
  heading diagonally); ``F135``: ahead 2, aside 2, back 1;
* ``FS90``, the small search turn, is taken in the cell where the heading changes, like a
  pivot: aside 2, to the side neighbour's centre. Physically it runs edge to edge inside
  the cell; the half cell it runs out after the turn is the half cell the straight before
  it did not need to run in, so the command's time is the turn's own and consecutive
  corners (staircases) can be run without diagonals;
* from a diagonal pose: ``D<n>`` n wall-to-wall steps; the 45 and 135 degree exits (the
  reverse walks of the entries); ``FV90``: one diagonal step, then one at 90 degrees.

The planner is Dijkstra over states (pose, speed, whether a straight just ended) whose
edges are single commands weighted by the same :func:`planner.timing.duration` that
:func:`time_program` uses, so ``time_program(plan.program) == plan.time_s`` exactly.
A straight's exit speed is the entry speed of the command after it, which the state
carries; programs never put two straights in a row, and STOP only where the mouse moves.
Where every turn of the profile runs at the run's start and end speed and there are no
pivots (kerikun11's model), the speed layers collapse into one: stopping can only lose
time there, and a straight split in two is never faster than the whole one.
The graph is built with numpy and searched with scipy's C Dijkstra; ``tests/test_fastest``
proves it exact against a brute force over programs on small mazes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable, Sequence

import numpy as np

from planner.commands import Command, Op, merge_straights
from planner.errors import InvalidMazeError, NoRouteError, TimingModelError
from planner.maze import Cell, Heading, Maze, WallState
from planner.profiles import Profile, get_profile
from planner.route import Route
from planner.timing import MotionContext, TimingModel, duration, try_duration, turn_kind

DIRS = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
"""Unit lattice vectors of the eight headings, north first, clockwise."""

Pose = tuple[int, int, int]


# --------------------------------------------------------------------------- geometry

def _sign(op: Op) -> int:
    return 1 if op.eighths > 0 else -1


def _diag_step(x: int, y: int, d: int) -> list[tuple[int, int]]:
    vx, vy = DIRS[d]
    return [(vx, 0), (0, vy)] if x % 2 == 0 else [(0, vy), (vx, 0)]


def command_steps(command: Command, pose: Pose) -> tuple[list[tuple[int, int]], int] | None:
    """The half steps of ``command`` from ``pose`` and the heading after it, or ``None``
    where the command cannot start at such a pose (a diagonal op at a cell centre, ...)."""
    x, y, d = pose
    op = command.op
    along = d % 2 == 0
    if op == Op.STOP:
        return [], d
    if along:
        a = DIRS[d]
        if op == Op.FORWARD:
            return [a] * (2 * command.count), d
        if op.is_pivot:
            return [], (d + op.eighths) % 8
        kind = turn_kind(op)
        if kind is None or kind == "FV90":
            return None
        s = _sign(op)
        c = DIRS[(d + 2 * s) % 8]
        back = (-a[0], -a[1])
        if kind == "FS90":
            return [c, c], (d + 2 * s) % 8
        if kind == "F90":
            return [a, a, c, c], (d + 2 * s) % 8
        if kind == "F180":
            return [a, a, c, c, back, back], (d + 4) % 8
        if kind == "F45":
            return [a, a, c], (d + s) % 8
        if kind == "F135":
            return [a, a, c, c, back], (d + 3 * s) % 8
        return None
    kind = turn_kind(op)
    if op == Op.DIAGONAL:
        steps: list[tuple[int, int]] = []
        px, py = x, y
        for _ in range(command.count):
            part = _diag_step(px, py, d)
            steps += part
            px, py = px + DIRS[d][0], py + DIRS[d][1]
        return steps, d
    if kind in ("F45", "F135"):
        h1, h2 = _diag_step(x, y, d)
        if kind == "F45":
            end = DIRS.index(h2)
            steps = [h1, h2, h2]
        else:
            back = (-h1[0], -h1[1])
            end = DIRS.index(back)
            steps = [h1, h2, h2, back, back]
        change = (end - d) % 8
        want = (op.eighths) % 8
        return (steps, end) if change == want else None
    if kind == "FV90":
        s = _sign(op)
        d2 = (d + 2 * s) % 8
        first = _diag_step(x, y, d)
        qx, qy = x + DIRS[d][0], y + DIRS[d][1]
        return first + _diag_step(qx, qy, d2), d2
    return None


def lattice_open(maze: Maze) -> np.ndarray:
    """``(2W+1, 2H+1)`` booleans: cell centres True, wall midpoints True when known open."""
    w, h = maze.width, maze.height
    grid = np.zeros((2 * w + 1, 2 * h + 1), bool)
    grid[1::2, 1::2] = True
    grid[1::2, 0::2] = (maze.horizontal_array() == WallState.OPEN).T
    grid[0::2, 1::2] = (maze.vertical_array() == WallState.OPEN).T
    return grid


def trace(program: Iterable[Command], maze: Maze, start: Pose | None = None
          ) -> tuple[list[tuple[int, int]], Pose]:
    """The lattice points a program visits from ``start`` (default: the maze's start pose),
    and its final pose. Raises :class:`InvalidMazeError` where it crosses a wall or a
    command cannot start at its pose."""
    grid = lattice_open(maze)
    pose = start if start is not None else start_pose(maze)
    points = [(pose[0], pose[1])]
    for index, command in enumerate(program):
        walk = command_steps(command, pose)
        if walk is None:
            raise InvalidMazeError(f"command {index + 1} ({command.text}) cannot start at pose {pose}")
        steps, heading = walk
        x, y = pose[0], pose[1]
        for dx, dy in steps:
            x, y = x + dx, y + dy
            if not (0 <= x < grid.shape[0] and 0 <= y < grid.shape[1]) or not grid[x, y]:
                raise InvalidMazeError(f"command {index + 1} ({command.text}) runs into a wall at half-cell point {(x, y)}")
            points.append((x, y))
        pose = (x, y, heading)
    return points, pose


def start_pose(maze: Maze) -> Pose:
    x, y = maze.start
    return (2 * x + 1, 2 * y + 1, 2 * int(maze.start_heading))


def route_of(points: Sequence[tuple[int, int]], start_heading: Heading) -> Route:
    """The cells whose centres a lattice walk passes, in order (a diagonal passes the cells
    between its wall midpoints)."""
    cells: list[Cell] = []
    for x, y in points:
        if x % 2 == 1 and y % 2 == 1:
            cell = ((x - 1) // 2, (y - 1) // 2)
            if not cells or cells[-1] != cell:
                cells.append(cell)
    return Route(tuple(cells), start_heading)


# --------------------------------------------------------------------------- timing

@dataclass(frozen=True)
class ProgramTiming:
    """A program's predicted time and each command's share."""

    time_s: float
    breakdown: tuple[tuple[Command, float], ...]
    program: tuple[Command, ...]


def time_program(program: Iterable[Command], model: TimingModel, *, diagonal_at: Sequence[bool] | None = None
                 ) -> ProgramTiming:
    """Time ``program`` under ``model``: from ``model.start_speed``; a straight exits at the
    entry speed of the command after it (a turn's speed, rest before a pivot, STOP or
    another straight, ``end_speed`` at the end); a STOP is appended when the program ends
    faster than ``end_speed``. ``diagonal_at[i]``: command i starts on a diagonal (only
    changes the braking rate of turns and STOP; derived from the commands when omitted)."""
    commands = list(program)
    if diagonal_at is None:
        diagonal_at = _diagonal_flags(commands)
    speed = model.start_speed
    previous: Command | None = None
    breakdown: list[tuple[Command, float]] = []
    total = 0.0
    for index, command in enumerate(commands):
        following = commands[index + 1] if index + 1 < len(commands) else None
        exit_ = model.entry_speed(following) if command.op.is_straight else 0.0
        context = MotionContext(speed, exit_, previous, bool(diagonal_at[index]))
        t = duration(command, context, model)
        breakdown.append((command, t))
        total += t
        speed = model.exit_speed(command, speed, exit_)
        previous = command
    if speed > model.end_speed:
        stop = Command(Op.STOP)
        t = duration(stop, MotionContext(speed, 0.0, previous, bool(commands) and _ends_diagonal(commands)), model)
        breakdown.append((stop, t))
        commands.append(stop)
        total += t
    return ProgramTiming(total, tuple(breakdown), tuple(commands))


def _diagonal_flags(commands: Sequence[Command]) -> list[bool]:
    """Whether each command starts with a diagonal heading (from the heading changes)."""
    flags = []
    eighths = 0
    for command in commands:
        flags.append(eighths % 2 == 1)
        eighths += command.op.eighths
    return flags


def _ends_diagonal(commands: Sequence[Command]) -> bool:
    return sum(c.op.eighths for c in commands) % 2 == 1


# --------------------------------------------------------------------------- the plan

@dataclass(frozen=True)
class FastestPlan:
    """The fastest program from the start to a goal cell, its cells and its timing."""

    route: Route
    program: tuple[Command, ...]
    time_s: float
    breakdown: tuple[tuple[Command, float], ...]
    profile: str
    timing: str


def plan_fastest(maze: Maze, model: TimingModel, profile: str | Profile = "pivot") -> FastestPlan:
    """The exact minimum-time program from the start (at its centre, facing
    ``maze.start_heading``, at ``model.start_speed``) to the centre of any goal cell, using
    only the profile's commands and known-open walls (unknown walls count as walls)."""
    profile = get_profile(profile)
    for op in profile.smooth_turns:
        model.turn(turn_kind(op) or "")  # raises when the model lacks a turn the profile uses
    graph = _build_graph(maze.known(), model, profile)
    return graph.solve()


def fastest_on_route(maze: Maze, route: Route, model: TimingModel, profile: str | Profile = "pivot"
                     ) -> FastestPlan:
    """The fastest run of a given route: the planner on a maze whose only open walls are
    the ones the route passes (how fast the BFS route can be run with the profile)."""
    h = np.ones((maze.height + 1, maze.width), np.uint8)
    v = np.ones((maze.height, maze.width + 1), np.uint8)
    for a, b in zip(route.cells, route.cells[1:]):
        if a[0] == b[0]:
            h[max(a[1], b[1]), a[0]] = WallState.OPEN
        else:
            v[a[1], max(a[0], b[0])] = WallState.OPEN
    corridor = Maze.from_arrays(h, v, start=maze.start, goals=maze.goals,
                                start_heading=route.start_heading)
    return plan_fastest(corridor, model, profile)


# --------------------------------------------------------------------------- the graph

_PAD = 3


_KMAX = 2 * 64 + 2  # longest straight in the largest maze, in cells or diagonal segments


@lru_cache(maxsize=256)
def _straight_table(model: TimingModel, op: Op, entry: float, exit_: float
                    ) -> tuple[np.ndarray, tuple[float | None, ...]]:
    """Best time of a straight of k = 0.._KMAX counts and the cruise speed to ask for."""
    kmax = _KMAX
    times = np.full(kmax + 1, np.inf)
    speeds: list[float | None] = [None] * (kmax + 1)
    diag = op == Op.DIAGONAL
    top = model.straight(op).top_speed
    for k in range(1, kmax + 1):
        for v in reversed(model.cruise_speeds(op)):  # ties go to the fastest (default) speed
            ask = None if v is None or min(v, top) == top else v
            t = try_duration(Command(op, k, ask), MotionContext(entry, exit_, None, diag), model)
            if t < times[k]:
                times[k] = t
                speeds[k] = ask
    return times, tuple(speeds)


def _first_run(open_: np.ndarray) -> np.ndarray:
    """For each i along axis 1, how many consecutive True start at i (i, i+1, ...)."""
    n = open_.shape[1]
    idx = np.arange(n, dtype=np.int16)
    nxt = np.minimum.accumulate(np.where(open_, np.int16(n), idx)[:, ::-1], axis=1)[:, ::-1]
    return nxt - idx[None, :]


@lru_cache(maxsize=16)
def _diagonal_lines(gx: int, gy: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Index arrays reading the lattice's wall-midpoint diagonals in order of x: NE lines
    (x - y odd) and SE lines (x + y odd) as (lines, gx) flat indices, -1 outside, and the
    mask of real entries."""
    xs = np.arange(gx)
    ne_k = np.arange(-(gy - 1), gx)
    ne_k = ne_k[ne_k % 2 != 0][:, None]               # x - y = k
    ne_y = xs[None, :] - ne_k
    ne = np.where((ne_y >= 0) & (ne_y < gy), xs[None, :] * gy + ne_y, -1)
    se_k = np.arange(1, gx + gy - 1, 2)[:, None]      # x + y = k
    se_y = se_k - xs[None, :]
    se = np.where((se_y >= 0) & (se_y < gy), xs[None, :] * gy + se_y, -1)
    return ne, ne >= 0, se, se >= 0


def _straight_runs(maze: Maze, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far straights can run. ``along[d // 2]``: cells ahead of each cell centre for
    heading d = N, E, S, W; ``diagonal[(d - 1) // 2]``: open wall midpoints ahead of each
    wall midpoint for d = NE, SE, SW, NW. Both (4, gx * gy) over the lattice, flat."""
    gx, gy = grid.shape
    w, h = maze.width, maze.height
    cols = (maze.horizontal_array() == WallState.OPEN).T    # (w, h+1): wall south of (x, y)
    rows = maze.vertical_array() == WallState.OPEN           # (h, w+1): wall west of (x, y)
    along = np.zeros((4, gx, gy), np.int64)
    along[0, 1::2, 1::2] = _first_run(cols[:, 1:])
    along[1, 1::2, 1::2] = _first_run(rows[:, 1:]).T
    along[2, 1::2, 1::2] = _first_run(cols[:, :h][:, ::-1])[:, ::-1]
    along[3, 1::2, 1::2] = _first_run(rows[:, :w][:, ::-1])[:, ::-1].T
    diagonal = np.zeros((4, gx * gy), np.int64)
    ne, ne_ok, se, se_ok = _diagonal_lines(gx, gy)
    flat = np.append(grid.ravel(), False)
    for lines, ok, forward_slot, backward_slot in ((ne, ne_ok, 0, 2), (se, se_ok, 1, 3)):
        values = flat[lines]
        ahead = np.zeros(values.shape, np.int64)
        ahead[:, :-1] = _first_run(values)[:, 1:]
        diagonal[forward_slot, lines[ok]] = ahead[ok]
        ahead[:, :-1] = 0
        ahead[:, 1:] = _first_run(values[:, ::-1])[:, ::-1][:, :-1]
        diagonal[backward_slot, lines[ok]] = ahead[ok]
    return along.reshape(4, gx * gy), diagonal


class _Graph:
    """The state graph of one (maze, model, profile) and its solution."""

    def __init__(self, maze: Maze, model: TimingModel, profile: Profile) -> None:
        self.maze, self.model, self.profile = maze, model, profile
        self.gx, self.gy = 2 * maze.width + 1, 2 * maze.height + 1
        self.full_to_compact, self.compact_to_full = _compact_index(self.gx, self.gy)
        self.nodes = len(self.compact_to_full)  # states per layer
        self.src: list[np.ndarray] = []
        self.dst: list[np.ndarray] = []
        self.weight: list[np.ndarray] = []
        self.layers: dict[tuple[int, float], int] = {}
        self.terminal: list[np.ndarray] = []
        self.collapsed = False
        self.layer_keys: dict[int, tuple[int, float]] = {}
        self.start_layer: tuple[int, float] = (0, 0.0)

    def layer(self, after_straight: int, speed: float) -> int:
        key = (after_straight, speed)
        if key not in self.layers:
            self.layers[key] = len(self.layers)
        return self.layers[key]

    def add(self, src: np.ndarray, dst: np.ndarray, weight: np.ndarray | float) -> None:
        if len(src):
            self.src.append(src)
            self.dst.append(dst)
            self.weight.append(weight if isinstance(weight, np.ndarray) else np.full(src.shape, weight))

    def solve(self) -> FastestPlan:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        maze, model = self.maze, self.model
        n = self.nodes * len(self.layers)
        start = self.layers[self.start_layer] * self.nodes + self.node(*start_pose(maze))
        src = np.concatenate(self.src) if self.src else np.zeros(0, np.int64)
        dst = np.concatenate(self.dst) if self.dst else np.zeros(0, np.int64)
        weight = np.concatenate(self.weight) if self.weight else np.zeros(0)
        coo = coo_matrix((weight, (src, dst)), shape=(n, n))
        coo.has_canonical_format = True  # no duplicate edges by construction: skip summing them
        dist, pred, _ = dijkstra(coo.tocsr(), directed=True, indices=start,
                                 return_predecessors=True, min_only=True)
        terminal = np.concatenate(self.terminal)
        best = int(terminal[np.argmin(dist[terminal])]) if len(terminal) else -1
        if best < 0 or not np.isfinite(dist[best]):
            raise NoRouteError(f"no route from start {maze.start} to the goal {sorted(maze.goals)} "
                               f"with the {self.profile.name} profile")
        path = [best]
        while path[-1] != start:
            path.append(int(pred[path[-1]]))
        path.reverse()
        steps = np.diff(dist[path]) if len(path) > 1 else np.zeros(0)
        breakdown = self.commands(path, steps.tolist())
        program = tuple(command for command, _ in breakdown)
        merged = merge_straights(program) if self.collapsed else program
        if merged != program or (program and program[-1].op.is_straight is False
                                 and model.exit_speed(program[-1], 0.0, 0.0) > model.end_speed):
            timing = time_program(merged, model)  # rare: re-time what changed
            breakdown, program, total = list(timing.breakdown), timing.program, timing.time_s
        else:
            total = 0.0
            for _, t in breakdown:  # the order and the numbers time_program uses
                total += t
        if not math.isclose(total, float(dist[best]), rel_tol=1e-9, abs_tol=1e-9):
            raise TimingModelError(f"internal: planned {dist[best]} s but the program times {total} s")
        return FastestPlan(_route_unchecked(_walk_points(program, start_pose(maze)), maze.start_heading),
                           program, total, tuple(breakdown), self.profile.name, model.name)

    def node(self, x: int, y: int, d: int) -> int:
        """The compact id of a pose (within a layer)."""
        return int(self.full_to_compact[(x * self.gy + y) * 8 + d])

    def unpack(self, state: int) -> tuple[Pose, tuple[int, float]]:
        layer, node = divmod(state, self.nodes)
        p, d = divmod(int(self.compact_to_full[node]), 8)
        x, y = divmod(p, self.gy)
        return (x, y, d), self.layer_keys[layer]

    def commands(self, states: Sequence[int], steps: Sequence[float]) -> list[tuple[Command, float]]:
        """Recover the command of each step of the state path (by pose and weight)."""
        self.layer_keys = {v: k for k, v in self.layers.items()}
        layer, node = np.divmod(np.asarray(states, np.int64), self.nodes)
        point, heading = np.divmod(self.compact_to_full[node], 8)
        xs, ys = np.divmod(point, self.gy)
        keys = [self.layer_keys[i] for i in layer.tolist()]
        poses = list(zip(zip(xs.tolist(), ys.tolist(), heading.tolist()), keys))
        return [self.edge_command(pa, la, pb, lb, step)
                for (pa, la), (pb, lb), step in zip(poses, poses[1:], steps)]

    def edge_command(self, pa: Pose, la: tuple[int, float], pb: Pose, lb: tuple[int, float],
                     step: float) -> tuple[Command, float]:
        """The command of one edge and its time, the same number the edge weighs."""
        model = self.model
        u = la[1]
        diag = pa[2] % 2 == 1
        if pa[2] == pb[2] and (pa[0], pa[1]) != (pb[0], pb[1]):
            op = Op.DIAGONAL if diag else Op.FORWARD
            k = max(abs(pb[0] - pa[0]), abs(pb[1] - pa[1])) // (1 if diag else 2)
            times, speeds = _straight_table(model, op, u, lb[1])
            return Command(op, k, speeds[k]), float(times[k])
        cls = "centre" if pa[0] % 2 == 1 and pa[1] % 2 == 1 else ("vwall" if pa[0] % 2 == 0 else "hwall")
        moves = _moves_by_end(self.profile.ops, cls, pa[2])
        best: tuple[float, Command] | None = None
        for op in moves.get((pb[0] - pa[0], pb[1] - pa[1], pb[2]), ()):
            command = Command(op)
            if model.exit_speed(command, u, 0.0) != lb[1]:
                continue
            t = _turn_weight(model, (op,), u, diag)
            if best is None or abs(t - step) < abs(best[0] - step):
                best = (t, command)
        if best is None:
            raise TimingModelError(f"internal: no command from {pa} to {pb}")
        return best[1], best[0]


@lru_cache(maxsize=256)
def _moves_by_end(ops: frozenset[Op], cls: str, d: int) -> dict[tuple[int, int, int], tuple[Op, ...]]:
    """The profile's non-straight ops from a pose of class ``cls`` heading ``d``, by where
    they end (displacement and heading)."""
    rx, ry = {"centre": (1, 1), "vwall": (2, 1), "hwall": (1, 2)}[cls]
    table: dict[tuple[int, int, int], tuple[Op, ...]] = {}
    for op in sorted(ops, key=lambda o: o.value):
        if op.is_straight:
            continue
        walk = command_steps(Command(op), (rx, ry, d))
        if walk is None:
            continue
        key = (sum(s[0] for s in walk[0]), sum(s[1] for s in walk[0]), walk[1])
        table[key] = table.get(key, ()) + (op,)
    return table


@lru_cache(maxsize=32)
def _turn_templates(ops: frozenset[Op], gy: int, py_: int) -> tuple:
    """Per start class: the distinct wall points the profile's turns from it cross (padded
    flat offsets), and per turn (op, start heading) which of them it needs, its end offset
    (flat, unpadded) and end heading. Maze-independent, so cached."""
    representative = {"centre": (1, 1), "vwall": (2, 1), "hwall": (1, 2)}
    turn_ops = sorted((op for op in ops if op.is_turn and not op.is_pivot), key=lambda o: o.value)
    result = []
    for cls, (rx, ry) in representative.items():
        checks: list[int] = []
        walks = []
        seen = set()
        for d in ((0, 2, 4, 6) if cls == "centre" else (1, 3, 5, 7)):
            for op in turn_ops:
                walk = command_steps(Command(op), (rx, ry, d))
                if walk is None:
                    continue
                key = (d, tuple(walk[0]), walk[1])
                if key in seen:
                    raise AssertionError(f"two turns share the walk of {op.value}")
                seen.add(key)
                x = y = 0
                need = []
                for dx, dy in walk[0]:
                    x, y = x + dx, y + dy
                    if (rx + x + ry + y) % 2 == 1:  # a wall midpoint; centres after an open wall are inside
                        offset = x * py_ + y
                        if offset not in checks:
                            checks.append(offset)
                        need.append(checks.index(offset))
                walks.append((op, d, need, x * gy + y, walk[1]))
        if not walks:
            continue
        need_mask = np.zeros((len(checks), len(walks)), np.float32)
        for i, (_, _, need, _, _) in enumerate(walks):
            need_mask[need, i] = 1.0
        result.append((cls, np.array(checks, np.int64), need_mask,
                       tuple(op for op, *_ in walks),
                       np.array([d for _, d, *_ in walks], np.int64),
                       np.array([end for *_, end, _ in walks], np.int64),
                       np.array([de for *_, de in walks], np.int64)))
    return tuple(result)


@lru_cache(maxsize=16)
def _compact_index(gx: int, gy: int) -> tuple[np.ndarray, np.ndarray]:
    """Lattice node ids (point * 8 + heading) of real states only: orthogonal headings at
    cell centres, diagonal ones on wall midpoints; the map to and from compact ids."""
    gridx, gridy = np.meshgrid(np.arange(gx), np.arange(gy), indexing="ij")
    xs, ys = gridx.ravel(), gridy.ravel()
    centre = (xs % 2 == 1) & (ys % 2 == 1)
    wall = (xs + ys) % 2 == 1
    d = np.arange(8)
    real = (centre[:, None] & (d[None, :] % 2 == 0)) | (wall[:, None] & (d[None, :] % 2 == 1))
    compact_to_full = np.flatnonzero(real.ravel())
    full_to_compact = np.full(gx * gy * 8, -1, np.int64)
    full_to_compact[compact_to_full] = np.arange(len(compact_to_full))
    return full_to_compact, compact_to_full


def _route_unchecked(points: Sequence[tuple[int, int]], start_heading: Heading) -> Route:
    """:func:`route_of` for a walk the planner made: its cells are neighbours by
    construction, so the Route is built without re-checking each step (a hot path)."""
    cells: list[Cell] = []
    for x, y in points:
        if x & y & 1:
            cell = ((x - 1) // 2, (y - 1) // 2)
            if not cells or cells[-1] != cell:
                cells.append(cell)
    route = object.__new__(Route)
    object.__setattr__(route, "cells", tuple(cells))
    object.__setattr__(route, "start_heading", start_heading)
    return route


def _walk_points(program: Iterable[Command], pose: Pose) -> list[tuple[int, int]]:
    """The lattice points of a program known to be a valid walk (no wall checks)."""
    x, y, d = pose
    points = [(x, y)]
    for command in program:
        if command.op == Op.FORWARD:
            dx, dy = DIRS[d]
            points.extend((x + j * dx, y + j * dy) for j in range(1, 2 * command.count + 1))
            x, y = points[-1]
            continue
        walk = command_steps(command, (x, y, d))
        if walk is None:
            raise InvalidMazeError(f"{command.text} cannot start at pose {(x, y, d)}")
        for dx, dy in walk[0]:
            x, y = x + dx, y + dy
            points.append((x, y))
        d = walk[1]
    return points


@lru_cache(maxsize=16)
def _lattice_classes(gx: int, gy: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Flat indices of cell centres, vertical and horizontal wall midpoints; padded offsets."""
    gridx, gridy = np.meshgrid(np.arange(gx), np.arange(gy), indexing="ij")
    xs, ys = gridx.ravel(), gridy.ravel()
    centre = np.flatnonzero((xs % 2 == 1) & (ys % 2 == 1))
    vwall = np.flatnonzero((xs % 2 == 0) & (ys % 2 == 1))
    hwall = np.flatnonzero((xs % 2 == 1) & (ys % 2 == 0))
    q_all = (xs + _PAD) * (gy + 2 * _PAD) + (ys + _PAD)
    return centre, vwall, hwall, q_all


@lru_cache(maxsize=256)
def _turn_weights(model: TimingModel, ops: tuple[Op, ...], u: float, diag: bool) -> np.ndarray:
    """Each op's time when entered at ``u``, as an array (read only)."""
    weights = np.array([_turn_weight(model, (op,), u, diag) for op in ops])
    weights.setflags(write=False)
    return weights


@lru_cache(maxsize=256)
def _turn_weight(model: TimingModel, ops: tuple[Op, ...], u: float, diag: bool) -> float:
    return min(try_duration(Command(op), MotionContext(u, 0.0, None, diag), model) for op in ops)


def _build_graph(maze: Maze, model: TimingModel, profile: Profile) -> _Graph:
    g = _Graph(maze, model, profile)
    gx, gy = g.gx, g.gy
    grid = lattice_open(maze)
    py_ = gy + 2 * _PAD
    pad = np.zeros((gx + 2 * _PAD, py_), bool)
    pad[_PAD:-_PAD, _PAD:-_PAD] = grid
    pad_flat = pad.ravel()
    grid_flat = grid.ravel()
    centre_all, vwall_all, hwall_all, q_all = _lattice_classes(gx, gy)
    classes = {"centre": centre_all, "vwall": vwall_all[grid_flat[vwall_all]],
               "hwall": hwall_all[grid_flat[hwall_all]]}
    wall_p = np.concatenate([classes["vwall"], classes["hwall"]])
    centre_p = centre_all

    ops = profile.ops
    turn_ops = list(profile.smooth_turns)
    pivots: list[Op] = [op for op in (Op.PIVOT_LEFT, Op.PIVOT_RIGHT, Op.PIVOT_AROUND) if op in ops]
    has_diag = Op.DIAGONAL in ops or any(turn_kind(op) in ("F45", "F135", "FV90") for op in turn_ops)
    turn_speed = {op: model.turn(turn_kind(op) or "").speed for op in turn_ops}
    speeds_used = set(turn_speed.values())
    collapsed = (not pivots and len(speeds_used) <= 1
                 and speeds_used <= {model.start_speed} and model.start_speed == model.end_speed)
    g.collapsed = collapsed
    goal_full = np.array([((2 * x + 1) * gy + 2 * y + 1) * 8 for x, y in maze.goals], np.int64)
    f2c = g.full_to_compact
    goal_states_along = f2c[(goal_full[:, None] + np.array([0, 2, 4, 6])[None, :]).ravel()]

    # layers: free states by speed, after-straight states by exit speed
    if collapsed:
        v = model.start_speed
        free_speeds = [v]
        after_speeds: list[float] = []
        g.start_layer = (0, v)
        g.layer(0, v)
    else:
        free_speeds = sorted({model.start_speed, 0.0} | speeds_used)
        after_speeds = sorted(speeds_used | ({0.0} if pivots else set()) | {model.end_speed})
        for s in free_speeds:
            g.layer(0, s)
        for s in after_speeds:
            g.layer(1, s)
        g.start_layer = (0, model.start_speed)
    nodes = g.nodes
    for (flag, s), layer in g.layers.items():
        if flag == 0 and s <= model.end_speed:
            g.terminal.append(layer * nodes + goal_states_along)
        if flag == 1 and s == model.end_speed:
            g.terminal.append(layer * nodes + goal_states_along)

    # ---- smooth turns: all walks from a start class at once
    if turn_ops:
        free_layers = [(g.layers[(0, u)], u) for u in free_speeds]
        for cls, checks, need_mask, walk_ops, d_start, end, d_end in _turn_templates(ops, gy, py_):
            points = classes[cls]
            if not len(points):
                continue
            closed = (~pad_flat[q_all[points][:, None] + checks[None, :]]).astype(np.float32)
            p_idx, w_idx = np.nonzero(closed @ need_mask == 0)  # no needed wall closed
            if not len(p_idx):
                continue
            p0 = points[p_idx]
            src_nodes = f2c[p0 * 8 + d_start[w_idx]]
            dst_nodes = f2c[(p0 + end[w_idx]) * 8 + d_end[w_idx]]
            diag = cls != "centre"
            v_out = [turn_speed[op] for op in walk_ops]
            if len(speeds_used) == 1:
                dst_layer = g.layers[(0, v_out[0])] * nodes + dst_nodes
            else:
                dst_layer = np.array([g.layers[(0, v)] for v in v_out], np.int64)[w_idx] * nodes + dst_nodes
            for src_layer, u in free_layers:
                weights = _turn_weights(model, walk_ops, u, diag)[w_idx]
                g.add(src_layer * nodes + src_nodes, dst_layer, weights)
            if not collapsed:
                after = np.array([g.layers.get((1, v), -1) for v in v_out], np.int64)[w_idx]
                keep = after >= 0
                weights = np.array([_turn_weight(model, (op,), v, diag)
                                    for op, v in zip(walk_ops, v_out)])[w_idx]
                g.add(after[keep] * nodes + src_nodes[keep], dst_layer[keep], weights[keep])

    # ---- pivots and STOP (at cell centres; STOP also on diagonals)
    if not collapsed:
        rest = g.layers[(0, 0.0)]
        for d in (0, 2, 4, 6):
            for op in pivots:
                d_end = (d + op.eighths) % 8
                sources = [(g.layers[(0, u)], u) for u in free_speeds]
                if (1, 0.0) in g.layers:
                    sources.append((g.layers[(1, 0.0)], 0.0))
                for src_layer, u in sources:
                    w = _turn_weight(model, (op,), u, False)
                    g.add(src_layer * nodes + f2c[centre_p * 8 + d], rest * nodes + f2c[centre_p * 8 + d_end], w)
        for d in range(8):
            if d % 2 == 1 and not has_diag:
                continue
            points = centre_p if d % 2 == 0 else wall_p
            for u in free_speeds:
                if u > 0:
                    w = _turn_weight(model, (Op.STOP,), u, d % 2 == 1)
                    here = f2c[points * 8 + d]
                    g.add(g.layers[(0, u)] * nodes + here, rest * nodes + here, w)

    # ---- straights: all headings of a kind at once
    along_runs, diagonal_runs = _straight_runs(maze, grid)
    straight_ops: list[Op] = [Op.FORWARD] + ([Op.DIAGONAL] if Op.DIAGONAL in ops else [])
    for op in straight_ops:
        diag = op == Op.DIAGONAL
        points = wall_p if diag else centre_p
        headings = np.array((1, 3, 5, 7) if diag else (0, 2, 4, 6), np.int64)
        counts = (diagonal_runs if diag else along_runs)[:, points].ravel()
        have = np.flatnonzero(counts)
        if not len(have):
            continue
        counts = counts[have]
        heading = headings[have // len(points)]
        starts = points[have % len(points)]
        total = int(counts.sum())
        rep = np.repeat(np.arange(len(have)), counts)
        k = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts) + 1
        dirs = np.array(DIRS, np.int64)
        step = (dirs[:, 0] * gy + dirs[:, 1]) * (1 if diag else 2)
        d_rep = heading[rep]
        start_rep = starts[rep]
        src_nodes = f2c[start_rep * 8 + d_rep]
        dst_nodes = f2c[(start_rep + k * step[d_rep]) * 8 + d_rep]
        if collapsed:
            v = model.start_speed
            times, _ = _straight_table(model, op, v, v)
            layer = g.layers[(0, v)] * nodes
            g.add(layer + src_nodes, layer + dst_nodes, times[k])
            continue
        for u in free_speeds:
            for w_exit in after_speeds:
                times, _ = _straight_table(model, op, u, w_exit)
                weights = times[k]
                fine = np.isfinite(weights)
                if fine.any():
                    g.add(g.layers[(0, u)] * nodes + src_nodes[fine],
                          g.layers[(1, w_exit)] * nodes + dst_nodes[fine], weights[fine])
    return g
