"""Parity with kerikun11's StepMapSlalom on its own contest mazes.

:func:`library_cost` is the library's cost model searched from scratch, in the library's own
terms (cells, the walls between them, moves as sequences of walls crossed; nothing of the
planner's lattice): on every kerikun maze the planner with the library's move set must give
exactly its optimum.

Reference costs were measured with the library (ms, its integer 2 ms units). The preset
``kerikun-halfsize`` keeps the library's per-edge rounding, so on its move set
(``kerikun-fast``: the diagonal profile without the search turn) the planner must give the
library's cost exactly, or less where the library's search is not exact; with the full
``diagonal`` profile it must never be above it.
"""

from __future__ import annotations

import heapq
import math

import pytest

from planner.errors import NoRouteError
from planner.route.fastest import plan_fastest
from planner.timing.program import time_program
from planner.timing import load_timing, replace_params
from requirements import need_module, unavailable
from shared_corpus import corpus_path

REFERENCE_MS = {
    "16MM2012CX": 10136, "16MM2013CX": 13552, "16MM2015CX": 12486, "16MM2017CX": 16222,
    "16MM2018CX": 11216, "16MM2017HX_pre": 8666, "21MM2015HX_Taiwan": 12916,
    "32MM2008HX": 11856, "32MM2011HX": 9218, "32MM2012HX": 21478, "32MM2018HX": 27350,
    "32MM2023HX": 15596,
}
BETTER_THAN_LIBRARY = {"16MM2017HX_pre", "32MM2011HX"}  # the library's search is not exact here

_N, _E, _S, _W = (0, 1), (1, 0), (0, -1), (-1, 0)
_TURN_MS = {"F45": 257, "F90": 375, "F135": 465, "F180": 563, "FV90": 388}  # at 420 mm/s


def _floor2(ms: float, rounded: bool = True) -> float:
    """The library keeps costs as integers in 2 ms units, each edge rounded down."""
    return math.floor(ms / 2 + 1e-9) * 2.0 if rounded else ms


def _straight_ms(n: int, segment_mm: float, am: float, vm: float, vs: float = 420.0) -> float:
    d = n * segment_mm
    if d < (vm * vm - vs * vs) / am:
        return 2000.0 * (math.sqrt(vs * vs + am * d) - vs) / am
    return 1000.0 * (am * d + (vm - vs) ** 2) / (am * vm)


def library_cost(maze, rounded: bool = True) -> float | None:
    """The least cost (ms) of a fast run under kerikun11's StepMapSlalom model: start at the
    start cell facing its heading, end in a goal cell on an orthogonal heading, every edge
    at the turn speed, known-open walls only (``rounded=False``: the physical times, not
    rounded to the library's 2 ms units). ``None`` where no goal is reachable.

    Nodes: ``("a", cell, h)`` in a cell facing ``h``; ``("d", cell, c, e)`` on the wall on
    side ``c`` of ``cell``, about to cross it, heading diagonally ``c + e``. Moves, by the
    walls they cross (``s`` the side turned to): ST n cells; F45 the wall ahead, then the
    wall on side s is where it stands; F90 ahead then s; F135 ahead, s, then it stands on
    the back wall; F180 ahead, s, back. From a diagonal: cross, then D n alternates the two
    components; F45 out crosses ``e`` and faces it; F135 out crosses ``e`` then ``-c`` and
    faces ``-c``; V90 crosses ``e`` and stands on the ``-c`` wall of that cell (rounding the
    post between), heading ``e - c``."""
    w, h_ = maze.width, maze.height
    maze = maze.known()
    horizontal, vertical = maze.horizontal_array(), maze.vertical_array()

    def inside(cell):
        return 0 <= cell[0] < w and 0 <= cell[1] < h_

    def open_(cell, d):
        x, y = cell
        nxt = (x + d[0], y + d[1])
        if not (inside(cell) and inside(nxt)):
            return False
        if d[0] == 0:
            return horizontal[max(y, nxt[1]), x] == 0
        return vertical[y, max(x, nxt[0])] == 0

    def step(cell, d):
        return (cell[0] + d[0], cell[1] + d[1])

    def sides(d):
        return ((-d[1], d[0]), (d[1], -d[0]))  # left, right

    def back(d):
        return (-d[0], -d[1])

    along = [_floor2(_straight_ms(n, 90.0, 4200.0, 1500.0), rounded) for n in range(2 * max(w, h_) + 2)]
    diag = [_floor2(_straight_ms(n, 45.0 * math.sqrt(2.0), 3600.0, 1200.0), rounded)
            for n in range(4 * max(w, h_) + 4)]
    turn = {k: _floor2(v, rounded) for k, v in _TURN_MS.items()}

    def moves(node):
        if node[0] == "a":
            _, cell, h = node
            ahead = cell
            for n in range(1, len(along)):
                if not open_(ahead, h):
                    break
                ahead = step(ahead, h)
                yield ("a", ahead, h), along[n]
            if not open_(cell, h):
                return
            b = step(cell, h)
            for s in sides(h):
                if open_(b, s):
                    yield ("d", b, s, h), turn["F45"]
                    c = step(b, s)
                    yield ("a", c, s), turn["F90"]
                    if open_(c, back(h)):
                        yield ("d", c, back(h), s), turn["F135"]
                        yield ("a", step(c, back(h)), back(h)), turn["F180"]
            return
        _, cell, c, e = node
        b = step(cell, c)  # across the wall the node stands on
        here, cross, other = b, e, c
        for n in range(1, len(diag)):
            if not open_(here, cross):
                break
            yield ("d", here, cross, other), diag[n]
            here, cross, other = step(here, cross), other, cross
        if open_(b, e):
            nxt = step(b, e)
            yield ("a", nxt, e), turn["F45"]
            if open_(nxt, back(c)):
                yield ("a", step(nxt, back(c)), back(c)), turn["F135"]
                yield ("d", nxt, back(c), e), turn["FV90"]

    heading = maze.start_heading
    start = ("a", maze.start, (heading.dx, heading.dy))
    goals = set(maze.goals)
    best = {start: 0.0}
    queue = [(0.0, 0, start)]
    tie = 1
    while queue:
        cost, _, node = heapq.heappop(queue)
        if cost > best[node]:
            continue
        if node[0] == "a" and node[1] in goals:
            return cost
        for nxt, edge in moves(node):
            if cost + edge < best.get(nxt, math.inf):
                best[nxt] = cost + edge
                heapq.heappush(queue, (cost + edge, tie, nxt))
                tie += 1
    return None


