"""The half-cell lattice as index arrays, for the fastest planner's graph search.

Everything here is maze-independent (a function of the lattice size and the profile's
commands only), so it is cached and computed once: the classes of lattice points (cell
centres, vertical and horizontal wall midpoints), the compact ids of real states, the lines
straights run along, where straights start, and every turn and pivot laid over the whole
lattice. :mod:`planner.route.fastest_graph` then only gathers from these arrays per maze.
Geometry only: no timing (the weights are :mod:`planner.timing.tables`').
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from planner.commands import Command, Op
from planner.maze.lattice import DIRS, command_steps
from planner.route.fastest_states import has_diagonal

__all__ = ["PAD", "TurnCandidates", "compact_index", "lattice_classes", "moves_by_end", "pivot_moves",
           "run_lines", "straight_runs", "straight_starts", "turn_candidates"]

PAD = 3
"""Closed lattice points round the maze in the padded lattice: no walk reaches further out."""

@lru_cache(maxsize=16)
def straight_starts(gx: int, gy: int, diagonal: bool
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where straights start, in the order of :func:`straight_runs`'s counts (``along``
    flat, then ``diagonal`` flat when the profile can go diagonal): the full and compact
    node id of each start state, the full-id step per count (a cell, or a diagonal
    segment) and the op's row in :attr:`~planner.timing.tables.MotionTables.straights`
    (0 ``F``, 1 ``D``). Maze-independent."""
    full_to_compact, _ = compact_index(gx, gy, diagonal)
    centre, vwall, hwall, _ = lattice_classes(gx, gy)
    dirs = np.array(DIRS, np.int64)
    parts = [(centre, (0, 2, 4, 6), 2, 0)]
    if diagonal:
        parts.append((np.concatenate([vwall, hwall]), (1, 3, 5, 7), 1, 1))
    first, step, base = [], [], []
    for points, headings, half_steps, row in parts:
        for d in headings:
            first.append(points * 8 + d)
            step.append(np.full(len(points), (dirs[d, 0] * gy + dirs[d, 1]) * half_steps * 8))
            base.append(np.full(len(points), row))
    first_all = np.concatenate(first)
    result = (first_all, full_to_compact[first_all], np.concatenate(step), np.concatenate(base))
    for array in result:
        array.setflags(write=False)
    return result


@lru_cache(maxsize=16)
def run_lines(gx: int, gy: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lattice read as lines for :func:`straight_runs`, maze-independent so cached.

    ``lines``: every line of lattice points in walking order, for all eight headings
    (columns and rows through the cell centres; the wall-midpoint diagonals), as flat
    indices laid end to end, each followed by ``gx * gy`` (read as closed). ``along[d // 2,
    i]``: where in ``lines`` the point ahead of cell centre i (in lattice order) is for
    heading d = N, E, S, W; ``diagonal[(d - 1) // 2, i]`` the same for wall midpoint i
    (vertical ones then horizontal ones, in lattice order) and d = NE, SE, SW, NW."""
    centre, vwall, hwall, _ = lattice_classes(gx, gy)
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


def straight_runs(grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far straights can run. ``along[d // 2, i]``: cells ahead of cell centre i (in
    lattice order) for heading d = N, E, S, W; ``diagonal[(d - 1) // 2, i]``: open wall
    midpoints ahead of wall midpoint i (vertical ones then horizontal ones) for d = NE,
    SE, SW, NW. One pass over every line of the lattice at once: the run from a position
    is the distance to the next closed point, found by a reversed minimum scan."""
    gx, gy = grid.shape
    lines, along, diagonal = run_lines(gx, gy)
    n = len(lines)
    position = np.arange(n, dtype=np.int32)
    open_ = np.append(grid.ravel(), False)[lines]
    next_closed = np.minimum.accumulate(np.where(open_, np.int32(n), position)[::-1])[::-1]
    # along a column or row the points ahead alternate wall, centre (always open): a cell
    # is reachable for every two open points
    return (next_closed[along] - along) // 2, next_closed[diagonal] - diagonal


@lru_cache(maxsize=256)
def moves_by_end(ops: frozenset[Op], cls: str, d: int) -> dict[tuple[int, int, int], tuple[Op, ...]]:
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


class TurnCandidates(NamedTuple):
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
def turn_candidates(ops: frozenset[Op], gx: int, gy: int) -> tuple[TurnCandidates, ...]:
    """The profile's turns laid over the whole lattice, per start class (see
    :class:`TurnCandidates`). All the index arithmetic is maze-independent, so it is done
    once per profile and lattice size; a maze then only picks the open candidates."""
    py_ = gy + 2 * PAD
    full_to_compact, _ = compact_index(gx, gy, has_diagonal(ops))
    centre, vwall, hwall, q_all = lattice_classes(gx, gy)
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
        result.append(TurnCandidates(cls, walk_ops, index, need, edges))
    return tuple(result)


@lru_cache(maxsize=16)
def pivot_moves(gx: int, gy: int, diagonal: bool, pivots: tuple[Op, ...]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pivot from every cell-centre state (they need no open wall): compact source
    and destination nodes within a layer, and the index of the op in ``pivots``."""
    full_to_compact, _ = compact_index(gx, gy, diagonal)
    centre, *_ = lattice_classes(gx, gy)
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
def compact_index(gx: int, gy: int, diagonal: bool = True) -> tuple[np.ndarray, np.ndarray]:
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


@lru_cache(maxsize=16)
def lattice_classes(gx: int, gy: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Flat indices of cell centres, vertical and horizontal wall midpoints; padded offsets."""
    gridx, gridy = np.meshgrid(np.arange(gx), np.arange(gy), indexing="ij")
    xs, ys = gridx.ravel(), gridy.ravel()
    centre = np.flatnonzero((xs % 2 == 1) & (ys % 2 == 1))
    vwall = np.flatnonzero((xs % 2 == 0) & (ys % 2 == 1))
    hwall = np.flatnonzero((xs % 2 == 1) & (ys % 2 == 0))
    q_all = (xs + PAD) * (gy + 2 * PAD) + (ys + PAD)
    return centre, vwall, hwall, q_all


