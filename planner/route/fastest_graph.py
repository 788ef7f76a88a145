"""The fastest planner's graph search: the state graph built with numpy, searched by scipy.

The state space is :mod:`planner.route.fastest_states`' (speed layer x lattice point x
heading), each edge one command weighed by the timing model's tables
(:class:`~planner.timing.tables.MotionTables`). The graph is built by whole-array gathers
from the maze-independent lattice arrays of :mod:`planner.route.fastest_lattice` (turn,
pivot and STOP edges first, then the straights between them) and searched with scipy's C
Dijkstra. It is the fallback where numba is missing (or ``MICROMOUSE_PLANNER=scipy``) and
the oracle the compiled search (:mod:`planner.route.fastest_kernel`) is tested against.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Sequence

import numpy as np

from planner.commands import Command, Op
from planner.errors import NoRouteError, TimingModelError
from planner.maze import Maze
from planner.maze.lattice import Pose, lattice_open, start_pose
from planner.route.fastest_lattice import (PAD, compact_index, lattice_classes, moves_by_end, pivot_moves,
                                           straight_runs, straight_starts, turn_candidates)
from planner.route.fastest_states import Found, has_diagonal, speed_layers, straight_command
from planner.timing.tables import MotionTables
from planner.words import cell_text, cells_text

__all__ = ["build_graph", "solve"]


def solve(maze: Maze, tables: MotionTables) -> Found:
    """The best path of a known maze: its graph built and searched."""
    return build_graph(maze, tables).solve()


class _Graph:
    """The state graph of one (maze, model, profile) and its solution."""

    def __init__(self, maze: Maze, tables: MotionTables) -> None:
        self.maze, self.tables = maze, tables
        self.gx, self.gy = 2 * maze.width + 1, 2 * maze.height + 1
        self.full_to_compact, self.compact_to_full = compact_index(self.gx, self.gy,
                                                                   has_diagonal(tables.profile.ops))
        self.nodes = len(self.compact_to_full)  # states per layer
        self.src: list[np.ndarray] = []
        self.dst: list[np.ndarray] = []
        self.weight: list[np.ndarray] = []
        layers = speed_layers(tables)
        self.layers = dict(layers.index)
        self.layer_keys = dict(enumerate(layers.keys))
        self.start_layer = layers.keys[layers.start]
        self.start_only = {s for (flag, s), only in zip(layers.keys, layers.start_only) if only}
        self.start_node = self.node(*start_pose(maze))
        gy = self.gy
        goal_full = np.array([((2 * x + 1) * gy + 2 * y + 1) * 8 for x, y in maze.goals], np.int64)
        goal_states = self.full_to_compact[(goal_full[:, None] + np.array([0, 2, 4, 6])[None, :]).ravel()]
        self.terminal = [layer * self.nodes + goal_states
                         for layer, terminal in enumerate(layers.terminal) if terminal]

    def add(self, src: np.ndarray, dst: np.ndarray, weight: np.ndarray | float) -> None:
        if len(src):
            self.src.append(src)
            self.dst.append(dst)
            self.weight.append(weight if isinstance(weight, np.ndarray) else np.full(src.shape, weight))

    def solve(self) -> Found:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        maze = self.maze
        n = self.nodes * len(self.layers)
        start = self.layers[self.start_layer] * self.nodes + self.start_node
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
                               f"with the {self.tables.profile.name} profile")
        back = memoryview(pred)  # plain ints per step, no numpy scalars
        path = [best]
        while path[-1] != start:
            path.append(back[path[-1]])
        path.reverse()
        steps = np.diff(dist[path]) if len(path) > 1 else np.zeros(0)
        breakdown, straights_in_a_row = self.commands(path, steps.tolist())
        return Found(breakdown, straights_in_a_row, float(dist[best]), None)

    def node(self, x: int, y: int, d: int) -> int:
        """The compact id of a pose (within a layer)."""
        return int(self.full_to_compact[(x * self.gy + y) * 8 + d])

    def commands(self, states: Sequence[int], steps: Sequence[float]
                 ) -> tuple[list[tuple[Command, float]], bool]:
        """Recover the command of each step of the state path (by pose and weight), and
        whether two straights follow each other (only possible in the collapsed graph, on
        a tie; :mod:`planner.route.fastest` merges them)."""
        layer, node = np.divmod(np.asarray(states, np.int64), self.nodes)
        point, heading = np.divmod(self.compact_to_full[node], 8)
        xs, ys = np.divmod(point, self.gy)
        keys = [self.layer_keys[i] for i in layer.tolist()]
        poses = list(zip(xs.tolist(), ys.tolist(), heading.tolist()))
        out: list[tuple[Command, float]] = []
        in_a_row = was_straight = False
        for i, step in enumerate(steps):
            pa, pb = poses[i], poses[i + 1]
            if pa[2] == pb[2] and (pa[0] != pb[0] or pa[1] != pb[1]):  # a straight
                diag = pa[2] & 1
                k = max(abs(pb[0] - pa[0]), abs(pb[1] - pa[1])) // (1 if diag else 2)
                out.append(straight_command(self.tables, Op.DIAGONAL if diag else Op.FORWARD,
                                            keys[i][1], keys[i + 1][1], k))
                in_a_row = in_a_row or was_straight
                was_straight = True
            else:
                out.append(self.edge_command(pa, keys[i], pb, keys[i + 1], step))
                was_straight = False
        return out, in_a_row

    def edge_command(self, pa: Pose, la: tuple[int, float], pb: Pose, lb: tuple[int, float],
                     step: float) -> tuple[Command, float]:
        """The non-straight command of one edge and its time, the same number the edge
        weighs."""
        cls = "centre" if pa[0] % 2 == 1 and pa[1] % 2 == 1 else ("vwall" if pa[0] % 2 == 0 else "hwall")
        best: tuple[float, Command] | None = None
        for t, command in _turn_choices(self.tables, cls, pa[2], (pb[0] - pa[0], pb[1] - pa[1], pb[2]),
                                        la[1], lb[1]):
            if best is None or abs(t - step) < abs(best[0] - step):
                best = (t, command)
        if best is None:
            raise TimingModelError(f"internal: no command from {pa} to {pb}")
        return best[1], best[0]


@lru_cache(maxsize=4096)
def _turn_choices(tables: MotionTables, cls: str, d: int, end: tuple[int, int, int], u: float, v: float
                  ) -> tuple[tuple[float, Command], ...]:
    """The non-straight commands (and their times) that go from a pose of class ``cls``
    heading ``d``, entered at ``u``, to displacement and heading ``end`` at speed ``v``:
    the candidates for one turn edge of the graph."""
    diag = d % 2 == 1
    return tuple((tables.moves[(op, u, diag)], Command(op))
                 for op in moves_by_end(tables.profile.ops, cls, d).get(end, ())
                 if tables.exit_speeds[op] == v)


# --------------------------------------------------------------------------- the build

def build_graph(maze: Maze, tables: MotionTables) -> _Graph:
    """The state graph of a known maze: turn, pivot and STOP edges first, then the
    straights between them. Everything that does not depend on the walls (candidate turns,
    lattice lines, where straights start) comes from :mod:`planner.route.fastest_lattice`'s
    caches; per maze there are only whole-array gathers, one small matrix product per turn
    class and one run scan."""
    g = _Graph(maze, tables)
    grid = lattice_open(maze)
    _add_turns(g, grid)
    if not tables.collapsed:
        _add_rests(g, grid)
    _add_straights(g, grid)
    return g


def _add_turns(g: _Graph, grid: np.ndarray) -> None:
    """Every smooth turn open in the maze, each start class's candidates at once: from
    every free layer, and from the after-straight layer at the turn's own speed."""
    tables = g.tables
    if not tables.turns:
        return
    gx, gy, nodes = g.gx, g.gy, g.nodes
    pad = np.zeros((gx + 2 * PAD, gy + 2 * PAD), bool)
    pad[PAD:-PAD, PAD:-PAD] = grid
    closed = (~pad.ravel()).astype(np.float32)  # 1.0 at a closed lattice point
    free_layers = [(g.layers[(0, u)], u) for u in tables.speeds]
    for cand in turn_candidates(tables.profile.ops, gx, gy):
        idx = np.flatnonzero(closed[cand.probes] @ cand.need == 0)  # no needed point closed
        if not len(idx):
            continue
        walk, src_nodes, dst_nodes = np.take(cand.edges, idx, axis=1)
        walk_ops = cand.walk_ops
        diag = cand.cls != "centre"
        if tables.collapsed:  # one layer, layer 0
            g.add(src_nodes, dst_nodes, _move_times(tables, walk_ops, tables.speeds[0], diag)[walk])
            continue
        v_out = [tables.exit_speeds[op] for op in walk_ops]
        if len(tables.turn_speeds) == 1:
            dst_layer = g.layers[(0, v_out[0])] * nodes + dst_nodes
        else:
            dst_layer = np.array([g.layers[(0, v)] for v in v_out], np.int64)[walk] * nodes + dst_nodes
        for src_layer, u in free_layers:
            weights = _move_times(tables, walk_ops, u, diag)[walk]
            if u in g.start_only:
                at = src_nodes == g.start_node
                g.add(src_layer * nodes + src_nodes[at], dst_layer[at], weights[at])
            else:
                g.add(src_layer * nodes + src_nodes, dst_layer, weights)
        after = np.array([g.layers.get((1, v), -1) for v in v_out], np.int64)[walk]
        keep = after >= 0
        weights = np.array([tables.moves[(op, v, diag)] for op, v in zip(walk_ops, v_out)])[walk]
        g.add(after[keep] * nodes + src_nodes[keep], dst_layer[keep], weights[keep])


