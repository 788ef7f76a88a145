"""The fastest planner's compiled search and its tables: Dijkstra over the implicit state graph.

The state graph of :mod:`planner.route.fastest_states` (speed layer x lattice point x
heading; edges: one command each) is never built here: each popped state generates its
commands from maze-independent tables (:class:`KernelTables`: turn walks per start class and
heading, every weight per layer, read from the timing model's
:class:`~planner.timing.tables.MotionTables`), checks the lattice points they cross and
relaxes their end states; the search stops at the first goal state popped. Compiled with
numba, ``cache=True``: the machine code is kept on disk beside this file (or in numba's user
cache where that is read-only), so only the very first run on an install compiles
(``scripts/venv.sh`` does that run); ``import planner`` never imports numba,
:func:`planner.route.fastest.plan_fastest` does on its first call.

State id: ``layer * (gx * gy * 8) + (x * gy + y) * 8 + heading``. The move that reached
state s is ``code[s] = op_index * 1024 + count`` (``op_index`` into :data:`OPS`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numba import njit

from planner.commands import Command, Op
from planner.errors import NoRouteError
from planner.maze import Maze
from planner.maze.lattice import command_steps, start_pose
from planner.route.fastest_states import Found, speed_layers, straight_command
from planner.route.model import Route
from planner.timing.tables import MotionTables
from planner.words import cell_text, cells_text

OPS = tuple(Op)
"""Op by index, as ``code`` stores it."""

_PAD = 3  # closed lattice points round the maze: no walk reaches further out

_DX = np.array([0, 1, 1, 1, 0, -1, -1, -1], np.int64)
_DY = np.array([1, 1, 0, -1, -1, -1, 0, 1], np.int64)


@njit(cache=True, nogil=True)
def _sift_up(keys, states, pos, i, key, state):
    """Put ``state`` with ``key`` at heap slot ``i`` or above (keys only ever fall)."""
    while i > 0:
        parent = (i - 1) >> 2
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        states[i] = states[parent]
        pos[states[i]] = i
        i = parent
    keys[i] = key
    states[i] = state
    pos[state] = i


@njit(cache=True, nogil=True)
def _pop(keys, states, pos, size):
    """Remove the heap's least state; the heap's new size is ``size - 1``."""
    state = states[0]
    size -= 1
    if size == 0:
        return state
    last_k, last_s = keys[size], states[size]
    i = 0
    while True:
        first = 4 * i + 1  # a 4-ary heap: half the levels of a binary one
        if first >= size:
            break
        child = first
        least = keys[first]
        for other in range(first + 1, min(first + 4, size)):
            if keys[other] < least:
                child = other
                least = keys[other]
        if least >= last_k:
            break
        keys[i] = keys[child]
        states[i] = states[child]
        pos[states[i]] = i
        i = child
    keys[i] = last_k
    states[i] = last_s
    pos[last_s] = i
    return state


@njit(cache=True, nogil=True)
def _relax(keys, states, pos, size, state, key, queued):
    """Queue ``state`` at ``key``, or move it up to ``key`` (``queued``: it is in the heap,
    as every state with a finite distance is until it is settled, and a settled state is
    never relaxed: its distance is at most the one being settled); the new heap size."""
    if not queued:
        _sift_up(keys, states, pos, size, key, state)
        return size + 1
    _sift_up(keys, states, pos, pos[state], key, state)
    return size


@njit(cache=True, nogil=True)
def _open_lattice(horizontal, vertical, width, height):
    """The lattice, padded by _PAD closed points all round so that no walk needs a bounds
    check, flat: centres open, walls when open, posts never."""
    py = 2 * height + 1 + 2 * _PAD
    open_ = np.zeros((2 * width + 1 + 2 * _PAD) * py, np.uint8)
    for x in range(width):
        for y in range(height):
            open_[(2 * x + 1 + _PAD) * py + 2 * y + 1 + _PAD] = 1
        for y in range(height + 1):
            open_[(2 * x + 1 + _PAD) * py + 2 * y + _PAD] = horizontal[y * width + x] == 0
    for y in range(height):
        for x in range(width + 1):
            open_[(2 * x + _PAD) * py + 2 * y + 1 + _PAD] = vertical[y * (width + 1) + x] == 0
    return open_


@njit(cache=True, nogil=True)
def search(horizontal, vertical, width, height, goals, start, layer_terminal, layer_start_only,
           t_range, t_op, t_end, n_range, need, turn_w, turn_dst,
           piv_op, piv_turn, piv_w, rest, stop_w,
           str_dst, str_w, str_op, diagonal_straights):
    """The cheapest path from ``start`` to a goal state: its states, the move into each
    (``code``, after the first), its time, and the cells it passes (x, y rows); no states
    where there is none.

    ``horizontal``, ``vertical``: the maze's wall bytes (0 open; row-major, as
    :class:`planner.maze.Maze` keeps them). ``goals``: the goal cells' centre points
    (x * gy + y on the lattice, gy = 2 * height + 1). Per layer L:
    ``layer_terminal[L]`` (a goal centre on an orthogonal heading ends the run there),
    ``layer_start_only[L]`` (commands only from the start state). Turn walk t (``t_range[cls *
    8 + heading]`` is the span of walks from a start of class cls: 0 centre, 1 vertical, 2
    horizontal wall midpoint): its op ``t_op[t]``, its end ``t_end[t] = (dx, dy, heading)``
    and the points it must find open, ``need[n_range[t, 0]:n_range[t, 1]]`` (dx, dy);
    ``turn_w[o, L, diag]`` its weight from layer L (inf: not from there) and
    ``turn_dst[o, L]`` the layer it enters. Pivots (at centres): op ``piv_op[i]`` turns by
    ``piv_turn[i]`` eighths, weight ``piv_w[i, L]``, into layer ``rest``; STOP:
    ``stop_w[L, diag]`` into ``rest``. Straights from layer L: into layers ``str_dst[L, j]``
    (-1: none) with weight ``str_w[L, j, diagonal, k]`` for k counts (``str_op``: the op
    index of FORWARD and DIAGONAL)."""
    gx = 2 * width + 1
    gy = 2 * height + 1
    py = gy + 2 * _PAD
    open_ = _open_lattice(horizontal, vertical, width, height)
    need_at = np.empty(need.shape[0], np.int64)  # flat padded offsets of the needed points
    for i in range(need.shape[0]):
        need_at[i] = need[i, 0] * py + need[i, 1]
    end_at = np.empty(t_end.shape[0], np.int64)  # flat unpadded offsets of the walks' ends
    for t in range(t_end.shape[0]):
        end_at[t] = t_end[t, 0] * gy + t_end[t, 1]
    n_layers = layer_terminal.shape[0]
    per_layer = gx * gy * 8
    n = n_layers * per_layer
    dist = np.full(n, np.inf)
    pred = np.empty(n, np.int32)
    code = np.empty(n, np.int32)
    pos = np.empty(n, np.int32)  # heap slot of each queued state (valid where dist < inf)
    goal_point = np.zeros(gx * gy, np.uint8)
    for g in goals:
        goal_point[g] = 1
    keys = np.empty(n, np.float64)  # an indexed heap: each state queued at most once
    states = np.empty(n, np.int32)
    dist[start] = 0.0
    pred[start] = -1
    code[start] = -1
    _sift_up(keys, states, pos, 0, 0.0, np.int32(start))
    size = 1
    kmax = str_w.shape[3] - 1
    while size > 0:
        s = _pop(keys, states, pos, size)
        size -= 1
        here = dist[s]
        layer = s // per_layer
        rem = s - layer * per_layer
        p = rem >> 3
        d = rem & 7
        x = p // gy
        y = p - x * gy
        q = (x + _PAD) * py + y + _PAD  # the padded point
        diag = d & 1
        if layer_terminal[layer] and not diag and goal_point[p]:
            return _path(s, start, dist[s], pred, code, gx, gy, t_op, need, n_range, str_op)
        if layer_start_only[layer] and s != start:
            continue
        cls = 0 if (x & 1) and (y & 1) else (1 if (x & 1) == 0 else 2)
        # turns
        for t in range(t_range[cls * 8 + d, 0], t_range[cls * 8 + d, 1]):
            o = t_op[t]
            w = turn_w[o, layer, diag]
            if w == np.inf:
                continue
            ok = True
            for i in range(n_range[t, 0], n_range[t, 1]):
                if not open_[q + need_at[i]]:
                    ok = False
                    break
            if not ok:
                continue
            target = turn_dst[o, layer] * per_layer + (p + end_at[t]) * 8 + t_end[t, 2]
            nd = here + w
            if nd < dist[target]:
                queued = dist[target] < np.inf
                dist[target] = nd
                pred[target] = s
                code[target] = o * 1024 + 512 + t
                size = _relax(keys, states, pos, size, target, nd, queued)
        # pivots and STOP, into the rest layer
        if rest >= 0:
            if not diag:
                for i in range(piv_op.shape[0]):
                    w = piv_w[i, layer]
                    if w == np.inf:
                        continue
                    target = rest * per_layer + p * 8 + ((d + piv_turn[i]) & 7)
                    nd = here + w
                    if nd < dist[target]:
                        queued = dist[target] < np.inf
                        dist[target] = nd
                        pred[target] = s
                        code[target] = piv_op[i] * 1024 + 1
                        size = _relax(keys, states, pos, size, target, nd, queued)
            w = stop_w[layer, diag]
            if w != np.inf:
                target = rest * per_layer + p * 8 + d
                nd = here + w
                if nd < dist[target]:
                    queued = dist[target] < np.inf
                    dist[target] = nd
                    pred[target] = s
                    code[target] = str_op[2] * 1024 + 1
                    size = _relax(keys, states, pos, size, target, nd, queued)
        # straights: k cells (two half steps each) or k diagonal segments (one lattice
        # diagonal each), as long as the wall midpoints crossed are open
        if diag and not diagonal_straights:
            continue
        if code[s] >= 0 and (code[s] >> 10 == str_op[0] or code[s] >> 10 == str_op[1]):
            # reached by a straight (only in a collapsed graph, where straights stay in
            # their layer): a second one is never faster than the first run on (straight
            # times are subadditive), and programs never put two in a row
            continue
        step_q = _DX[d] * py + _DY[d]  # one lattice step ahead, padded and not
        step_p = _DX[d] * gy + _DY[d]
        for j in range(str_dst.shape[1]):
            dst_layer = str_dst[layer, j]
            if dst_layer < 0:
                continue
            at_q = q
            at_p = p
            for k in range(1, kmax + 1):
                if diag:  # to the next wall midpoint
                    at_q += step_q
                    at_p += step_p
                    if not open_[at_q]:
                        break
                else:  # across the wall ahead to the next centre (not off the lattice
                    # through a gap in the outer boundary: the padding is closed)
                    if not open_[at_q + step_q] or not open_[at_q + 2 * step_q]:
                        break
                    at_q += 2 * step_q
                    at_p += 2 * step_p
                w = str_w[layer, j, diag, k]
                if w == np.inf:
                    continue
                target = dst_layer * per_layer + at_p * 8 + d
                nd = here + w
                if nd < dist[target]:
                    queued = dist[target] < np.inf
                    dist[target] = nd
                    pred[target] = s
                    code[target] = str_op[diag] * 1024 + k
                    size = _relax(keys, states, pos, size, target, nd, queued)
    return _path(-1, start, np.inf, pred, code, gx, gy, t_op, need, n_range, str_op)


@njit(cache=True, nogil=True)
def _path(best, start, time, pred, code, gx, gy, t_op, need, n_range, str_op):
    """The states from ``start`` to ``best``, the code of the move into each, ``time``, and
    the cells the path passes in order (a cell once however many points of it follow)."""
    if best < 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), time, np.zeros((0, 2), np.int64)
    m = 0
    s = best
    bound = 1
    while s != start:
        m += 1
        bound += 2 * (code[s] & 511) + 6
        s = pred[s]
    path = np.empty(m + 1, np.int64)
    s = best
    for i in range(m, 0, -1):
        path[i] = s
        s = pred[s]
    path[0] = start
    codes = np.empty(m, np.int64)
    for i in range(m):
        codes[i] = code[path[i + 1]]
    cells = np.empty((bound, 2), np.int64)
    per_layer = gx * gy * 8
    p = (start % per_layer) >> 3
    cells[0, 0] = (p // gy - 1) >> 1
    cells[0, 1] = (p % gy - 1) >> 1
    n_cells = 1
    for i in range(m):
        rem = path[i] % per_layer
        p = rem >> 3
        d = rem & 7
        x = p // gy
        y = p - x * gy
        c = codes[i]
        op = c >> 10
        low = c & 1023
        dx = _DX[d]
        dy = _DY[d]
        points = 0
        if op == str_op[0] or op == str_op[1]:
            points = low
        elif low >= 512:
            t = low - 512
            points = n_range[t, 1] - n_range[t, 0]
        for j in range(points):
            if op == str_op[0]:  # a cell ahead
                cx = x + 2 * (j + 1) * dx
                cy = y + 2 * (j + 1) * dy
            elif op == str_op[1]:  # the centre between this wall midpoint and the next
                if x & 1:
                    cx, cy = x, y + dy
                else:
                    cx, cy = x + dx, y
                x += dx
                y += dy
            else:
                cx = x + need[n_range[low - 512, 0] + j, 0]
                cy = y + need[n_range[low - 512, 0] + j, 1]
            if (cx & 1) and (cy & 1):
                cell_x = (cx - 1) >> 1
                cell_y = (cy - 1) >> 1
                if cell_x != cells[n_cells - 1, 0] or cell_y != cells[n_cells - 1, 1]:
                    cells[n_cells, 0] = cell_x
                    cells[n_cells, 1] = cell_y
                    n_cells += 1
    return path, codes, time, cells[:n_cells]


# --------------------------------------------------------------------------- its tables

class KernelTables(NamedTuple):
    """Everything :func:`search` needs that does not depend on the maze, for one (model,
    profile): the speed layers, the turn walks and every command's weight from each layer
    (the arguments of :func:`search` of the same names)."""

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
def kernel_tables(tables: MotionTables) -> KernelTables:
    """The state graph of :mod:`planner.route.fastest_states` for one (model, profile) as
    :func:`search`'s arrays, every weight read from ``tables``."""
    op_index = {op: i for i, op in enumerate(OPS)}
    layers = speed_layers(tables)
    turn_w, turn_dst = _turn_weights(tables)
    piv_w, stop_w = _rest_weights(tables)
    str_dst, str_w = _straight_weights(tables)
    pivots = tables.pivots
    result = KernelTables(
        layers.keys, layers.start, np.array(layers.terminal, np.uint8),
        np.array(layers.start_only, np.uint8), *_turn_walks(tables.turns), turn_w, turn_dst,
        np.array([op_index[op] for op in pivots], np.int64),
        np.array([op.eighths % 8 for op in pivots], np.int64), piv_w, layers.rest, stop_w,
        str_dst, str_w,
        np.array([op_index[Op.FORWARD], op_index[Op.DIAGONAL], op_index[Op.STOP]], np.int64),
        Op.DIAGONAL in tables.profile.ops)
    for value in result:
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    return result


