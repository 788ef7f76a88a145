"""The exact fastest-time planner.

Geometry is :mod:`planner.maze.lattice` (a walk of half steps per command), the time of a
program :mod:`planner.timing.program`.

The planner is Dijkstra over states (pose, speed, whether a straight just ended) whose
edges are single commands weighted by the same :func:`planner.timing.duration` that
:func:`time_program` uses, so ``time_program(plan.program) == plan.time_s`` exactly.
A straight's exit speed is the entry speed of the command after it, which the state
carries; programs never put two straights in a row, and STOP only where the mouse moves.
Where every turn of the profile runs at the run's start and end speed and there are no
pivots (kerikun11's model), the speed layers collapse into one: stopping can only lose
time there, and a straight split in two is never faster than the whole one. As some
fastest program never runs two straights in a row, straights are only added from states
another command (or the start) enters to states another command leaves (or goals).
The search is :mod:`planner.route.kernel`, compiled with numba: Dijkstra over this graph without
building it (each settled state generates its commands from maze-independent tables cached
per model and profile). Where numba is missing, or ``MICROMOUSE_PLANNER=scipy``, the graph
is built with numpy and searched with scipy's C Dijkstra (:func:`_build_graph`).
``tests/test_fastest`` proves the planner exact against a brute force over programs on small
mazes, and the two searches equal.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable, NamedTuple, Sequence

import numpy as np

from planner.commands import Command, Op, count_turns, merge_straights, turn_degrees, turn_kind
from planner.errors import InvalidMazeError, NoRouteError, TimingModelError
from planner.maze.lattice import DIRS, Pose, command_steps, lattice_open, start_pose, trace
from planner.route.model import Route, route_of
from planner.maze import Cell, Heading, Maze, WallState
from planner.words import cell_text, cells_text
from planner.timing.profiles import Profile, get_profile
from planner.timing.program import ProgramTiming, time_program
from planner.timing import MotionContext, TimingModel, try_duration

__all__ = ["FastestPlan", "fastest_on_route", "plan_fastest"]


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

    @property
    def turns(self) -> int:
        """The program's turns (:func:`planner.commands.count_turns`), not the zig-zag of
        the cells a diagonal passes."""
        return count_turns(self.program)

    @property
    def turn_degrees(self) -> int:
        """The program's total absolute heading change, in degrees."""
        return turn_degrees(self.program)


def plan_fastest(maze: Maze, model: TimingModel, profile: str | Profile = "pivot") -> FastestPlan:
    """The exact minimum-time program from the start (at its centre, facing
    ``maze.start_heading``, at ``model.start_speed``) to the centre of any goal cell, using
    only the profile's commands and known-open walls (unknown walls count as walls)."""
    profile = get_profile(profile)
    _check_turns(model, profile)
    maze = maze.known()
    if _use_kernel():
        return _solve_compiled(maze, model, profile)
    return _build_graph(maze, model, profile).solve()


def _use_kernel() -> bool:
    """Whether to search with the compiled kernel (:mod:`planner.route.kernel`): where numba is
    installed and ``MICROMOUSE_PLANNER`` is not ``scipy`` (the graph built with numpy and
    searched by scipy, kept as the reference the kernel is tested against)."""
    global _KERNEL
    if _KERNEL is None:
        if os.environ.get("MICROMOUSE_PLANNER", "") == "scipy":
            return False
        try:
            import planner.route.kernel  # noqa: F401  (numba: about a second, once per process)
        except (ImportError, RuntimeError, OSError):
            # no numba, or no writable place for its cache (numba refuses cache=True then):
            # the scipy search gives the same plans, only slower
            _KERNEL = False
        else:
            _KERNEL = True
    return _KERNEL


_KERNEL: bool | None = None


def compile_kernel() -> bool:
    """Compile (or load from numba's disk cache) the planner's kernel now, by planning a
    tiny maze; False where numba is not installed (the planner then uses scipy)."""
    if not _use_kernel():
        return False
    from planner.timing import load_timing

    plan_fastest(Maze.empty(2, 2, goals=[(1, 1)]), load_timing("kerikun-halfsize"), "diagonal")
    return True


@lru_cache(maxsize=64)
def _has_diagonal(ops: frozenset[Op]) -> bool:
    """Whether a profile's commands can reach diagonal poses."""
    return Op.DIAGONAL in ops or any(turn_kind(op) in ("F45", "F135", "FV90") for op in ops)


@lru_cache(maxsize=64)
def _smooth_turns(profile: Profile) -> tuple[Op, ...]:
    """``profile.smooth_turns``, computed once per profile (it scans every Op)."""
    return profile.smooth_turns


@lru_cache(maxsize=256)
def _check_turns(model: TimingModel, profile: Profile) -> None:
    """Raise when the model lacks a turn the profile uses (a pass is cached, a raise not)."""
    for op in _smooth_turns(profile):
        model.turn(turn_kind(op) or "")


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