@pytest.fixture(scope="module")
def kerikun_dir(corpus):
    return corpus_path(corpus / "kerikun11-micromouse-maze-data" / "data")


@pytest.mark.parametrize("name", sorted(REFERENCE_MS))
def test_diagonal_profile_matches_or_beats_the_library(kerikun_dir, name):
    from planner.maze.formats import load_maze

    maze = load_maze(kerikun_dir / f"{name}.maze")
    model = load_timing("kerikun-halfsize")
    reference = REFERENCE_MS[name]
    library_set = plan_fastest(maze, model, "kerikun-fast")
    ms = library_set.time_s * 1000
    if name in BETTER_THAN_LIBRARY:
        assert ms < reference - 2
    else:
        assert ms == pytest.approx(reference, abs=1e-6)
    full = plan_fastest(maze, model, "diagonal")
    assert full.time_s * 1000 <= reference + 1e-6
    assert full.time_s <= library_set.time_s + 1e-12
    assert time_program(full.program, model).time_s == full.time_s


def test_every_kerikun_maze_plans_or_says_no_route(kerikun_dir):
    from planner.maze.formats import load_maze

    model = load_timing("kerikun-halfsize")
    planned = 0
    for path in sorted(kerikun_dir.glob("*.maze")):
        maze = load_maze(path)
        try:
            plan = plan_fastest(maze, model, "diagonal")
        except NoRouteError:
            continue
        planned += 1
        assert plan.route.end in maze.goals
    assert planned >= len(REFERENCE_MS)


def _assert_library_optimum(maze, name: str) -> float | None:
    """The planner with the library's move set against :func:`library_cost`, with the
    library's 2 ms rounding and without it; the rounded optimum (ms) or ``None``."""
    model = load_timing("kerikun-halfsize")
    found = None
    for m, rounded in ((model, True), (replace_params(model, quantum_s=0.0), False)):
        expected = library_cost(maze, rounded)
        try:
            ms = plan_fastest(maze, m, "kerikun-fast").time_s * 1000
        except NoRouteError:
            assert expected is None, name
            continue
        assert ms == pytest.approx(expected, abs=1e-6), (name, rounded)
        found = expected if rounded else found
    return found


def test_library_move_set_equals_the_library_cost_model_on_every_kerikun_maze(kerikun_dir):
    """The planner (``kerikun-halfsize`` with the library's move set) against the library's
    cost model searched independently: equal on every maze, the contest mazes with a measured
    library cost among them."""
    from planner.maze.formats import load_maze

    checked = 0
    for path in sorted(kerikun_dir.glob("*.maze")):
        expected = _assert_library_optimum(load_maze(path), path.stem)
        if expected is None:
            continue
        if path.stem in REFERENCE_MS and path.stem not in BETTER_THAN_LIBRARY:
            assert expected == REFERENCE_MS[path.stem]
        checked += 1
    assert checked >= len(REFERENCE_MS)


def test_no_v90_bounce_beats_the_library_model(corpus):
    """japan13, where a V90 that bounced off a wall midpoint (issue 7) planned 16 ms below
    the library model's optimum (7254 against 7270 ms)."""
    from planner.maze.formats import load_maze

    path = corpus_path(corpus / "micromouseonline-mazefiles" / "classic") / "japan13.txt"
    assert _assert_library_optimum(load_maze(path), path.stem) == 7270.0


@pytest.mark.parametrize("preset,profile", [("kerikun-halfsize", "diagonal"), ("kerikun-halfsize", "pivot"),
                                            ("stuart", "smooth"), ("classic", "diagonal")])
def test_compiled_and_scipy_searches_agree_on_every_kerikun_maze(kerikun_dir, preset, profile):
    from planner.route import fastest
    from planner.maze.formats import load_maze
    from planner.timing.profiles import get_profile

    need_module("numba")
    if not fastest._use_kernel():
        unavailable("the planner's compiled kernel is off (MICROMOUSE_PLANNER=scipy, or no writable numba cache)")
    model = load_timing(preset)
    for path in sorted(kerikun_dir.glob("*.maze")):
        maze = load_maze(path).known()
        try:
            expected = fastest._plan(maze, model, get_profile(profile), compiled=False).time_s
        except NoRouteError:
            expected = None
        try:
            found = plan_fastest(maze, model, profile).time_s
        except NoRouteError:
            found = None
        assert (found is None) == (expected is None), path.stem
        if found is not None:
            assert found == pytest.approx(expected, abs=1e-9), path.stem
