"""Maze generators: the taxonomy the seeds use, reproducible from a seed.

Kinds (``MAZE_KINDS``):

* ``perfect``: a spanning tree of the cells, drawn *uniformly* from all spanning trees with
  Wilson's algorithm (loop-erased random walks). Uniform means no algorithmic bias: recursive
  backtracking gives mostly long corridors, Kruskal/Prim mostly short dead ends; a training
  curriculum should see the plain distribution first and add bias on purpose.
* ``braid``: no dead ends; the perfect maze of the same seed with walls knocked out of each
  dead end (a random closed side each) until none is left. Needs at least 2x2.
* ``partial-braid``: the same, stopping after ``k = floor(braid_fraction * D + 0.5)`` of the
  perfect maze's ``D`` dead ends are gone (round half up, never banker's rounding;
  :func:`removal_target`). The result is the perfect maze of the same seed with walls only
  removed, and exactly ``D - k`` dead ends remain. The one exception is a perfect maze where
  it cannot be done: every dead end left borders only dead ends, so the last removal must
  join two (a 2x2 with fraction 0.5, most 2xN, a few 3x3 and 4x4, seen once in 4x6; never
  seen with both sides >= 5 in 10^4 tries). After four fresh tries on the same tree, one
  more is removed and ``D - k - 1`` remain.
* ``labyrinth``: unicursal, one path from the start through every cell, no branches. Built
  as a Hamiltonian cycle (the contour of a uniform spanning tree on the half-resolution grid
  of 2x2 blocks, odd leftover rows/columns spliced in pairwise), cut open at the start so the
  start cell is a dead end open to the north. 1xN mazes are a straight corridor.

Goals are always the classic centre (:func:`planner.maze.classic_goals`), for every kind: a
labyrinth's far end lies next to the start by construction (a cycle cut open), so a goal
there would make labyrinths the one kind with an odd goal; with the centre goal the route is
still forced, and the cells past the goal are the labyrinth's dead-end tail.

``contest=True`` applies the classic rules (needs even width and height, at least 4x4, and
at least 6x6 for the braid kinds, which cannot avoid dead ends on a 4x4 ring):

* the start (0, 0) is walled west, south and east, open only to the north;
* the centre 2x2 goal is open inside (no post in its middle), walled round, one entrance;
* every post touches at least one wall, except the goal's centre post;
* every goal cell is reachable from the start.

Under these rules the start cell and the goal room are dead ends by decree, so the braid
kinds count and remove only the *other* dead ends. For perfect mazes the rules hold by
construction: a tree on the cells outside the room, with the start hanging north of
(0, 1) and the room hanging off one random neighbour. A contest labyrinth is the Hamiltonian
cycle of the cells outside the room, cut open at the start: a single path through every
cell but the room's four; the room's one entrance opens from the path cell nearest the
path's end, so the route to the goal walks nearly the whole maze and the only branch is
the short dead-end tail past that cell. (A strict single path would need the path to end
beside the room, which a cycle cut open never does.)

Determinism: every random choice is an explicit integer draw from
``np.random.default_rng(seed)`` (PCG64), consumed in a fixed order; no ``hash()`` and no set
iteration anywhere, so a seed gives the same maze on every platform (for a given numpy).
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache
from typing import Literal, get_args

import numpy as np

from planner.errors import InvalidMazeError
from planner.maze.model import MAX_SIZE, MIN_SIZE, Maze, WallState, classic_goals

MazeKind = Literal["perfect", "braid", "partial-braid", "labyrinth"]
MAZE_KINDS: tuple[str, ...] = get_args(MazeKind)

_CHOICE_RANGE = 27720   # lcm(1..12): ``draw % n`` is exactly uniform for every n <= 12
_CHUNK = 4096
_BRAID_ATTEMPTS = 200       # contest braids redraw (in practice never) when a rule blocks them
_SAME_TREE_ATTEMPTS = 4     # braids redrawn on the same perfect maze before giving in


# --------------------------------------------------------------------------- public API


def generate(kind: str, width: int, height: int, *, seed: int, contest: bool = False,
             braid_fraction: float = 0.5) -> Maze:
    """A ``width`` x ``height`` maze of the given kind, the same for the same arguments.

    ``braid_fraction`` is used by ``partial-braid`` only (``braid`` removes every dead end).
    Raises :class:`InvalidMazeError` for an unknown kind, a size outside 1..64, a negative or
    non-integer seed, a fraction outside [0, 1], or a size the kind (or contest) cannot use.
    """
    _check_arguments(kind, width, height, seed, contest, braid_fraction)
    rng = np.random.default_rng(seed)
    draws = _Draws(rng)
    grid = _Grid(width, height, contest)
    if kind == "labyrinth":
        _labyrinth(grid, draws)
    else:
        _perfect(grid, draws)
        if kind != "perfect":
            fraction = 1.0 if kind == "braid" else braid_fraction
            _braid_with_retries(grid, fraction, rng, draws)
    return grid.to_maze()


def dead_ends(maze: Maze, *, contest: bool = False) -> int:
    """The number of cells with exactly one open side (with ``contest``: not counting the start
    cell and the goal cells, which the contest rules make dead ends on purpose)."""
    grid = _Grid.from_maze(maze, contest)
    return len(grid.dead_end_cells())


def removal_target(dead_end_count: int, fraction: float) -> int:
    """How many of ``dead_end_count`` dead ends a partial braid removes: round half up."""
    return min(dead_end_count, int(np.floor(fraction * dead_end_count + 0.5)))


# --------------------------------------------------------------------------- checks


def _check_arguments(kind: str, width: int, height: int, seed: int, contest: bool,
                     fraction: float) -> None:
    if kind not in MAZE_KINDS:
        raise InvalidMazeError(f"unknown maze kind {kind!r}; choose one of {', '.join(MAZE_KINDS)}")
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise InvalidMazeError(f"maze {name} must be an integer, not {value!r}")
    if not (MIN_SIZE <= width <= MAX_SIZE and MIN_SIZE <= height <= MAX_SIZE):
        raise InvalidMazeError(f"maze size {width}x{height} is outside "
                               f"{MIN_SIZE}x{MIN_SIZE}..{MAX_SIZE}x{MAX_SIZE}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidMazeError(f"seed must be a non-negative integer, not {seed!r}")
    if not (isinstance(fraction, (int, float)) and 0.0 <= fraction <= 1.0):
        raise InvalidMazeError(f"braid fraction must be between 0 and 1, not {fraction!r}")
    braids = kind in ("braid", "partial-braid")
    if contest:
        if width % 2 or height % 2:
            raise InvalidMazeError(f"a contest maze needs an even width and height (a centre 2x2 "
                                   f"goal), not {width}x{height}")
        least = 6 if braids else 4
        if width < least or height < least:
            raise InvalidMazeError(f"a contest {kind} maze needs at least {least}x{least}, "
                                   f"not {width}x{height}")
    elif braids and (width < 2 or height < 2):
        raise InvalidMazeError(f"a {kind} maze needs at least 2x2 (a corridor's ends cannot be "
                               f"braided), not {width}x{height}")


# --------------------------------------------------------------------------- randomness


class _Draws:
    """Integer draws in ``[0, 27720)`` from a numpy Generator, fetched in chunks for speed."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.buffer: list[int] = []
        self.index = 0

    def refill(self) -> None:
        self.buffer = self.rng.integers(0, _CHOICE_RANGE, size=_CHUNK, dtype=np.int64).tolist()
        self.index = 0

    def below(self, n: int) -> int:
        """A uniform integer in ``[0, n)`` for ``1 <= n <= 12``."""
        if self.index >= len(self.buffer):
            self.refill()
        value = self.buffer[self.index]
        self.index += 1
        return value % n