@lru_cache(maxsize=256)
def _move_times(tables: MotionTables, ops: tuple[Op, ...], u: float, diag: bool) -> np.ndarray:
    """Each op's time when entered at ``u``, as an array (read only)."""
    weights = np.array([tables.moves[(op, u, diag)] for op in ops])
    weights.setflags(write=False)
    return weights


def _add_rests(g: _Graph, grid: np.ndarray) -> None:
    """Pivots (at cell centres, from every free layer and from rest after a straight) and
    STOP (also on diagonals, from every moving free layer), into the rest layer."""
    tables = g.tables
    gx, gy, nodes, f2c = g.gx, g.gy, g.nodes, g.full_to_compact
    rest = g.layers[(0, 0.0)]
    start_x, start_y, start_d = start_pose(g.maze)
    start_point = np.array([start_x * gy + start_y], np.int64)
    no_point = start_point[:0]
    has_diag = has_diagonal(tables.profile.ops)
    centre_p, vwall_all, hwall_all, _ = lattice_classes(gx, gy)
    walls_all = np.concatenate([vwall_all, hwall_all])
    wall_p = walls_all[grid.ravel()[walls_all]]  # the open wall midpoints

    def sources_at(u: float, d: int, points: np.ndarray) -> np.ndarray:
        """The points whose state heading ``d`` in free layer ``u`` may have commands."""
        return points if u not in g.start_only else (start_point if d == start_d else no_point)

    if tables.pivots:
        pivot_src, pivot_dst, pivot_op = pivot_moves(gx, gy, has_diag, tables.pivots)
        sources = [(g.layers[(0, u)], u) for u in tables.speeds]
        if (1, 0.0) in g.layers:
            sources.append((g.layers[(1, 0.0)], 0.0))
        for src_layer, u in sources:
            times = np.array([tables.moves[(op, u, False)] for op in tables.pivots])
            at = np.flatnonzero(pivot_src == g.start_node) if u in g.start_only else slice(None)
            g.add(src_layer * nodes + pivot_src[at], rest * nodes + pivot_dst[at], times[pivot_op[at]])
    for d in range(8):
        if d % 2 == 1 and not has_diag:
            continue
        for u in tables.speeds:
            if u > 0:
                w = tables.moves[(Op.STOP, u, d % 2 == 1)]
                here = f2c[sources_at(u, d, centre_p if d % 2 == 0 else wall_p) * 8 + d]
                g.add(g.layers[(0, u)] * nodes + here, rest * nodes + here, w)


