"""The fastest-time planner: geometry, self-consistency, and exactness by brute force.

The brute force here is independent of the planner's graph: it walks programs command by
command with :func:`planner.maze.lattice.command_steps`, checks walls against the maze's own
arrays, times each program incrementally with :func:`planner.timing.duration` (checked
against :func:`time_program` whenever it improves). It prunes only by the time bound and
by prefix dominance: a prefix that reaches the same situation (pose, speed, and the
straight still waiting for its exit speed) no sooner than another prefix did has the same
possible continuations, so it cannot lead to a faster program.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.commands import Command, Op, parse_program
from planner.errors import InvalidMazeError, NoRouteError, TimingModelError
from planner.route.fastest import fastest_on_route, plan_fastest
from planner.timing.program import time_program
from planner.maze.lattice import command_steps, start_pose, trace
from planner.maze import Heading, Maze, WallState
from planner.timing.profiles import PROFILES, get_profile
from planner.route.search import bfs
from planner.timing import MotionContext, load_timing, try_duration
from requirements import need_module, unavailable
from strategies import mazes

PRESETS = ("stuart", "kerikun-halfsize", "classic")


def _end(pose, command):
    steps, heading = command_steps(command, pose)
    return (pose[0] + sum(s[0] for s in steps), pose[1] + sum(s[1] for s in steps), heading)


# --------------------------------------------------------------------------- geometry

def test_turn_geometry_from_a_cell_centre_facing_north():
    centre = (1, 1, 0)  # cell (0, 0)
    assert _end(centre, Command(Op.TURN90_RIGHT)) == (3, 3, 2)   # centre of (1, 1), east
    assert _end(centre, Command(Op.SEARCH90_LEFT)) == (-1, 1, 6)  # turns in its cell
    assert _end(centre, Command(Op.TURN180_RIGHT)) == (3, 1, 4)  # centre of (1, 0), south
    assert _end(centre, Command(Op.TURN45_RIGHT)) == (2, 3, 1)   # wall west of (1, 1), NE
    assert _end(centre, Command(Op.TURN135_RIGHT)) == (3, 2, 3)  # wall south of (1, 1), SE
    assert _end(centre, Command(Op.FORWARD, 3)) == (1, 7, 0)
    assert _end(centre, Command(Op.PIVOT_LEFT)) == (1, 1, 6)
    assert command_steps(Command(Op.DIAGONAL, 1), centre) is None
    assert command_steps(Command(Op.V90_LEFT), centre) is None


def test_diagonal_moves_and_exits_mirror_the_entries():
    on_wall = (2, 3, 1)  # after F45R from (0, 0): wall west of (1, 1), heading NE
    assert _end(on_wall, Command(Op.DIAGONAL, 2)) == (4, 5, 1)
    assert _end(on_wall, Command(Op.TURN45_LEFT)) == (3, 5, 0)      # into (1, 2), north
    assert command_steps(Command(Op.TURN45_RIGHT), on_wall) is None  # wrong side of the cell
    assert command_steps(Command(Op.V90_RIGHT), on_wall) is None  # would bounce off (3, 4)
    assert _end(on_wall, Command(Op.V90_LEFT)) == (2, 5, 7)  # across (3, 4), round post (2, 4)
    assert _end((3, 4, 1), Command(Op.V90_RIGHT)) == (5, 4, 3)  # across (4, 5), round (4, 4)
    assert _end(on_wall, Command(Op.TURN135_LEFT)) == (1, 5, 6)
    # every exit walked backwards is an entry
    for cmd in (Command(Op.TURN45_LEFT), Command(Op.TURN135_LEFT)):
        x, y, d = _end(on_wall, cmd)
        back = (x, y, (d + 4) % 8)
        entry = Command(cmd.op.mirrored)
        assert _end(back, entry) == (2, 3, 5)


def test_trace_rejects_walls_and_lists_route_cells():
    maze = Maze.empty(3, 3, goals=[(2, 2)])
    points, pose = trace(parse_program("F45R D1 F45R"), maze)
    assert pose == (5, 5, 2)
    from planner.route import route_of
    assert route_of(points, Heading.NORTH).cells == ((0, 0), (0, 1), (1, 1), (1, 2), (2, 2))
    closed = maze.with_walls([((0, 0), Heading.NORTH, WallState.WALL)])
    with pytest.raises(InvalidMazeError):
        trace(parse_program("F2"), closed)


# --------------------------------------------------------------------------- planner basics

def test_open_maze_plans_and_times_consistently():
    maze = Maze.empty(6, 6)
    for preset in PRESETS:
        model = load_timing(preset)
        for name in PROFILES:
            plan = plan_fastest(maze, model, name)
            assert plan.route.start == maze.start and plan.route.end in maze.goals
            again = time_program(plan.program, model)
            assert again.time_s == plan.time_s
            assert sum(t for _, t in plan.breakdown) == pytest.approx(plan.time_s)
            assert all(get_profile(name).allows(c.op) for c in plan.program)


def test_no_route_is_a_typed_error():
    maze = Maze.empty(3, 3, inner=WallState.WALL, goals=[(2, 2)])
    for name in PROFILES:
        with pytest.raises(NoRouteError):
            plan_fastest(maze, load_timing("classic"), name)


def test_start_in_goal_is_an_empty_program():
    maze = Maze.empty(2, 2, goals=[(0, 0)])
    plan = plan_fastest(maze, load_timing("classic"), "smooth")
    assert plan.program == () and plan.time_s == 0.0 and plan.route.cells == ((0, 0),)


def test_unknown_walls_count_as_walls():
    maze = Maze.empty(1, 3, inner=WallState.UNKNOWN, goals=[(0, 2)])
    with pytest.raises(NoRouteError):
        plan_fastest(maze, load_timing("stuart"), "pivot")


def test_profile_turn_missing_from_model_is_a_timing_error(tmp_path):
    from planner.timing import replace_params
    model = load_timing("classic")
    lean = replace_params(model, turns=tuple(t for t in model.turns if t[0] != "F135"))
    with pytest.raises(TimingModelError):
        plan_fastest(Maze.empty(3, 3), lean, "diagonal")
    assert plan_fastest(Maze.empty(3, 3), lean, "smooth").time_s > 0


# --------------------------------------------------------------------------- brute force

def _lattice_open(maze: Maze, x: int, y: int) -> bool:
    """Independent wall lookup on the half-cell lattice, from the maze's own arrays."""
    if not (0 <= x <= 2 * maze.width and 0 <= y <= 2 * maze.height):
        return False
    if x % 2 == 1 and y % 2 == 1:
        return True
    if x % 2 == 0 and y % 2 == 1:
        return maze.vertical_array()[(y - 1) // 2, x // 2] == WallState.OPEN
    if x % 2 == 1 and y % 2 == 0:
        return maze.horizontal_array()[y // 2, (x - 1) // 2] == WallState.OPEN
    return False


def _walk(maze: Maze, pose, command):
    """The pose after ``command``, walked independently of the planner; None if blocked."""
    walked = command_steps(command, pose)
    if walked is None:
        return None
    x, y = pose[0], pose[1]
    for dx, dy in walked[0]:
        x, y = x + dx, y + dy
        if not _lattice_open(maze, x, y):
            return None
    return (x, y, walked[1])


def brute_force(maze: Maze, model, profile_name: str, bound: float) -> float:
    """The least time of any program (no two straights in a row, STOP only when moving)
    from the start to a goal centre, searched exhaustively below ``bound``."""
    maze = maze.known()
    profile = get_profile(profile_name)
    ops = sorted(profile.ops, key=lambda op: op.value)
    kmax = 2 * max(maze.width, maze.height)
    goals = {(2 * x + 1, 2 * y + 1) for x, y in maze.goals}
    best = [math.inf]
    eps = 1e-9

    def finish(time, program):
        if time < best[0]:
            timed = time_program(program, model)
            assert timed.time_s == pytest.approx(time, abs=1e-9)
            best[0] = time

    def search(pose, speed, pending, committed, program, seen):
        diag = pose[2] % 2 == 1
        if (pose[0], pose[1]) in goals and pose[2] % 2 == 0:
            if pending is not None:
                cmd, entry, diag_p = pending
                t = try_duration(cmd, MotionContext(entry, model.end_speed, None, diag_p), model)
                if math.isfinite(t):
                    finish(committed + t, program)
            elif speed <= model.end_speed:
                finish(committed, program)
        for op in ops:
            if op.is_straight and pending is not None:
                continue
            base = committed
            here = speed
            if pending is not None:
                cmd, entry, diag_p = pending
                exit_ = model.entry_speed(Command(op))
                t = try_duration(cmd, MotionContext(entry, exit_, None, diag_p), model)
                if not math.isfinite(t):
                    continue
                base += t
                here = exit_
            if base > min(best[0], bound) + eps:
                continue
            if op.is_straight:
                for k in range(1, kmax + 1):
                    for v in model.cruise_speeds(op):
                        top = model.straight(op).top_speed
                        ask = None if v is None or min(v, top) == top else v
                        cmd = Command(op, k, ask)
                        end = _walk(maze, pose, cmd)
                        if end is None:
                            break
                        key = ("p", end, cmd, here, diag)
                        if seen.get(key, math.inf) <= base:
                            continue
                        seen[key] = base
                        search(end, None, (cmd, here, diag), base, program + [cmd], seen)
                continue
            if op == Op.STOP and here == 0:
                continue
            cmd = Command(op)
            end = _walk(maze, pose, cmd)
            if end is None:
                continue
            t = try_duration(cmd, MotionContext(here, 0.0, None, diag), model)
            if not math.isfinite(t) or base + t > min(best[0], bound) + eps:
                continue
            after = model.exit_speed(cmd, here, 0.0)
            key = (end, after)
            if seen.get(key, math.inf) <= base + t:
                continue
            seen[key] = base + t
            search(end, after, None, base + t, program + [cmd], seen)

    start = start_pose(maze)
    search(start, model.start_speed, None, 0.0, [], {(start, model.start_speed): 0.0})
    return best[0]


def goal_reachable(maze: Maze, model, profile_name: str) -> bool:
    """Whether any program reaches a goal centre (search over pose, speed and a pending
    straight, ignoring time): the brute force's check where the planner finds no route."""
    maze = maze.known()
    ops = get_profile(profile_name).ops
    goals = {(2 * x + 1, 2 * y + 1) for x, y in maze.goals}
    kmax = 2 * max(maze.width, maze.height)
    start = (start_pose(maze), model.start_speed, None)
    seen = {start}
    frontier = [start]

    while frontier:
        pose, speed, pending = frontier.pop()
        diag = pose[2] % 2 == 1
        if (pose[0], pose[1]) in goals and pose[2] % 2 == 0:
            if pending is None and speed <= model.end_speed:
                return True
            if pending is not None and math.isfinite(try_duration(
                    pending[0], MotionContext(pending[1], model.end_speed, None, pending[2]), model)):
                return True
        for op in ops:
            if op.is_straight and pending is not None:
                continue
            here = speed
            if pending is not None:
                exit_ = model.entry_speed(Command(op))
                if not math.isfinite(try_duration(pending[0], MotionContext(pending[1], exit_, None, pending[2]), model)):
                    continue
                here = exit_
            if op.is_straight:
                for k in range(1, kmax + 1):
                    cmd = Command(op, k)
                    end = _walk(maze, pose, cmd)
                    if end is None:
                        break
                    state = (end, None, (cmd, here, diag))
                    if state not in seen:
                        seen.add(state)
                        frontier.append(state)
                continue
            if op == Op.STOP and here == 0:
                continue
            cmd = Command(op)
            end = _walk(maze, pose, cmd)
            if end is None:
                continue
            state = (end, model.exit_speed(cmd, here, 0.0), None)
            if state not in seen:
                seen.add(state)
                frontier.append(state)
    return False


def _generated_maze(kind: str, size: int, seed: int) -> Maze:
    from planner.maze.generate import generate
    return generate(kind, size, size, seed=seed)


@st.composite
def small_mazes(draw):
    """Random small mazes: hypothesis walls, or one of the generator's four kinds."""
    try:
        from planner.maze.generate import MAZE_KINDS
    except ImportError:  # the generator is not there yet
        MAZE_KINDS = ()
    if MAZE_KINDS and draw(st.booleans()):
        kind = draw(st.sampled_from(MAZE_KINDS))
        size = draw(st.integers(2, 5))
        try:
            return _generated_maze(kind, size, draw(st.integers(0, 10_000)))
        except InvalidMazeError:
            pass
    return draw(mazes(min_size=1, max_size=5))


def _check_exact(maze: Maze, preset: str, profile: str) -> None:
    model = load_timing(preset)
    try:
        plan = plan_fastest(maze, model, profile)
    except NoRouteError:
        assert not goal_reachable(maze, model, profile)
        return
    points, _ = trace(plan.program, maze.known())  # the plan is a real walk
    from planner.route import route_of
    assert route_of(points, maze.start_heading) == plan.route  # and its route a checked Route
    assert time_program(plan.program, model).time_s == plan.time_s
    found = brute_force(maze, model, profile, plan.time_s)
    assert found == pytest.approx(plan.time_s, abs=1e-9), (found, plan.time_s)


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("profile", tuple(PROFILES))
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(maze=small_mazes())
def test_planner_equals_brute_force(preset, profile, maze):
    _check_exact(maze, preset, profile)


@pytest.mark.parametrize("kind", ("perfect", "braid", "partial-braid", "labyrinth"))
@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("profile", tuple(PROFILES))
def test_planner_equals_brute_force_on_each_maze_kind(kind, preset, profile):
    for seed in range(3):
        try:
            maze = _generated_maze(kind, 4, seed)
        except InvalidMazeError:
            continue
        _check_exact(maze, preset, profile)


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("profile", tuple(PROFILES))
@settings(max_examples=30, deadline=None)
@given(maze=mazes(min_size=2, max_size=8))
def test_fastest_never_slower_than_the_bfs_route(preset, profile, maze):
    model = load_timing(preset)
    try:
        route = bfs(maze.known())
    except NoRouteError:
        return
    try:
        best = plan_fastest(maze, model, profile)
        on_route = fastest_on_route(maze, route, model, profile)
    except NoRouteError:  # the route needs a turn the profile lacks (a U-turn at the start)
        assert profile != "pivot"
        return
    assert best.time_s <= on_route.time_s + 1e-9
    if profile == "pivot":
        assert best.time_s <= time_program(route.pivot_program(), model).time_s + 1e-9


def test_stuart_reproduces_the_seed_runs_with_the_bfs_pivot_program():
    model = load_timing("stuart")
    assert time_program(parse_program("F13"), model).time_s == pytest.approx(13 * 0.7753958, abs=1e-6)


# --------------------------------------------------------------------------- compare, headline

HEADLINE = __import__("pathlib").Path(__file__).resolve().parents[1] / "mazes" / "headline.txt"


def test_headline_maze_reproduces_the_seed_runs():
    from planner.maze.formats import load_maze

    maze = load_maze(HEADLINE)
    model = load_timing("stuart")
    route = bfs(maze)
    assert (route.moves, route.turns) == (13, 11)
    shortest = time_program(route.pivot_program(), model).time_s
    fastest = plan_fastest(maze, model, "pivot")
    assert (fastest.route.moves, fastest.route.turns) == (21, 3)
    assert shortest == pytest.approx(30.264, abs=1e-6)
    assert fastest.time_s == pytest.approx(21.788, abs=1e-6)
    assert fastest.time_s / shortest == pytest.approx(0.72, abs=0.005)


def test_compare_and_summary():
    from planner.route.compare import compare_maze, summarise

    model = load_timing("classic")
    rows = [compare_maze(Maze.empty(n, n), model, "diagonal", f"empty{n}") for n in (4, 6, 8)]
    rows.append(compare_maze(Maze.empty(3, 3, inner=WallState.WALL, goals=[(2, 2)]), model, "smooth", "closed"))
    assert rows[-1].fastest is None and rows[-1].saved_s is None
    for row in rows[:-1]:
        assert row.saved_s >= -1e-12 and row.bfs.time_s >= row.fastest.time_s
    summary = summarise(rows)
    assert summary.maze_count == 4 and summary.compared == 3
    assert summary.max_saved_s == max(r.saved_s for r in rows[:-1])
    assert summary.as_json()["compared"] == 3


def test_compare_cli(tmp_path, capsys):
    import json

    from micromouse.cli import main

    bad = tmp_path / "bad.txt"
    bad.write_text("not a maze\n")
    code = main(["compare", str(HEADLINE), str(bad), str(tmp_path / "missing.maz"),
                 "--timing", "stuart", "--json"])
    captured = capsys.readouterr()
    assert code == 2
    assert json.loads(captured.out) == {"error": f"{bad}:1:1: stray character 'n': a maze file "
                                        "starts with a post ('o' or '+') of an ASCII grid, or a "
                                        "number of an mms .num list", "file": str(bad)}
    assert len(captured.err.strip().splitlines()) == 2
    assert main(["compare", str(HEADLINE), "--timing", "stuart", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [m["maze"] for m in report["mazes"]] == [str(HEADLINE)]
    assert report["mazes"][0]["saved_s"] == pytest.approx(30.264 - 21.788, abs=1e-6)
    assert main(["compare", str(HEADLINE), "--timing", "classic", "--profile", "smooth"]) == 0
    text = capsys.readouterr().out
    assert "headline.txt" in text and "median" in text


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_gaps_in_the_outer_boundary_are_never_a_way_out(profile):
    """A maze whose outer boundary is all open: every planned command stays on the maze
    (``trace`` rejects a walk off the lattice) and the plan times as planned."""
    model = load_timing("kerikun-halfsize")
    h = np.zeros((4, 3), np.uint8)
    v = np.zeros((3, 4), np.uint8)
    h[1, 1] = v[1, 1] = WallState.WALL
    maze = Maze.from_arrays(h, v, start=(0, 0), goals=[(2, 2)], start_heading=Heading.NORTH)
    plan = plan_fastest(maze, model, profile)
    trace(plan.program, maze)
    assert time_program(plan.program, model).time_s == pytest.approx(plan.time_s)


# --------------------------------------------------------------------------- walk properties

def _every_command_of_every_profile():
    from planner.timing.profiles import EXTRA_PROFILES

    ops = {op for profile in (*PROFILES.values(), *EXTRA_PROFILES.values()) for op in profile.ops}
    for op in sorted(ops, key=lambda o: o.value):
        for count in ((1, 2, 3) if op.is_straight else (1,)):
            yield Command(op, count)


_POSES = [(11, 13, d) for d in (0, 2, 4, 6)] + [(x, y, d) for x, y in ((10, 13), (11, 12))
                                                 for d in (1, 3, 5, 7)]


@pytest.mark.parametrize("command", list(_every_command_of_every_profile()), ids=str)
def test_no_command_revisits_a_lattice_point_or_touches_a_post(command):
    for pose in _POSES:
        walk = command_steps(command, pose)
        if walk is None:
            continue
        x, y = pose[0], pose[1]
        points = [(x, y)]
        for dx, dy in walk[0]:
            assert abs(dx) + abs(dy) == 1
            x, y = x + dx, y + dy
            points.append((x, y))
        assert len(set(points)) == len(points), (command.text, pose, points)
        assert not any(px % 2 == 0 and py % 2 == 0 for px, py in points), (command.text, pose)


@pytest.mark.parametrize("op", (Op.V90_LEFT, Op.V90_RIGHT))
def test_a_v90_crosses_its_apex_wall_and_rounds_the_post_between_entry_and_exit(op):
    """kerikun11's V90: one diagonal step onto the apex wall, across it, and out at 90
    degrees round the post that lies halfway between the entry and the exit wall. Of the
    two sides only the one that crosses the apex wall exists (the other bounces back into
    the cell it came from)."""
    possible = 0
    for pose in _POSES[4:]:
        walk = command_steps(Command(op), pose)
        if walk is None:
            continue
        possible += 1
        steps, heading = walk
        assert heading == (pose[2] + op.eighths) % 8
        x, y = pose[0] + sum(s[0] for s in steps), pose[1] + sum(s[1] for s in steps)
        assert (pose[0] + x) % 4 == 0 and (pose[1] + y) % 4 == 0  # the midpoint is a post
        assert steps[1] == steps[2]  # straight across the apex wall
    assert possible == 4  # from each diagonal heading, one of the two wall classes


def test_v90_bounce_of_issue_7_is_not_a_command():
    """The planner's ``D5 FV90R D6`` on a contest maze walked (5,22) (5,23) (4,23) (5,23)
    (5,24): back into the cell it came from."""
    assert command_steps(Command(Op.V90_RIGHT), (5, 22, 7)) is None  # NW, apex (4, 23)
    assert _end((5, 22, 7), Command(Op.V90_LEFT)) == (3, 22, 5)  # across (4, 23), round (4, 22)


def test_turns_of_a_diagonal_route_are_its_turning_commands():
    """Issue 7: ``F45R D59 F45R`` on an open 32x32 reported 61 turns (the cells' zig-zag)."""
    from planner.plan import plan

    outcome = plan(Maze.empty(32, 32, goals=[(31, 31)]), "fastest", timing="kerikun-halfsize",
                   profile="diagonal")
    assert outcome.program == parse_program("F45R D59 F45R")
    assert (outcome.moves, outcome.turns, outcome.turn_degrees) == (62, 2, 90)
    assert outcome.as_json("m")["turns"] == 2 and outcome.as_json("m")["turn_degrees"] == 90
    best = plan_fastest(Maze.empty(32, 32, goals=[(31, 31)]), load_timing("kerikun-halfsize"), "diagonal")
    assert (best.turns, best.turn_degrees) == (2, 90)


# --------------------------------------------------------------------------- the two searches

def _scipy_plan(maze, model, profile):
    from planner.route import fastest

    return fastest._plan(maze, model, get_profile(profile), compiled=False)


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("profile", (*PROFILES, "kerikun-fast"))
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(maze=small_mazes())
def test_compiled_search_equals_the_scipy_graph(preset, profile, maze):
    """The numba kernel (the default) and the numpy graph searched by scipy (the fallback
    where numba is missing) find the same least time, or both no route."""
    from planner.route import fastest

    need_module("numba")
    if not fastest._use_kernel():
        unavailable("the planner's compiled kernel is off (MICROMOUSE_PLANNER=scipy, or no writable numba cache)")
    model = load_timing(preset)
    try:
        expected = _scipy_plan(maze, model, profile)
    except NoRouteError:
        with pytest.raises(NoRouteError):
            plan_fastest(maze, model, profile)
        return
    plan = plan_fastest(maze, model, profile)
    assert plan.time_s == pytest.approx(expected.time_s, abs=1e-9)
    assert time_program(plan.program, model).time_s == plan.time_s
    points, _ = trace(plan.program, maze.known())
    from planner.route import route_of
    assert route_of(points, maze.start_heading) == plan.route


# --------------------------------------------------------------------------- one visit to the timing model

def _timing_visits(plan):
    """The functions of planner/timing/ that ``plan()`` calls from outside planner/timing/."""
    import sys
    from pathlib import Path

    import planner

    root = str(Path(planner.__file__).resolve().parent)
    timing = str(Path(root) / "timing")
    visits = []

    def hook(frame, event, arg):
        if event != "call" or not frame.f_code.co_filename.startswith(timing):
            return
        back = frame.f_back
        if back is None or not back.f_code.co_filename.startswith(timing):
            visits.append(f"{Path(frame.f_code.co_filename).name}:{frame.f_code.co_name}")

    old = sys.getprofile()
    sys.setprofile(hook)
    try:
        plan()
    finally:
        sys.setprofile(old)
    return visits


@pytest.mark.parametrize("compiled", (True, False))
def test_a_plan_asks_the_timing_model_once(compiled):
    """Both searches weigh every edge with the timing model's tables, asked in one call (a
    fresh model, so no table is cached), and read them without calling back into timing."""
    from planner.route import fastest
    from planner.timing import replace_params

    if compiled and not fastest._use_kernel():
        unavailable("the planner's compiled kernel is off (MICROMOUSE_PLANNER=scipy, or no writable numba cache)")
    model = replace_params(load_timing("classic"), overhead_s=0.001 if compiled else 0.002)
    from planner.maze.formats import load_maze

    maze = load_maze(HEADLINE)
    visits = _timing_visits(lambda: fastest._plan(maze, model, "diagonal", compiled=compiled))
    assert visits == ["tables.py:motion_tables"]