# --------------------------------------------------------------------------- the grid


class _Grid:
    """Mutable working state: which inner walls are open, by cell index ``y * width + x``.

    ``east[i]`` is the wall between cell i and its east neighbour, ``north[i]`` the wall
    between cell i and its north neighbour; the boundary is always closed.
    """

    def __init__(self, width: int, height: int, contest: bool) -> None:
        self.width = width
        self.height = height
        self.n = width * height
        self.contest = contest
        self.east = bytearray(self.n)
        self.north = bytearray(self.n)
        goals = classic_goals(width, height)
        self.room = sorted(y * width + x for x, y in goals) if contest else []
        self.exempt = frozenset([0, *self.room]) if contest else frozenset()

    @classmethod
    def from_maze(cls, maze: Maze, contest: bool) -> "_Grid":
        grid = cls(maze.width, maze.height, contest)
        h = maze.horizontal_array()
        v = maze.vertical_array()
        w, hh = maze.width, maze.height
        # full-width rows: the last column's east wall is the boundary, never open here
        east = np.zeros((hh, w), np.uint8)
        east[:, : w - 1] = v[:, 1:w] == WallState.OPEN
        north = np.zeros((hh, w), np.uint8)
        north[: hh - 1, :] = h[1:hh, :] == WallState.OPEN
        grid.east = bytearray(east.tobytes())
        grid.north = bytearray(north.tobytes())
        return grid

    def to_maze(self) -> Maze:
        w, h = self.width, self.height
        east = np.frombuffer(bytes(self.east), np.uint8).reshape(h, w)
        north = np.frombuffer(bytes(self.north), np.uint8).reshape(h, w)
        horizontal = np.ones((h + 1, w), np.uint8)
        vertical = np.ones((h, w + 1), np.uint8)
        horizontal[1:h, :] = 1 - north[: h - 1, :]
        vertical[:, 1:w] = 1 - east[:, : w - 1]
        return Maze.from_arrays(horizontal, vertical, start=(0, 0),
                                goals=classic_goals(w, h))

    # walls between neighbouring cells u and v
    # (north first: in a 1-wide grid u + 1 is the cell above)
    def set_wall(self, u: int, v: int, is_open: int) -> None:
        if v == u + self.width:
            self.north[u] = is_open
        elif v == u - self.width:
            self.north[v] = is_open
        elif v == u + 1:
            self.east[u] = is_open
        else:
            self.east[v] = is_open

    def is_open(self, u: int, v: int) -> bool:
        if v == u + self.width:
            return bool(self.north[u])
        if v == u - self.width:
            return bool(self.north[v])
        if v == u + 1:
            return bool(self.east[u])
        return bool(self.east[v])

    def neighbours(self, u: int) -> list[int]:
        """The grid neighbours of cell u, in the order N, E, S, W."""
        return list(_grid_adjacency(self.width, self.height)[u])

    def open_neighbours(self, u: int) -> list[int]:
        return [v for v in self.neighbours(u) if self.is_open(u, v)]

    def degree(self, u: int) -> int:
        """The number of open sides of cell u (the boundary is never open)."""
        d = self.east[u] + self.north[u]
        if u % self.width:
            d += self.east[u - 1]
        if u >= self.width:
            d += self.north[u - self.width]
        return d

    def dead_end_cells(self) -> list[int]:
        """Cells with exactly one open side, in index order (not the exempt ones)."""
        degree = self.degree
        return [u for u in range(self.n) if degree(u) == 1 and u not in self.exempt]

    def opens_a_post(self, u: int, v: int) -> bool:
        """Whether opening the wall u-v would leave one of its two end posts untouched."""
        w = self.width
        a, b = min(u, v), max(u, v)
        ax, ay = a % w, a // w
        if b == a + 1:      # vertical wall at x = ax + 1, posts (ax+1, ay) and (ax+1, ay+1)
            posts = ((ax + 1, ay), (ax + 1, ay + 1))
        else:               # horizontal wall at y = ay + 1, posts (ax, ay+1) and (ax+1, ay+1)
            posts = ((ax, ay + 1), (ax + 1, ay + 1))
        return any(self._post_free(px, py, a, b) for px, py in posts)

    def square_walls(self, u: int, v: int) -> list[tuple[int, int]]:
        """Opening u-v (u a dead end) frees the post of an open square round it: the square's
        two walls that do not touch u, either of which may be closed again to fix it."""
        w = self.width
        a, b = min(u, v), max(u, v)
        ax, ay = a % w, a // w
        if b == a + 1:
            posts = ((ax + 1, ay), (ax + 1, ay + 1))
        else:
            posts = ((ax, ay + 1), (ax + 1, ay + 1))
        for px, py in posts:
            if self._post_free(px, py, a, b):
                sw = (py - 1) * w + px - 1
                se, nw = sw + 1, sw + w
                square = ((sw, se), (nw, nw + 1), (sw, nw), (se, se + w))
                return [(p, q) for p, q in square if u not in (p, q)]
        return []

    def _post_free(self, px: int, py: int, a: int, b: int) -> bool:
        w, h = self.width, self.height
        if px <= 0 or py <= 0 or px >= w or py >= h:
            return False
        sw = (py - 1) * w + px - 1
        se, nw = sw + 1, sw + w
        walls = ((sw, se), (nw, nw + 1), (sw, nw), (se, se + w))
        return all(self.is_open(p, q) or {p, q} == {a, b} for p, q in walls)