def _add_straights(g: _Graph, grid: np.ndarray) -> None:
    """Every run length from every start, all headings of a kind at once, but only between
    two other commands (or from the start, or to a goal). That loses nothing: programs
    never put two straights in a row (in the collapsed graph, where they could, the merged
    straight is never slower), so a straight is useful only from a state some other
    command enters and to a state some other command leaves."""
    tables = g.tables
    nodes, f2c = g.nodes, g.full_to_compact
    entered = np.zeros(nodes * len(g.layers), bool)
    leaves = np.zeros(nodes * len(g.layers), bool)
    for src, dst in zip(g.src, g.dst):
        leaves[src] = True
        entered[dst] = True
    entered[g.layers[g.start_layer] * nodes + g.start_node] = True
    for states in g.terminal:
        leaves[states] = True
    free_ids = np.array([g.layers[(0, u)] for u in tables.speeds], np.int64)
    entered_any = np.any(entered.reshape(len(g.layers), nodes)[free_ids], axis=0)  # per node
    along_runs, diagonal_runs = straight_runs(grid)
    counts = np.concatenate([along_runs.ravel(), diagonal_runs.ravel()] if Op.DIAGONAL in tables.profile.ops
                            else [along_runs.ravel()])  # (the diagonal starts come last)
    first, first_node, step, row = straight_starts(g.gx, g.gy, has_diagonal(tables.profile.ops))
    have = np.flatnonzero(counts)
    have = have[entered_any[first_node[have]]]  # runs no other command (or the start) leads to: none
    if not len(have):
        return
    counts = counts[have]
    # k = 1..count within each run, by one cumulative sum that restarts at each run
    k = np.ones(int(counts.sum()), np.int64)
    k[np.cumsum(counts[:-1])] = 1 - counts[:-1]
    k = np.cumsum(k)
    src_nodes = np.repeat(first_node[have], counts)
    dst_nodes = f2c[np.repeat(first[have], counts) + k * np.repeat(step[have], counts)]
    slot = np.repeat(row[have], counts) * (tables.max_length + 1) + k  # into straights[...], flat
    if tables.collapsed:  # one layer, layer 0
        keep = np.flatnonzero(leaves[dst_nodes])
        u = tables.speeds[0]
        g.add(src_nodes[keep], dst_nodes[keep], tables.straights[(u, u)].ravel()[slot[keep]])
        return
    for u in tables.speeds:
        src_states = g.layers[(0, u)] * nodes + src_nodes
        here = np.flatnonzero(entered[src_states])  # few in a start-only layer
        src_u, dst_u, slot_u = src_states[here], dst_nodes[here], slot[here]
        for w_exit in tables.straight_exits:
            weights = tables.straights[(u, w_exit)].ravel()[slot_u]
            dst_layer = g.layers[(1, w_exit)] * nodes + dst_u
            keep = np.flatnonzero(np.isfinite(weights) & leaves[dst_layer])
            g.add(src_u[keep], dst_layer[keep], weights[keep])