@lru_cache(maxsize=64)
def _turn_walks(turns: tuple[Op, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The turn walks per start class and heading, and the lattice points each must find
    open: ``t_range``, ``t_op``, ``t_end``, ``n_range``, ``need`` (see :func:`search`)."""
    op_index = {op: i for i, op in enumerate(OPS)}
    t_range = np.zeros((24, 2), np.int64)
    t_op: list[int] = []
    t_end: list[tuple[int, int, int]] = []
    n_range: list[tuple[int, int]] = []
    need: list[tuple[int, int]] = []
    for cls, (rx, ry) in enumerate(((1, 1), (2, 1), (1, 2))):
        for d in range(8):
            t_range[cls * 8 + d, 0] = len(t_op)
            if (d % 2 == 0) == (cls == 0):
                for op in sorted(turns, key=lambda o: o.value):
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
    return (t_range, np.array(t_op, np.int64), np.array(t_end, np.int64).reshape(-1, 3),
            np.array(n_range, np.int64).reshape(-1, 2), np.array(need, np.int64).reshape(-1, 2))


def _turn_weights(tables: MotionTables) -> tuple[np.ndarray, np.ndarray]:
    """``turn_w[o, L, diag]`` and ``turn_dst[o, L]``: a smooth turn starts from any free
    layer, or from the after-straight layer at its own speed, and enters the free layer
    at its speed."""
    layers = speed_layers(tables)
    n_layers = len(layers.keys)
    turn_w = np.full((len(OPS), n_layers, 2), np.inf)
    turn_dst = np.zeros((len(OPS), n_layers), np.int64)
    for op in tables.turns:
        o, v_out = OPS.index(op), tables.exit_speeds[op]
        for li, (flag, s) in enumerate(layers.keys):
            if tables.collapsed or flag == 0 or s == v_out:
                u = s if flag == 0 else v_out
                turn_dst[o, li] = 0 if tables.collapsed else layers.index[(0, v_out)]
                for diag in (0, 1):
                    turn_w[o, li, diag] = tables.moves[(op, u, bool(diag))]
    return turn_w, turn_dst


def _rest_weights(tables: MotionTables) -> tuple[np.ndarray, np.ndarray]:
    """``piv_w[i, L]`` (pivots from free layers and from rest after a straight) and
    ``stop_w[L, diag]`` (STOP from a moving free layer); none where the layers collapse."""
    layers = speed_layers(tables)
    n_layers = len(layers.keys)
    piv_w = np.full((len(tables.pivots), n_layers), np.inf)
    stop_w = np.full((n_layers, 2), np.inf)
    if not tables.collapsed:
        for li, (flag, s) in enumerate(layers.keys):
            if flag == 0 or s == 0.0:
                for i, op in enumerate(tables.pivots):
                    piv_w[i, li] = tables.moves[(op, s, False)]
            if flag == 0 and s > 0:
                for diag in (0, 1):
                    stop_w[li, diag] = tables.moves[(Op.STOP, s, bool(diag))]
    return piv_w, stop_w


def _straight_weights(tables: MotionTables) -> tuple[np.ndarray, np.ndarray]:
    """``str_dst[L, j]`` and ``str_w[L, j, diag, k]``: straights from each free layer into
    each after-straight layer (into the one layer where they collapse)."""
    layers = speed_layers(tables)
    n_layers = len(layers.keys)
    width = max(1, len(tables.straight_exits))
    str_dst = np.full((n_layers, width), -1, np.int64)
    str_w = np.full((n_layers, width, 2, tables.max_length + 1), np.inf)
    for li, (flag, s) in enumerate(layers.keys):
        if flag != 0:
            continue
        exits = ([(0, s)] if tables.collapsed
                 else [(layers.index[(1, w)], w) for w in tables.straight_exits])
        for j, (dst, w) in enumerate(exits):
            str_dst[li, j] = dst
            str_w[li, j] = tables.straights[(s, w)]
    return str_dst, str_w


# --------------------------------------------------------------------------- the solve

def solve(maze: Maze, tables: MotionTables) -> Found:
    """The best path of a known maze by :func:`search`: the program read off the moves that
    reached each state of it, each timed with the number its edge weighed, and the cells
    the kernel saw it pass."""
    tb = kernel_tables(tables)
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
                           f"with the {tables.profile.name} profile")
    states = path.tolist()
    moves = _moves(tables)
    breakdown: list[tuple[Command, float]] = []
    straights_in_a_row = was_straight = False
    layer = states[0] // per_layer
    for i, c in enumerate(codes.tolist()):
        after = states[i + 1] // per_layer
        key = (c, layer, after, states[i] & 1)
        move = moves.get(key)
        if move is None:
            pair = _move(tables, tb, *key)
            move = moves[key] = (pair, pair[0].op.is_straight)
        breakdown.append(move[0])
        if move[1]:
            straights_in_a_row = straights_in_a_row or was_straight
        was_straight = move[1]
        layer = after
    route = object.__new__(Route)  # the kernel's cells follow the lattice walk: neighbours
    object.__setattr__(route, "cells", tuple(zip(*cells.T.tolist())))
    object.__setattr__(route, "start_heading", maze.start_heading)
    return Found(breakdown, straights_in_a_row, float(planned), route)


@lru_cache(maxsize=64)
def _moves(tables: MotionTables) -> dict[tuple[int, int, int, int], tuple[tuple[Command, float], bool]]:
    """The (command, time) of a kernel move, and whether it is a straight, by (code, source
    layer, target layer, diagonal start); filled as moves are met (a plain dict: the hot
    path's lookup)."""
    return {}


def _move(tables: MotionTables, tb: KernelTables, code: int, src: int, dst: int, diag: int
          ) -> tuple[Command, float]:
    op, low = OPS[code >> 10], code & 1023
    u, v = tb.layers[src][1], tb.layers[dst][1]
    if op.is_straight:
        return straight_command(tables, op, u, v, low)
    return Command(op), tables.moves[(op, u, bool(diag))]