@lru_cache(maxsize=64)
def _grid_adjacency(width: int, height: int) -> tuple[tuple[int, ...], ...]:
    adjacency = []
    for y in range(height):
        for x in range(width):
            nbrs = []
            if y + 1 < height:
                nbrs.append((y + 1) * width + x)
            if x + 1 < width:
                nbrs.append(y * width + x + 1)
            if y > 0:
                nbrs.append((y - 1) * width + x)
            if x > 0:
                nbrs.append(y * width + x - 1)
            adjacency.append(tuple(nbrs))
    return tuple(adjacency)


@lru_cache(maxsize=64)
def _free_adjacency(width: int, height: int, contest: bool) -> tuple[tuple[int, ...], ...]:
    """The grid graph, less the start cell and the goal room under contest rules."""
    full = _grid_adjacency(width, height)
    if not contest:
        return full
    blocked = {0, *(y * width + x for x, y in classic_goals(width, height))}
    return tuple(() if u in blocked else tuple(v for v in nbrs if v not in blocked)
                 for u, nbrs in enumerate(full))


# --------------------------------------------------------------------------- spanning trees


def _wilson(adjacency: tuple[tuple[int, ...], ...], nodes: list[int], draws: _Draws) -> list[int]:
    """A uniform spanning tree of the connected graph on ``nodes``: each node's parent (the
    root's is -1), by Wilson's loop-erased random walks. Degrees must be at most 12."""
    parent = [-1] * len(adjacency)
    if not nodes:
        return parent
    in_tree = bytearray(len(adjacency))
    in_tree[nodes[-1]] = 1
    buffer, index = draws.buffer, draws.index
    for start in nodes:
        u = start
        while not in_tree[u]:
            nbrs = adjacency[u]
            if index >= len(buffer):
                draws.refill()
                buffer, index = draws.buffer, 0
            v = nbrs[buffer[index] % len(nbrs)]
            index += 1
            parent[u] = v
            u = v
        u = start
        while not in_tree[u]:
            in_tree[u] = 1
            u = parent[u]
    draws.buffer, draws.index = buffer, index
    return parent