@lru_cache(maxsize=16)
def _straight_starts(gx: int, gy: int, diagonal: bool
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where straights start, in the order of :func:`_straight_runs`'s counts (``along``
    flat, then ``diagonal`` flat when the profile can go diagonal): the full and compact
    node id of each start state, the full-id step per count (a cell, or a diagonal
    segment) and the op's offset into :func:`_straight_times`. Maze-independent."""
    full_to_compact, _ = _compact_index(gx, gy, diagonal)
    centre, vwall, hwall, _ = _lattice_classes(gx, gy)
    dirs = np.array(DIRS, np.int64)
    parts = [(centre, (0, 2, 4, 6), 2, 0)]
    if diagonal:
        parts.append((np.concatenate([vwall, hwall]), (1, 3, 5, 7), 1, _KMAX + 1))
    first, step, base = [], [], []
    for points, headings, half_steps, offset in parts:
        for d in headings:
            first.append(points * 8 + d)
            step.append(np.full(len(points), (dirs[d, 0] * gy + dirs[d, 1]) * half_steps * 8))
            base.append(np.full(len(points), offset))
    first_all = np.concatenate(first)
    result = (first_all, full_to_compact[first_all], np.concatenate(step), np.concatenate(base))
    for array in result:
        array.setflags(write=False)
    return result


@lru_cache(maxsize=256)
def _straight_times(model: TimingModel, entry: float, exit_: float) -> np.ndarray:
    """:func:`_straight_table`'s times for FORWARD then DIAGONAL, one array (read only)."""
    times = np.concatenate([_straight_table(model, Op.FORWARD, entry, exit_)[0],
                            _straight_table(model, Op.DIAGONAL, entry, exit_)[0]])
    times.setflags(write=False)
    return times


@lru_cache(maxsize=4096)
def _straight_command(model: TimingModel, op: Op, entry: float, exit_: float, k: int
                      ) -> tuple[Command, float]:
    """The straight of ``k`` counts as the graph weighs it: its command (cruise speed
    asked) and time, from :func:`_straight_table`."""
    times, speeds = _straight_table(model, op, entry, exit_)
    return Command(op, k, speeds[k]), float(times[k])