def _perfect(grid: _Grid, draws: _Draws) -> None:
    """Open the walls of a uniform spanning tree; under contest rules the tree spans the cells
    outside the start and the room, then the start hangs north of (0, 1) and the room off
    one random neighbour through its single entrance."""
    adjacency = _free_adjacency(grid.width, grid.height, grid.contest)
    nodes = [u for u in range(grid.n) if adjacency[u] or not grid.contest]
    parent = _wilson(adjacency, nodes, draws)
    for u in nodes:
        if parent[u] >= 0:
            grid.set_wall(u, parent[u], 1)
    if grid.contest:
        grid.set_wall(0, grid.width, 1)
        _open_room(grid)
        entrances = _room_entrances(grid)
        cell, inside = entrances[draws.below(len(entrances))]
        grid.set_wall(cell, inside, 1)


def _open_room(grid: _Grid) -> None:
    a, b, c, d = grid.room       # sorted: (x, y), (x+1, y), (x, y+1), (x+1, y+1)
    for u, v in ((a, b), (c, d), (a, c), (b, d)):
        grid.set_wall(u, v, 1)


def _room_entrances(grid: _Grid) -> list[tuple[int, int]]:
    """(outside cell, room cell) for each of the room's 8 boundary walls, in a fixed order."""
    room = set(grid.room)
    pairs = []
    for inside in grid.room:
        for outside in grid.neighbours(inside):
            if outside not in room:
                pairs.append((outside, inside))
    return pairs


# --------------------------------------------------------------------------- braids


def _braid_with_retries(grid: _Grid, fraction: float, rng: np.random.Generator,
                        draws: _Draws) -> None:
    """Braid the perfect maze in ``grid``, redrawing the braid (same tree) when it comes out
    inexact. Without contest rules the last try may overshoot by one (see the module notes);
    with them, every fourth failure draws a new tree, which in practice is never needed."""
    east, north = bytes(grid.east), bytes(grid.north)
    for attempt in range(1, _BRAID_ATTEMPTS + 1):
        last = not grid.contest and attempt == _SAME_TREE_ATTEMPTS
        if _remove_dead_ends(grid, fraction, rng, draws, overshoot=last) or last:
            return
        grid.east, grid.north = bytearray(east), bytearray(north)
        if attempt % _SAME_TREE_ATTEMPTS == 0:
            grid.east, grid.north = bytearray(grid.n), bytearray(grid.n)
            _perfect(grid, draws)
            east, north = bytes(grid.east), bytes(grid.north)
    raise InvalidMazeError(f"could not braid a {grid.width}x{grid.height} contest maze "
                           f"in {_BRAID_ATTEMPTS} tries")  # pragma: no cover - never seen


def _remove_dead_ends(grid: _Grid, fraction: float, rng: np.random.Generator,
                      draws: _Draws, *, overshoot: bool = False) -> bool:
    """Braid until ``removal_target`` of the ``D`` dead ends are gone; True on success.

    Dead ends are visited in a random order; each gets a random closed side opened towards
    a free cell (never the boundary, the start or the room under contest rules). A move
    that would overshoot the target (joining two dead ends when one removal is left) is not
    taken, so the count comes out exact. Under contest rules a side that would free a post
    is opened only with a repair: one wall of the open square round that post is closed
    again (the square is a cycle, so nothing is cut off); if that makes a new dead end, it
    joins the queue. Fails when the queue stalls; the caller then redraws (contest) or lets
    the last removal join two dead ends (the documented overshoot).
    """
    adjacency = _free_adjacency(grid.width, grid.height, grid.contest)
    ends = grid.dead_end_cells()
    count = len(ends)
    target = count - removal_target(count, fraction)
    queue = deque(ends[i] for i in rng.permutation(count).tolist())
    stalls = 0
    opened: list[tuple[int, int]] = []
    while count > target and queue and stalls <= len(queue):
        u = queue.popleft()
        if u in grid.exempt or grid.degree(u) != 1:
            continue
        moves = _braid_moves(grid, adjacency, u)
        moves = [m for m in moves if count + m[2] >= target]
        plain = [m for m in moves if m[1] is None]
        if plain:
            moves = plain
        elif moves:
            quiet = [m for m in moves if m[3] == ()]
            moves = quiet or moves
        if not moves:
            queue.append(u)
            stalls += 1
            continue
        stalls = 0
        v, repair, change, new_ends = moves[draws.below(len(moves))]
        grid.set_wall(u, v, 1)
        if repair is not None:
            grid.set_wall(repair[0], repair[1], 0)
        else:
            opened.append((u, v))
        count += change
        queue.extend(new_ends)
    if count == target:
        return True
    if not overshoot or count != target + 1:
        return False
    # Every dead end left borders only dead ends: join two (one more than asked), then close
    # again one earlier braid wall whose closing makes exactly one dead end, if there is one.
    # The perfect maze's walls stay open, so nothing is cut off.
    u = grid.dead_end_cells()[0]
    closed = [v for v in adjacency[u] if not grid.is_open(u, v)]
    grid.set_wall(u, closed[draws.below(len(closed))], 1)
    for p, q in opened:
        joined = (grid.degree(p) == 2) + (grid.degree(q) == 2)
        if joined == 1 and min(grid.degree(p), grid.degree(q)) >= 2:
            grid.set_wall(p, q, 0)
            break
    return True


def _braid_moves(grid: _Grid, adjacency: tuple[tuple[int, ...], ...],
                 u: int) -> list[tuple[int, tuple[int, int] | None, int, tuple[int, ...]]]:
    """Each way to open a closed side of dead end u: (neighbour, wall closed again or None,
    change in the dead-end count, new dead ends), in a fixed order."""
    moves: list[tuple[int, tuple[int, int] | None, int, tuple[int, ...]]] = []
    for v in adjacency[u]:
        if grid.is_open(u, v):
            continue
        freed = grid.contest and grid.opens_a_post(u, v)
        repairs: list[tuple[int, int] | None] = [*grid.square_walls(u, v)] if freed else [None]
        for repair in repairs:
            cells = {u, v} if repair is None else {u, v, *repair}
            before = {c for c in cells if c not in grid.exempt and grid.degree(c) == 1}
            grid.set_wall(u, v, 1)
            if repair is not None:
                grid.set_wall(repair[0], repair[1], 0)
            after = tuple(sorted(c for c in cells if c not in grid.exempt and grid.degree(c) == 1))
            if repair is not None:
                grid.set_wall(repair[0], repair[1], 1)
            grid.set_wall(u, v, 0)
            new_ends = tuple(c for c in after if c not in before)
            moves.append((v, repair, len(after) - len(before), new_ends))
    return moves