@lru_cache(maxsize=16)
def _run_lines(gx: int, gy: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lattice read as lines for :func:`_straight_runs`, maze-independent so cached.

    ``lines``: every line of lattice points in walking order, for all eight headings
    (columns and rows through the cell centres; the wall-midpoint diagonals), as flat
    indices laid end to end, each followed by ``gx * gy`` (read as closed). ``along[d // 2,
    i]``: where in ``lines`` the point ahead of cell centre i (in lattice order) is for
    heading d = N, E, S, W; ``diagonal[(d - 1) // 2, i]`` the same for wall midpoint i
    (vertical ones then horizontal ones, in lattice order) and d = NE, SE, SW, NW."""
    centre, vwall, hwall, _ = _lattice_classes(gx, gy)
    walls = np.concatenate([vwall, hwall])
    lines: list[int] = []
    ahead: dict[tuple[int, int], int] = {}  # (heading, flat point) -> position ahead in lines

    def add(points: list[tuple[int, int]], d: int) -> None:
        for i, (x, y) in enumerate(points):
            ahead[(d, x * gy + y)] = len(lines) + i + 1
        lines.extend(x * gy + y for x, y in points)
        lines.append(gx * gy)

    for x in range(1, gx, 2):
        column = [(x, y) for y in range(gy)]
        add(column, 0)
        add(column[::-1], 4)
    for y in range(1, gy, 2):
        row = [(x, y) for x in range(gx)]
        add(row, 2)
        add(row[::-1], 6)
    for k in range(-(gy - 1), gx):
        if k % 2:  # x - y = k: a north-east line through wall midpoints
            line = [(x, x - k) for x in range(gx) if 0 <= x - k < gy]
            add(line, 1)
            add(line[::-1], 5)
    for k in range(1, gx + gy - 1, 2):  # x + y = k: a south-east line
        line = [(x, k - x) for x in range(gx) if 0 <= k - x < gy]
        add(line, 3)
        add(line[::-1], 7)

    def picks(headings: tuple[int, ...], points: np.ndarray) -> np.ndarray:
        return np.array([[ahead[(d, p)] for p in points.tolist()] for d in headings], np.int64)

    result = (np.array(lines, np.int64), picks((0, 2, 4, 6), centre), picks((1, 3, 5, 7), walls))
    for array in result:
        array.setflags(write=False)
    return result


def _straight_runs(grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far straights can run. ``along[d // 2, i]``: cells ahead of cell centre i (in
    lattice order) for heading d = N, E, S, W; ``diagonal[(d - 1) // 2, i]``: open wall
    midpoints ahead of wall midpoint i (vertical ones then horizontal ones) for d = NE,
    SE, SW, NW. One pass over every line of the lattice at once: the run from a position
    is the distance to the next closed point, found by a reversed minimum scan."""
    gx, gy = grid.shape
    lines, along, diagonal = _run_lines(gx, gy)
    n = len(lines)
    position = np.arange(n, dtype=np.int32)
    open_ = np.append(grid.ravel(), False)[lines]
    next_closed = np.minimum.accumulate(np.where(open_, np.int32(n), position)[::-1])[::-1]
    # along a column or row the points ahead alternate wall, centre (always open): a cell
    # is reachable for every two open points
    return (next_closed[along] - along) // 2, next_closed[diagonal] - diagonal


class _Graph:
    """The state graph of one (maze, model, profile) and its solution."""

    def __init__(self, maze: Maze, model: TimingModel, profile: Profile) -> None:
        self.maze, self.model, self.profile = maze, model, profile
        self.gx, self.gy = 2 * maze.width + 1, 2 * maze.height + 1
        self.full_to_compact, self.compact_to_full = _compact_index(self.gx, self.gy,
                                                                    _has_diagonal(profile.ops))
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
        terminal = np.concatenate(self.terminal)
        coo = coo_matrix((weight, (src, dst)), shape=(n, n))
        coo.has_canonical_format = True  # no duplicate edges by construction: skip summing them
        dist, pred, _ = dijkstra(coo.tocsr(), directed=True, indices=start,
                                 return_predecessors=True, min_only=True)
        best = int(terminal[np.argmin(dist[terminal])]) if len(terminal) else -1
        if best < 0 or not np.isfinite(dist[best]):
            raise NoRouteError(f"no route from start {cell_text(maze.start)} to the goal {cells_text(maze.goals)} "
                               f"with the {self.profile.name} profile")
        back = memoryview(pred)  # plain ints per step, no numpy scalars
        path = [best]
        while path[-1] != start:
            path.append(back[path[-1]])
        path.reverse()
        steps = np.diff(dist[path]) if len(path) > 1 else np.zeros(0)
        breakdown, straights_in_a_row = self.commands(path, steps.tolist())
        return _finish(maze, model, self.profile, breakdown, straights_in_a_row, float(dist[best]))

    def node(self, x: int, y: int, d: int) -> int:
        """The compact id of a pose (within a layer)."""
        return int(self.full_to_compact[(x * self.gy + y) * 8 + d])

    def unpack(self, state: int) -> tuple[Pose, tuple[int, float]]:
        layer, node = divmod(state, self.nodes)
        p, d = divmod(int(self.compact_to_full[node]), 8)
        x, y = divmod(p, self.gy)
        return (x, y, d), self.layer_keys[layer]

    def commands(self, states: Sequence[int], steps: Sequence[float]
                 ) -> tuple[list[tuple[Command, float]], bool]:
        """Recover the command of each step of the state path (by pose and weight), and
        whether two straights follow each other (only possible in the collapsed graph, on
        a tie; :meth:`solve` merges them)."""
        self.layer_keys = {v: k for k, v in self.layers.items()}
        layer, node = np.divmod(np.asarray(states, np.int64), self.nodes)
        point, heading = np.divmod(self.compact_to_full[node], 8)
        xs, ys = np.divmod(point, self.gy)
        keys = [self.layer_keys[i] for i in layer.tolist()]
        poses = list(zip(xs.tolist(), ys.tolist(), heading.tolist()))
        model = self.model
        out: list[tuple[Command, float]] = []
        in_a_row = was_straight = False
        for i, step in enumerate(steps):
            pa, pb = poses[i], poses[i + 1]
            if pa[2] == pb[2] and (pa[0] != pb[0] or pa[1] != pb[1]):  # a straight
                diag = pa[2] & 1
                k = max(abs(pb[0] - pa[0]), abs(pb[1] - pa[1])) // (1 if diag else 2)
                out.append(_straight_command(model, Op.DIAGONAL if diag else Op.FORWARD,
                                             keys[i][1], keys[i + 1][1], k))
                in_a_row = in_a_row or was_straight
                was_straight = True
            else:
                out.append(self.edge_command(pa, keys[i], pb, keys[i + 1], step))
                was_straight = False
        return out, in_a_row

    def edge_command(self, pa: Pose, la: tuple[int, float], pb: Pose, lb: tuple[int, float],
                     step: float) -> tuple[Command, float]:
        """The command of one edge and its time, the same number the edge weighs."""
        model = self.model
        u = la[1]
        diag = pa[2] % 2 == 1
        if pa[2] == pb[2] and (pa[0], pa[1]) != (pb[0], pb[1]):
            op = Op.DIAGONAL if diag else Op.FORWARD
            k = max(abs(pb[0] - pa[0]), abs(pb[1] - pa[1])) // (1 if diag else 2)
            return _straight_command(model, op, u, lb[1], k)
        cls = "centre" if pa[0] % 2 == 1 and pa[1] % 2 == 1 else ("vwall" if pa[0] % 2 == 0 else "hwall")
        best: tuple[float, Command] | None = None
        for t, command in _turn_choices(model, self.profile.ops, cls, pa[2],
                                        (pb[0] - pa[0], pb[1] - pa[1], pb[2]), u, lb[1]):
            if best is None or abs(t - step) < abs(best[0] - step):
                best = (t, command)
        if best is None:
            raise TimingModelError(f"internal: no command from {pa} to {pb}")
        return best[1], best[0]


@lru_cache(maxsize=4096)
def _turn_choices(model: TimingModel, ops: frozenset[Op], cls: str, d: int,
                  end: tuple[int, int, int], u: float, v: float) -> tuple[tuple[float, Command], ...]:
    """The non-straight commands (and their times) that go from a pose of class ``cls``
    heading ``d``, entered at ``u``, to displacement and heading ``end`` at speed ``v``:
    the candidates for one turn edge of the graph."""
    diag = d % 2 == 1
    choices = []
    for op in _moves_by_end(ops, cls, d).get(end, ()):
        command = Command(op)
        if model.exit_speed(command, u, 0.0) == v:
            choices.append((_turn_weight(model, (op,), u, diag), command))
    return tuple(choices)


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
    (flat, unpadded), end heading and end displacement (x, y). Maze-independent, so cached."""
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
                walks.append((op, d, need, x * gy + y, walk[1], (x, y)))
        if not walks:
            continue
        need_mask = np.zeros((len(checks), len(walks)), np.float32)
        for i, (_, _, need, *_) in enumerate(walks):
            need_mask[need, i] = 1.0
        result.append((cls, np.array(checks, np.int64), need_mask,
                       tuple(op for op, *_ in walks),
                       np.array([d for _, d, *_ in walks], np.int64),
                       np.array([end for *_, end, _, _ in walks], np.int64),
                       np.array([de for *_, de, _ in walks], np.int64),
                       np.array([xy for *_, xy in walks], np.int64).reshape(-1, 2)))
    return tuple(result)


class _TurnCandidates(NamedTuple):
    """Every turn of one start class from every lattice point of that class, maze or not.

    ``probes[p, c]``: the padded lattice index of the c-th lattice point that some turn from
    point p must find open: the wall midpoints the turns cross, the start point itself for
    a wall-midpoint class, and each turn's end point (a cell centre on the lattice is
    always open, the padding never is: so no turn leaves the lattice through a gap in the
    boundary); ``need[c, w]``: 1 where walk w needs it. Candidate i (point-major,
    walk-minor) is walk ``edges[0, i]`` from compact node ``edges[1, i]`` to compact node
    ``edges[2, i]``; it is open in a maze when ``closed @ need`` is 0 for it."""

    cls: str
    walk_ops: tuple[Op, ...]
    probes: np.ndarray
    need: np.ndarray
    edges: np.ndarray


@lru_cache(maxsize=32)
def _turn_candidates(ops: frozenset[Op], gx: int, gy: int) -> tuple[_TurnCandidates, ...]:
    """The profile's turns laid over the whole lattice, per start class (see
    :class:`_TurnCandidates`). All the index arithmetic is maze-independent, so it is done
    once per profile and lattice size; a maze then only picks the open candidates."""
    py_ = gy + 2 * _PAD
    full_to_compact, _ = _compact_index(gx, gy, _has_diagonal(ops))
    centre, vwall, hwall, q_all = _lattice_classes(gx, gy)
    points_of = {"centre": centre, "vwall": vwall, "hwall": hwall}
    result = []
    for cls, checks, need_mask, walk_ops, d_start, _, d_end, shift in _turn_templates(ops, gy, py_):
        points = points_of[cls]
        n_walks = len(walk_ops)
        columns = checks.tolist()
        rows = [need_mask]
        if cls != "centre":  # a turn from a wall midpoint needs that wall open too
            columns.append(0)
            rows.append(np.ones((1, n_walks), np.float32))
        ends = (shift[:, 0] * py_ + shift[:, 1]).tolist()
        end_columns = [e for e in dict.fromkeys(ends) if e not in columns]
        end_need = np.zeros((len(end_columns), n_walks), np.float32)
        for w, e in enumerate(ends):
            if e in end_columns:
                end_need[end_columns.index(e), w] = 1.0
        need = np.vstack(rows + [end_need])
        index = q_all[points][:, None] + np.array(columns + end_columns, np.int64)[None, :]
        walk = np.tile(np.arange(n_walks), len(points))
        p0 = np.repeat(points, n_walks)
        # end point by coordinates (a flat offset would wrap round the lattice's edge)
        ex, ey = np.divmod(p0, gy)
        ex, ey = ex + shift[walk, 0], ey + shift[walk, 1]
        inside = (ex >= 0) & (ex < gx) & (ey >= 0) & (ey < gy)
        src = full_to_compact[p0 * 8 + d_start[walk]]
        dst = np.where(inside, full_to_compact[np.where(inside, ex * gy + ey, 0) * 8 + d_end[walk]], 0)
        edges = np.stack([walk, src, dst]).astype(np.int32)
        for array in (index, need, edges):
            array.setflags(write=False)
        result.append(_TurnCandidates(cls, walk_ops, index, need, edges))
    return tuple(result)


@lru_cache(maxsize=16)
def _pivot_moves(gx: int, gy: int, diagonal: bool, pivots: tuple[Op, ...]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pivot from every cell-centre state (they need no open wall): compact source
    and destination nodes within a layer, and the index of the op in ``pivots``."""
    full_to_compact, _ = _compact_index(gx, gy, diagonal)
    centre, *_ = _lattice_classes(gx, gy)
    src, dst, index = [], [], []
    for i, op in enumerate(pivots):
        for d in (0, 2, 4, 6):
            src.append(full_to_compact[centre * 8 + d])
            dst.append(full_to_compact[centre * 8 + (d + op.eighths) % 8])
            index.append(np.full(len(centre), i))
    result = (np.concatenate(src), np.concatenate(dst), np.concatenate(index))
    for array in result:
        array.setflags(write=False)
    return result