# --------------------------------------------------------------------------- labyrinths


def _labyrinth(grid: _Grid, draws: _Draws) -> None:
    w, h = grid.width, grid.height
    if w == 1 or h == 1:
        for u in range(grid.n - 1):
            grid.set_wall(u, u + 1 if w > 1 else u + w, 1)
        return
    _hamiltonian_cycle(grid, draws)
    if not grid.contest and w % 2 and h % 2:
        # Odd cell count: the cycle misses (0, 0); hang it north of (0, 1), where the cycle
        # is cut open on one of (0, 1)'s two sides, chosen at random.
        above = w
        sides = grid.open_neighbours(above)
        grid.set_wall(above, sides[draws.below(len(sides))], 0)
        grid.set_wall(0, above, 1)
        return
    grid.set_wall(0, 1, 0)      # cut the cycle at the start: open to the north only
    if grid.contest:
        _open_room(grid)
        order = _walk(grid, 0)
        position = {u: i for i, u in enumerate(order)}
        cell, inside = max(_room_entrances(grid), key=lambda pair: position[pair[0]])
        grid.set_wall(cell, inside, 1)


def _walk(grid: _Grid, start: int) -> list[int]:
    """The cells of the simple path from ``start`` (a path end), in order."""
    order = [start]
    previous, u = -1, start
    while True:
        nxt = [v for v in grid.open_neighbours(u) if v != previous]
        if not nxt:
            return order
        previous, u = u, nxt[0]
        order.append(u)