@lru_cache(maxsize=16)
def _compact_index(gx: int, gy: int, diagonal: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Lattice node ids (point * 8 + heading) of real states only: orthogonal headings at
    cell centres, diagonal ones on wall midpoints (only where the profile can go diagonal:
    a third of the states, and the search's setup time grows with them); the map to and
    from compact ids (-1: no such state)."""
    gridx, gridy = np.meshgrid(np.arange(gx), np.arange(gy), indexing="ij")
    xs, ys = gridx.ravel(), gridy.ravel()
    centre = (xs % 2 == 1) & (ys % 2 == 1)
    wall = ((xs + ys) % 2 == 1) & diagonal
    d = np.arange(8)
    real = (centre[:, None] & (d[None, :] % 2 == 0)) | (wall[:, None] & (d[None, :] % 2 == 1))
    compact_to_full = np.flatnonzero(real.ravel())
    full_to_compact = np.full(gx * gy * 8, -1, np.int32)  # int32: what scipy's CSR keeps
    full_to_compact[compact_to_full] = np.arange(len(compact_to_full))
    return full_to_compact, compact_to_full


@lru_cache(maxsize=4096)
def _command_centres(command: Command, px: int, py: int, d: int
                     ) -> tuple[tuple[tuple[int, int], ...], int, int, int]:
    """The cell centres ``command`` passes from a pose of parity (px, py) heading ``d``, as
    lattice offsets from its start, and its end offset and heading (``command_steps`` only
    depends on the parity of the start, so this is cached per command and start class)."""
    walk = command_steps(command, (px, py, d))
    if walk is None:
        raise InvalidMazeError(f"{command.text} cannot start at pose {(px, py, d)}")
    centres = []
    x = y = 0
    for dx, dy in walk[0]:
        x, y = x + dx, y + dy
        if (px + x) & (py + y) & 1:
            centres.append((x, y))
    return tuple(centres), x, y, walk[1]


def _route_of_program(program: Iterable[Command], pose: Pose, start_heading: Heading) -> Route:
    """:func:`route_of` (:func:`trace`'s points) for a program the planner made: a valid walk
    by construction, so neither walls nor neighbouring cells are re-checked (a hot path)."""
    x, y, d = pose
    cells: list[Cell] = [((x - 1) // 2, (y - 1) // 2)]  # the start pose is a cell centre
    for command in program:
        centres, ex, ey, d = _command_centres(command, x & 1, y & 1, d)
        for ox, oy in centres:
            cell = ((x + ox - 1) // 2, (y + oy - 1) // 2)
            if cell != cells[-1]:
                cells.append(cell)
        x, y = x + ex, y + ey
    route = object.__new__(Route)
    object.__setattr__(route, "cells", tuple(cells))
    object.__setattr__(route, "start_heading", start_heading)
    return route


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
    """The state graph: turn, pivot and STOP edges first, then the straights between them.
    Everything that does not depend on the walls (candidate turns, lattice lines, where
    straights start) comes from caches keyed by profile and lattice size; per maze there
    are only whole-array gathers, one small matrix product per turn class and one run
    scan."""
    g = _Graph(maze, model, profile)
    gx, gy = g.gx, g.gy
    grid = lattice_open(maze)
    py_ = gy + 2 * _PAD
    pad = np.zeros((gx + 2 * _PAD, py_), bool)
    pad[_PAD:-_PAD, _PAD:-_PAD] = grid
    pad_flat = pad.ravel()
    centre_p, vwall_all, hwall_all, _ = _lattice_classes(gx, gy)
    walls_all = np.concatenate([vwall_all, hwall_all])
    wall_p = walls_all[grid.ravel()[walls_all]]  # the open wall midpoints

    ops = profile.ops
    turn_ops = list(_smooth_turns(profile))
    pivots: list[Op] = [op for op in (Op.PIVOT_LEFT, Op.PIVOT_RIGHT, Op.PIVOT_AROUND) if op in ops]
    has_diag = _has_diagonal(ops)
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
    start_x, start_y, start_d = start_pose(maze)
    start_node = g.node(start_x, start_y, start_d)
    # A free layer at a speed no turn runs at (the start speed, where it is no turn's) is
    # entered by no command (pivots and STOP enter the rest layer): only the start state is
    # in it, so only the start's commands are added from it.
    start_only = set() if collapsed else {u for u in free_speeds if u != 0.0 and u not in speeds_used}

    # ---- smooth turns: every open candidate of a start class at once
    if turn_ops:
        free_layers = [(g.layers[(0, u)], u) for u in free_speeds]
        closed = (~pad_flat).astype(np.float32)  # 1.0 at a closed lattice point
        for cand in _turn_candidates(ops, gx, gy):
            idx = np.flatnonzero(closed[cand.probes] @ cand.need == 0)  # no needed point closed
            if not len(idx):
                continue
            walk, src_nodes, dst_nodes = np.take(cand.edges, idx, axis=1)
            walk_ops = cand.walk_ops
            diag = cand.cls != "centre"
            if collapsed:  # one layer, layer 0
                g.add(src_nodes, dst_nodes, _turn_weights(model, walk_ops, model.start_speed, diag)[walk])
                continue
            v_out = [turn_speed[op] for op in walk_ops]
            if len(speeds_used) == 1:
                dst_layer = g.layers[(0, v_out[0])] * nodes + dst_nodes
            else:
                dst_layer = np.array([g.layers[(0, v)] for v in v_out], np.int64)[walk] * nodes + dst_nodes
            for src_layer, u in free_layers:
                weights = _turn_weights(model, walk_ops, u, diag)[walk]
                if u in start_only:
                    at = src_nodes == start_node
                    g.add(src_layer * nodes + src_nodes[at], dst_layer[at], weights[at])
                else:
                    g.add(src_layer * nodes + src_nodes, dst_layer, weights)
            after = np.array([g.layers.get((1, v), -1) for v in v_out], np.int64)[walk]
            keep = after >= 0
            weights = np.array([_turn_weight(model, (op,), v, diag)
                                for op, v in zip(walk_ops, v_out)])[walk]
            g.add(after[keep] * nodes + src_nodes[keep], dst_layer[keep], weights[keep])

    # ---- pivots and STOP (at cell centres; STOP also on diagonals)
    if not collapsed:
        rest = g.layers[(0, 0.0)]
        start_point = np.array([start_x * gy + start_y], np.int64)
        no_point = start_point[:0]

        def sources_at(u: float, d: int, points: np.ndarray) -> np.ndarray:
            """The points whose state heading ``d`` in free layer ``u`` may have commands."""
            return points if u not in start_only else (start_point if d == start_d else no_point)

        if pivots:
            pivot_src, pivot_dst, pivot_op = _pivot_moves(gx, gy, has_diag, tuple(pivots))
            sources = [(g.layers[(0, u)], u) for u in free_speeds]
            if (1, 0.0) in g.layers:
                sources.append((g.layers[(1, 0.0)], 0.0))
            for src_layer, u in sources:
                times = np.array([_turn_weight(model, (op,), u, False) for op in pivots])
                at = np.flatnonzero(pivot_src == start_node) if u in start_only else slice(None)
                g.add(src_layer * nodes + pivot_src[at], rest * nodes + pivot_dst[at], times[pivot_op[at]])
        for d in range(8):
            if d % 2 == 1 and not has_diag:
                continue
            for u in free_speeds:
                if u > 0:
                    w = _turn_weight(model, (Op.STOP,), u, d % 2 == 1)
                    here = f2c[sources_at(u, d, centre_p if d % 2 == 0 else wall_p) * 8 + d]
                    g.add(g.layers[(0, u)] * nodes + here, rest * nodes + here, w)

    # ---- straights: every run length from every start, all headings of a kind at once,
    # but only between two other commands (or from the start, or to a goal). That loses
    # nothing: programs never put two straights in a row (in the collapsed graph, where
    # they could, the merged straight is never slower), so a straight is useful only from
    # a state some other command enters and to a state some other command leaves.
    entered = np.zeros(nodes * len(g.layers), bool)
    leaves = np.zeros(nodes * len(g.layers), bool)
    for src, dst in zip(g.src, g.dst):
        leaves[src] = True
        entered[dst] = True
    entered[g.layers[g.start_layer] * nodes + start_node] = True
    for states in g.terminal:
        leaves[states] = True
    free_ids = np.array([g.layers[(0, u)] for u in free_speeds], np.int64)
    entered_any = np.any(entered.reshape(len(g.layers), nodes)[free_ids], axis=0)  # per node
    along_runs, diagonal_runs = _straight_runs(grid)
    counts = np.concatenate([along_runs.ravel(), diagonal_runs.ravel()] if Op.DIAGONAL in ops
                            else [along_runs.ravel()])  # (the diagonal starts come last)
    first, first_node, step, base = _straight_starts(gx, gy, has_diag)
    have = np.flatnonzero(counts)
    have = have[entered_any[first_node[have]]]  # runs no other command (or the start) leads to: none
    if len(have):
        counts = counts[have]
        # k = 1..count within each run, by one cumulative sum that restarts at each run
        k = np.ones(int(counts.sum()), np.int64)
        k[np.cumsum(counts[:-1])] = 1 - counts[:-1]
        k = np.cumsum(k)
        src_nodes = np.repeat(first_node[have], counts)
        dst_nodes = f2c[np.repeat(first[have], counts) + k * np.repeat(step[have], counts)]
        slot = np.repeat(base[have], counts) + k  # into _straight_times (FORWARD, then DIAGONAL)
        if collapsed:  # one layer, layer 0
            keep = np.flatnonzero(leaves[dst_nodes])
            times = _straight_times(model, model.start_speed, model.start_speed)
            g.add(src_nodes[keep], dst_nodes[keep], times[slot[keep]])
        else:
            for u in free_speeds:
                src_states = g.layers[(0, u)] * nodes + src_nodes
                here = np.flatnonzero(entered[src_states])  # few in a start-only layer
                src_u, dst_u, slot_u = src_states[here], dst_nodes[here], slot[here]
                for w_exit in after_speeds:
                    weights = _straight_times(model, u, w_exit)[slot_u]
                    dst_layer = g.layers[(1, w_exit)] * nodes + dst_u
                    keep = np.flatnonzero(np.isfinite(weights) & leaves[dst_layer])
                    g.add(src_u[keep], dst_layer[keep], weights[keep])
    return g


# --------------------------------------------------------------------------- the compiled search

class _KernelTables(NamedTuple):
    """Everything :func:`planner.route.kernel.search` needs that does not depend on the maze, for
    one (model, profile): the speed layers and every command's weight from each."""

    layers: tuple[tuple[int, float], ...]
    start_layer: int
    layer_terminal: np.ndarray
    layer_start_only: np.ndarray
    t_range: np.ndarray
    t_op: np.ndarray
    t_end: np.ndarray
    n_range: np.ndarray
    need: np.ndarray
    turn_w: np.ndarray
    turn_dst: np.ndarray
    piv_op: np.ndarray
    piv_turn: np.ndarray
    piv_w: np.ndarray
    rest: int
    stop_w: np.ndarray
    str_dst: np.ndarray
    str_w: np.ndarray
    str_op: np.ndarray
    diagonal_straights: bool


@lru_cache(maxsize=64)
def _kernel_tables(model: TimingModel, profile: Profile) -> _KernelTables:
    """The layers and weights of :func:`_build_graph`'s graph, as tables: free layers (0,
    speed) and after-straight layers (1, exit speed), or one layer where they collapse."""
    from planner.route.kernel import OPS

    op_index = {op: i for i, op in enumerate(OPS)}
    ops = profile.ops
    turn_ops = list(_smooth_turns(profile))
    pivots = [op for op in (Op.PIVOT_LEFT, Op.PIVOT_RIGHT, Op.PIVOT_AROUND) if op in ops]
    has_diag = _has_diagonal(ops)
    turn_speed = {op: model.turn(turn_kind(op) or "").speed for op in turn_ops}
    speeds_used = set(turn_speed.values())
    collapsed = (not pivots and len(speeds_used) <= 1
                 and speeds_used <= {model.start_speed} and model.start_speed == model.end_speed)
    if collapsed:
        layers: list[tuple[int, float]] = [(0, model.start_speed)]
        after_speeds: list[float] = []
    else:
        free_speeds = sorted({model.start_speed, 0.0} | speeds_used)
        after_speeds = sorted(speeds_used | ({0.0} if pivots else set()) | {model.end_speed})
        layers = [(0, s) for s in free_speeds] + [(1, s) for s in after_speeds]
    index = {key: i for i, key in enumerate(layers)}
    n_layers = len(layers)
    terminal = np.array([(flag == 0 and s <= model.end_speed) or (flag == 1 and s == model.end_speed)
                         for flag, s in layers], np.uint8)
    start_only = np.array([not collapsed and flag == 0 and s != 0.0 and s not in speeds_used
                           for flag, s in layers], np.uint8)

    # turn walks per start class and heading, and the lattice points each must find open
    t_range = np.zeros((24, 2), np.int64)
    t_op: list[int] = []
    t_end: list[tuple[int, int, int]] = []
    n_range: list[tuple[int, int]] = []
    need: list[tuple[int, int]] = []
    for cls, (rx, ry) in enumerate(((1, 1), (2, 1), (1, 2))):
        for d in range(8):
            t_range[cls * 8 + d, 0] = len(t_op)
            if (d % 2 == 0) == (cls == 0):
                for op in sorted(turn_ops, key=lambda o: o.value):
                    walk = command_steps(Command(op), (rx, ry, d))
                    if walk is None:
                        continue
                    first = len(need)
                    x = y = 0
                    for dx, dy in walk[0]:
                        x, y = x + dx, y + dy
                        need.append((x, y))
                    t_op.append(op_index[op])
                    t_end.append((x, y, walk[1]))
                    n_range.append((first, len(need)))
            t_range[cls * 8 + d, 1] = len(t_op)
    turn_w = np.full((len(OPS), n_layers, 2), np.inf)
    turn_dst = np.zeros((len(OPS), n_layers), np.int64)
    for op in turn_ops:
        o, v_out = op_index[op], turn_speed[op]
        for li, (flag, s) in enumerate(layers):
            if collapsed or flag == 0 or s == v_out:
                u = s if flag == 0 else v_out
                turn_dst[o, li] = 0 if collapsed else index[(0, v_out)]
                for diag in (0, 1):
                    turn_w[o, li, diag] = _turn_weight(model, (op,), u, bool(diag))
    piv_w = np.full((len(pivots), n_layers), np.inf)
    stop_w = np.full((n_layers, 2), np.inf)
    if not collapsed:
        for li, (flag, s) in enumerate(layers):
            if flag == 0 or s == 0.0:
                for i, op in enumerate(pivots):
                    piv_w[i, li] = _turn_weight(model, (op,), s, False)
            if flag == 0 and s > 0:
                for diag in (0, 1):
                    stop_w[li, diag] = _turn_weight(model, (Op.STOP,), s, bool(diag))
    width = max(1, len(after_speeds))
    str_dst = np.full((n_layers, width), -1, np.int64)
    str_w = np.full((n_layers, width, 2, _KMAX + 1), np.inf)
    for li, (flag, s) in enumerate(layers):
        if flag != 0:
            continue
        exits = [(0, s)] if collapsed else [(index[(1, w)], w) for w in after_speeds]
        for j, (dst, w) in enumerate(exits):
            str_dst[li, j] = dst
            str_w[li, j, 0] = _straight_table(model, Op.FORWARD, s, w)[0]
            str_w[li, j, 1] = _straight_table(model, Op.DIAGONAL, s, w)[0]
    tables = _KernelTables(
        tuple(layers), index[(0, model.start_speed)], terminal, start_only, t_range,
        np.array(t_op, np.int64), np.array(t_end, np.int64).reshape(-1, 3),
        np.array(n_range, np.int64).reshape(-1, 2), np.array(need, np.int64).reshape(-1, 2),
        turn_w, turn_dst, np.array([op_index[op] for op in pivots], np.int64),
        np.array([op.eighths % 8 for op in pivots], np.int64), piv_w,
        -1 if collapsed else index[(0, 0.0)], stop_w, str_dst, str_w,
        np.array([op_index[Op.FORWARD], op_index[Op.DIAGONAL], op_index[Op.STOP]], np.int64),
        Op.DIAGONAL in ops)
    for value in tables:
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    return tables


def _solve_compiled(maze: Maze, model: TimingModel, profile: Profile) -> FastestPlan:
    """:func:`plan_fastest` by :func:`planner.route.kernel.search`; the program is read off the
    moves that reached each state of the best path, each timed with the number its edge
    weighed, and the route is the cells the kernel saw the path pass."""
    from planner.route.kernel import search

    tb = _kernel_tables(model, profile)
    gy = 2 * maze.height + 1
    per_layer = (2 * maze.width + 1) * gy * 8
    goals = np.array([(2 * x + 1) * gy + 2 * y + 1 for x, y in maze.goals], np.int64)
    sx, sy, sd = start_pose(maze)
    start = tb.start_layer * per_layer + (sx * gy + sy) * 8 + sd
    path, codes, planned, cells = search(
        np.frombuffer(maze.horizontal, np.uint8), np.frombuffer(maze.vertical, np.uint8),
        maze.width, maze.height, goals, start, tb.layer_terminal, tb.layer_start_only,
        tb.t_range, tb.t_op, tb.t_end, tb.n_range, tb.need, tb.turn_w, tb.turn_dst, tb.piv_op,
        tb.piv_turn, tb.piv_w, tb.rest, tb.stop_w, tb.str_dst, tb.str_w, tb.str_op,
        tb.diagonal_straights)
    if not len(path):
        raise NoRouteError(f"no route from start {cell_text(maze.start)} to the goal {cells_text(maze.goals)} "
                           f"with the {profile.name} profile")
    states = path.tolist()
    moves = _kernel_moves(model, profile)
    breakdown: list[tuple[Command, float]] = []
    straights_in_a_row = was_straight = False
    layer = states[0] // per_layer
    for i, c in enumerate(codes.tolist()):
        after = states[i + 1] // per_layer
        key = (c, layer, after, states[i] & 1)
        move = moves.get(key)
        if move is None:
            pair = _kernel_move(model, tb, *key)
            move = moves[key] = (pair, pair[0].op.is_straight)
        breakdown.append(move[0])
        if move[1]:
            straights_in_a_row = straights_in_a_row or was_straight
        was_straight = move[1]
        layer = after
    route = object.__new__(Route)  # the kernel's cells follow the lattice walk: neighbours
    object.__setattr__(route, "cells", tuple(zip(*cells.T.tolist())))
    object.__setattr__(route, "start_heading", maze.start_heading)
    return _finish(maze, model, profile, breakdown, straights_in_a_row, planned, route)


@lru_cache(maxsize=64)
def _kernel_moves(model: TimingModel, profile: Profile
                  ) -> dict[tuple[int, int, int, int], tuple[tuple[Command, float], bool]]:
    """The (command, time) of a kernel move, and whether it is a straight, by (code, source
    layer, target layer, diagonal start); filled as moves are met (a plain dict: the hot
    path's lookup)."""
    return {}


def _kernel_move(model: TimingModel, tb: _KernelTables, code: int, src: int, dst: int, diag: int
                 ) -> tuple[Command, float]:
    from planner.route.kernel import OPS

    op, low = OPS[code >> 10], code & 1023
    u, v = tb.layers[src][1], tb.layers[dst][1]
    if op.is_straight:
        return _straight_command(model, op, u, v, low)
    return Command(op), _turn_weight(model, (op,), u, bool(diag))


def _finish(maze: Maze, model: TimingModel, profile: Profile, breakdown: list[tuple[Command, float]],
            straights_in_a_row: bool, planned: float, route: Route | None = None) -> FastestPlan:
    """The plan from the commands of a best path: straights that a tie put in a row merged
    (and the program re-timed then, as where it ends faster than the end speed); its time
    checked against the search's."""
    program = tuple(command for command, _ in breakdown)
    merged = merge_straights(program) if straights_in_a_row else program
    if merged != program or (program and program[-1].op.is_straight is False
                             and model.exit_speed(program[-1], 0.0, 0.0) > model.end_speed):
        timing = time_program(merged, model)  # rare: re-time what changed
        breakdown, program, total = list(timing.breakdown), timing.program, timing.time_s
    else:
        total = 0.0
        for _, t in breakdown:  # the order and the numbers time_program uses
            total += t
    if not math.isclose(total, planned, rel_tol=1e-9, abs_tol=1e-9):
        raise TimingModelError(f"internal: planned {planned} s but the program times {total} s")
    if route is None:  # (merging straights and a final STOP leave the cells as they are)
        route = _route_of_program(program, start_pose(maze), maze.start_heading)
    return FastestPlan(route, program, total, tuple(breakdown), profile.name, model.name)