def _hamiltonian_cycle(grid: _Grid, draws: _Draws) -> None:
    """Open the walls of a Hamiltonian cycle through every cell (but the room under contest
    rules, and but (0, 0) when both sizes are odd).

    The grid (less an odd first column and row, done last) is tiled with 2x2 blocks, each a
    4-cycle; under contest rules the blocks around the centre room form one region whose own
    cycle rings the room. A uniform spanning tree of the blocks says which neighbours to
    splice: two facing sides swapped for the two walls between them merge two cycles into
    one, and a tree of merges leaves a single cycle (the tree's contour).
    """
    w, h = grid.width, grid.height
    ox, oy = (0, 0) if grid.contest else (w % 2, h % 2)
    bw, bh = (w - ox) // 2, (h - oy) // 2
    node = list(range(bw * bh))             # block (i, j) -> node id
    region: tuple[int, int, int, int] | None = None
    excluded = -1
    if grid.contest:
        region, aligned = _room_region(w, h)
        x0, y0, rw, rh = region
        blocks = [j * bw + i for j in range(y0 // 2, (y0 + rh) // 2)
                  for i in range(x0 // 2, (x0 + rw) // 2)]
        if aligned:
            excluded = blocks[0]
            node[excluded] = -1
            region = None
        else:
            for b in blocks:
                node[b] = blocks[0]

    def cell(x: int, y: int) -> int:
        return y * w + x

    if region is not None:
        _ring_region(grid, *region)
    for j in range(bh):
        for i in range(bw):
            b = j * bw + i
            if node[b] != b or b == excluded:
                continue
            if region is not None and _in_region(region, ox + 2 * i, oy + 2 * j):
                continue
            x, y = ox + 2 * i, oy + 2 * j
            a = cell(x, y)
            grid.east[a] = grid.east[a + w] = 1
            grid.north[a] = grid.north[a + 1] = 1

    # The node graph: one splice per pair of facing block sides in different nodes.
    splices: dict[tuple[int, int], tuple[int, int, str]] = {}
    adjacency_lists: dict[int, list[int]] = {}
    for j in range(bh):
        for i in range(bw):
            b = j * bw + i
            for di, dj, side in ((1, 0, "E"), (0, 1, "N")):
                if i + di >= bw or j + dj >= bh:
                    continue
                c = (j + dj) * bw + i + di
                p, q = node[b], node[c]
                if p < 0 or q < 0 or p == q:
                    continue
                key = (min(p, q), max(p, q))
                if key in splices:
                    continue
                splices[key] = (i, j, side)
                adjacency_lists.setdefault(p, []).append(q)
                adjacency_lists.setdefault(q, []).append(p)
    count = bw * bh
    adjacency = tuple(tuple(adjacency_lists.get(u, ())) for u in range(count))
    nodes = [u for u in range(count) if node[u] == u]
    parent = _wilson(adjacency, nodes, draws)
    for u in nodes:
        v = parent[u]
        if v < 0:
            continue
        i, j, side = splices[(min(u, v), max(u, v))]
        x, y = ox + 2 * i, oy + 2 * j
        if side == "E":
            a, b = cell(x + 1, y), cell(x + 1, y + 1)
            grid.north[a] = 0                      # block's east side
            grid.north[a + 1] = 0                  # neighbour's west side
            grid.east[a] = grid.east[b] = 1
        else:
            a, b = cell(x, y + 1), cell(x + 1, y + 1)
            grid.east[a] = 0                       # block's north side
            grid.east[a + w] = 0                   # neighbour's south side
            grid.north[a] = grid.north[b] = 1
    # Odd leftovers: the first column and then the first row, spliced in as dominoes onto
    # the always-present outer sides of the boundary blocks.
    if ox:
        for y in range(oy, h, 2):
            _domino(grid, cell(1, y), cell(1, y + 1), cell(0, y), cell(0, y + 1))
    if oy:
        for x in range(ox, w, 2):
            _domino(grid, cell(x, 1), cell(x + 1, 1), cell(x, 0), cell(x + 1, 0))


def _domino(grid: _Grid, p: int, q: int, a: int, b: int) -> None:
    """Splice the two free neighbouring cells a, b into the cycle edge p-q (a next to p)."""
    grid.set_wall(p, q, 0)
    grid.set_wall(p, a, 1)
    grid.set_wall(a, b, 1)
    grid.set_wall(b, q, 1)


def _in_region(region: tuple[int, int, int, int], x: int, y: int) -> bool:
    x0, y0, rw, rh = region
    return x0 <= x < x0 + rw and y0 <= y < y0 + rh


def _room_region(width: int, height: int) -> tuple[tuple[int, int, int, int], bool]:
    """The block-aligned region ``(x0, y0, w, h)`` that holds the contest room, and whether it
    is the room itself (both room corners on even coordinates). Otherwise it is the room plus
    a one-cell ring (4x4), or a 4x6 / 6x4 when only one axis is aligned."""
    rx, ry = width // 2 - 1, height // 2 - 1
    if rx % 2 == 0 and ry % 2 == 0:
        return (rx, ry, 2, 2), True
    x0, rw = (rx - 1, 4) if rx % 2 else (rx - 2, 6)
    y0, rh = (ry - 1, 4) if ry % 2 else (ry - 2, 6)
    return (x0, y0, rw, rh), False


def _ring_region(grid: _Grid, x0: int, y0: int, rw: int, rh: int) -> None:
    """Open a cycle through the region's cells outside the room: its perimeter, with the
    cells between perimeter and room (the 4x6 / 6x4 shapes) spliced in as dominoes."""
    w = grid.width

    def cell(x: int, y: int) -> int:
        return (y0 + y) * w + x0 + x

    for x in range(rw - 1):
        grid.set_wall(cell(x, 0), cell(x + 1, 0), 1)
        grid.set_wall(cell(x, rh - 1), cell(x + 1, rh - 1), 1)
    for y in range(rh - 1):
        grid.set_wall(cell(0, y), cell(0, y + 1), 1)
        grid.set_wall(cell(rw - 1, y), cell(rw - 1, y + 1), 1)
    if rh == 6:     # 4 wide: dominoes above and below the room
        _domino(grid, cell(1, 0), cell(2, 0), cell(1, 1), cell(2, 1))
        _domino(grid, cell(1, 5), cell(2, 5), cell(1, 4), cell(2, 4))
    elif rw == 6:   # 6 wide: dominoes left and right of the room
        _domino(grid, cell(0, 1), cell(0, 2), cell(1, 1), cell(1, 2))
        _domino(grid, cell(5, 1), cell(5, 2), cell(4, 1), cell(4, 2))
