"""Generators: each kind's defining property, the contest rules, seeds, and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import InvalidMazeError
from planner.maze.generate import MAZE_KINDS, dead_ends, generate, removal_target
from planner.maze import Heading, Maze, WallState, classic_goals, reachable_cells

SEEDS = st.integers(0, 2**32 - 1)
SIDES = st.integers(1, 12)
BRAID_SIDES = st.integers(2, 12)
EVEN = st.integers(2, 8).map(lambda n: 2 * n)          # 4..16
EVEN_BRAID = st.integers(3, 8).map(lambda n: 2 * n)    # 6..16
FRACTIONS = st.floats(0.0, 1.0, allow_nan=False)
FAST = settings(max_examples=60, deadline=None)


# ------------------------------------------------------------------ helpers


def inner_open(maze: Maze) -> int:
    h, v = maze.horizontal_array(), maze.vertical_array()
    return int((h[1:maze.height] == WallState.OPEN).sum() + (v[:, 1:maze.width] == WallState.OPEN).sum())


def boundary_closed(maze: Maze) -> bool:
    h, v = maze.horizontal_array(), maze.vertical_array()
    return bool((h[0] == WallState.WALL).all() and (h[-1] == WallState.WALL).all()
                and (v[:, 0] == WallState.WALL).all() and (v[:, -1] == WallState.WALL).all())


def degree(maze: Maze, cell: tuple[int, int]) -> int:
    return sum(1 for _ in maze.open_moves(cell))


def connected(maze: Maze) -> bool:
    return len(reachable_cells(maze)) == maze.width * maze.height


def is_simple_path_from_start(maze: Maze, cells: set) -> bool:
    """The open walls among ``cells`` form one simple path starting at the start cell."""
    edges = sum(1 for c in cells for _, n in maze.open_moves(c) if n in cells) // 2
    degrees = [sum(1 for _, n in maze.open_moves(c) if n in cells) for c in cells]
    seen, frontier = {maze.start}, [maze.start]
    while frontier:
        c = frontier.pop()
        for _, n in maze.open_moves(c):
            if n in cells and n not in seen:
                seen.add(n)
                frontier.append(n)
    start_degree = sum(1 for _, n in maze.open_moves(maze.start) if n in cells)
    return (edges == len(cells) - 1 and seen == cells and max(degrees) <= 2
            and start_degree <= 1)


def free_posts(maze: Maze) -> list[tuple[int, int]]:
    """Inner posts (lattice points) with none of their four walls present."""
    h, v = maze.horizontal_array(), maze.vertical_array()
    posts = []
    for py in range(1, maze.height):
        for px in range(1, maze.width):
            walls = (h[py, px - 1], h[py, px], v[py - 1, px], v[py, px])
            if all(w == WallState.OPEN for w in walls):
                posts.append((px, py))
    return posts


def assert_contest_rules(maze: Maze) -> None:
    w, h = maze.size
    assert maze.start == (0, 0)
    for side in (Heading.WEST, Heading.SOUTH, Heading.EAST):
        assert maze.wall((0, 0), side) == WallState.WALL
    assert maze.is_open((0, 0), Heading.NORTH)
    room = classic_goals(w, h)
    assert maze.goals == room and len(room) == 4
    x0, y0 = min(room)
    assert maze.is_open((x0, y0), Heading.EAST) and maze.is_open((x0, y0), Heading.NORTH)
    assert maze.is_open((x0 + 1, y0 + 1), Heading.WEST) and maze.is_open((x0 + 1, y0 + 1), Heading.SOUTH)
    entrances = [(c, d) for c in room for d, n in maze.open_moves(c) if n not in room]
    assert len(entrances) == 1
    assert free_posts(maze) == [(w // 2, h // 2)]
    assert boundary_closed(maze)
    assert room <= reachable_cells(maze)


def interior(maze: Maze) -> set:
    return set(maze.cells()) - set(maze.goals)


# ------------------------------------------------------------------ kinds


@FAST
@given(SIDES, SIDES, SEEDS)
def test_perfect_is_a_spanning_tree(width: int, height: int, seed: int) -> None:
    maze = generate("perfect", width, height, seed=seed)
    assert inner_open(maze) == width * height - 1
    assert connected(maze)
    assert boundary_closed(maze)
    assert maze.goals == classic_goals(width, height) and maze.start == (0, 0)


@FAST
@given(BRAID_SIDES, BRAID_SIDES, SEEDS)
def test_braid_has_no_dead_ends(width: int, height: int, seed: int) -> None:
    maze = generate("braid", width, height, seed=seed)
    assert all(degree(maze, c) >= 2 for c in maze.cells())
    assert dead_ends(maze) == 0
    assert connected(maze)
    assert boundary_closed(maze)


def _open_walls(maze: Maze) -> np.ndarray:
    return np.concatenate([maze.horizontal_array().ravel(), maze.vertical_array().ravel()]) == 0


@FAST
@given(BRAID_SIDES, BRAID_SIDES, SEEDS, FRACTIONS)
def test_partial_braid_removes_the_fraction(width: int, height: int, seed: int,
                                            fraction: float) -> None:
    base = generate("perfect", width, height, seed=seed)
    maze = generate("partial-braid", width, height, seed=seed, braid_fraction=fraction)
    assert not (_open_walls(base) & ~_open_walls(maze)).any()   # only walls removed
    before = dead_ends(base)
    expected = before - removal_target(before, fraction)
    if min(width, height) >= 5:
        assert dead_ends(maze) == expected
    else:   # documented: when it is impossible, one more goes
        assert dead_ends(maze) in (expected, expected - 1)
    assert connected(maze)
    assert boundary_closed(maze)


def test_removal_target_rounds_half_up() -> None:
    assert removal_target(5, 0.5) == 3
    assert removal_target(4, 0.5) == 2
    assert removal_target(3, 0.5) == 2
    assert removal_target(7, 0.0) == 0
    assert removal_target(7, 1.0) == 7


@pytest.mark.parametrize("fraction", [0.0, 1.0])
def test_partial_braid_extremes(fraction: float) -> None:
    perfect = generate("perfect", 10, 10, seed=3)
    braid = generate("partial-braid", 10, 10, seed=3, braid_fraction=fraction)
    if fraction == 0.0:
        assert braid == perfect
    else:
        assert dead_ends(braid) == 0


@FAST
@given(SIDES, SIDES, SEEDS)
def test_labyrinth_is_one_path_through_every_cell(width: int, height: int, seed: int) -> None:
    maze = generate("labyrinth", width, height, seed=seed)
    assert is_simple_path_from_start(maze, set(maze.cells()))
    assert boundary_closed(maze)
    if width * height > 1:
        assert maze.is_open((0, 0), Heading.NORTH if height > 1 else Heading.EAST)
        assert degree(maze, (0, 0)) == 1


# ------------------------------------------------------------------ contest rules


@pytest.mark.parametrize("kind", MAZE_KINDS)
@pytest.mark.parametrize("seed", range(4))
def test_contest_16x16(kind: str, seed: int) -> None:
    maze = generate(kind, 16, 16, seed=seed, contest=True)
    assert_contest_rules(maze)
    _assert_contest_kind(kind, maze)


@FAST
@given(st.sampled_from(MAZE_KINDS), EVEN, EVEN, SEEDS)
def test_contest_rules_hold_at_even_sizes(kind: str, width: int, height: int, seed: int) -> None:
    if kind in ("braid", "partial-braid"):
        width, height = max(width, 6), max(height, 6)
    maze = generate(kind, width, height, seed=seed, contest=True)
    assert_contest_rules(maze)
    _assert_contest_kind(kind, maze)


def _assert_contest_kind(kind: str, maze: Maze) -> None:
    cells = maze.width * maze.height
    assert connected(maze)
    if kind == "perfect":
        # a tree once the room is one node: (cells - 3) nodes, plus the room's 4 inner walls
        assert inner_open(maze) == cells - 4 + 4
    elif kind == "braid":
        assert dead_ends(maze, contest=True) == 0
        assert all(degree(maze, c) >= 2 for c in interior(maze) - {(0, 0)})
    elif kind == "labyrinth":
        assert is_simple_path_from_start(maze, interior(maze))


@FAST
@given(EVEN_BRAID, EVEN_BRAID, SEEDS, FRACTIONS)
def test_contest_partial_braid_removes_the_fraction(width: int, height: int, seed: int,
                                                    fraction: float) -> None:
    base = generate("perfect", width, height, seed=seed, contest=True)
    maze = generate("partial-braid", width, height, seed=seed, contest=True,
                    braid_fraction=fraction)
    assert_contest_rules(maze)
    before = dead_ends(base, contest=True)
    assert dead_ends(maze, contest=True) == before - removal_target(before, fraction)


def test_contest_mazes_pass_maze_check() -> None:
    from planner.maze import check, formats
    for kind in MAZE_KINDS:
        maze = generate(kind, 16, 16, seed=11, contest=True)
        problems = check.check_maze(formats.ParsedMaze(maze, "text"))
        assert problems == (), (kind, problems)


# ------------------------------------------------------------------ seeds


@FAST
@given(st.sampled_from(MAZE_KINDS), SIDES, SIDES, SEEDS, st.booleans())
def test_same_seed_same_maze(kind: str, width: int, height: int, seed: int, contest: bool) -> None:
    if contest:
        width, height = 2 * max(3, (width + 1) // 2), 2 * max(3, (height + 1) // 2)
    elif kind in ("braid", "partial-braid"):
        width, height = max(width, 2), max(height, 2)
    a = generate(kind, width, height, seed=seed, contest=contest)
    b = generate(kind, width, height, seed=seed, contest=contest)
    assert a == b


@pytest.mark.parametrize("kind", MAZE_KINDS)
def test_different_seeds_differ(kind: str) -> None:
    mazes = {generate(kind, 8, 8, seed=s).horizontal + generate(kind, 8, 8, seed=s).vertical
             for s in range(10)}
    assert len(mazes) == 10


def test_known_seed_is_stable() -> None:
    """Pins seed 0: a change here changes every maze the seeds produced (bump on purpose)."""
    maze = generate("perfect", 4, 4, seed=0)
    assert maze.horizontal.hex() + maze.vertical.hex() == _PINNED


_PINNED = ("01010101000000000100000101000000010101010100000001010101"
           "010101000101010100010001")


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize("args, message", [
    (("twisty", 8, 8), "unknown maze kind"),
    (("perfect", 0, 8), "outside"),
    (("perfect", 65, 8), "outside"),
    (("braid", 1, 8), "at least 2x2"),
    (("partial-braid", 5, 1), "at least 2x2"),
])
def test_bad_arguments(args: tuple, message: str) -> None:
    with pytest.raises(InvalidMazeError, match=message):
        generate(*args, seed=0)


@pytest.mark.parametrize("kind, size, message", [
    ("perfect", (7, 8), "even width and height"),
    ("labyrinth", (2, 2), "at least 4x4"),
    ("braid", (4, 4), "at least 6x6"),
])
def test_bad_contest_sizes(kind: str, size: tuple[int, int], message: str) -> None:
    with pytest.raises(InvalidMazeError, match=message):
        generate(kind, *size, seed=0, contest=True)


def test_bad_seed_and_fraction() -> None:
    with pytest.raises(InvalidMazeError, match="seed"):
        generate("perfect", 4, 4, seed=-1)
    with pytest.raises(InvalidMazeError, match="fraction"):
        generate("partial-braid", 4, 4, seed=0, braid_fraction=1.5)


def test_every_size_of_each_kind_works_or_says_why() -> None:
    for kind in MAZE_KINDS:
        for width in (1, 2, 3, 64):
            for height in (1, 2, 3, 64):
                try:
                    maze = generate(kind, width, height, seed=1)
                except InvalidMazeError as error:
                    assert kind in ("braid", "partial-braid") and min(width, height) == 1, error
                else:
                    assert maze.size == (width, height) and connected(maze)


# ------------------------------------------------------------------ CLI


def _main(argv: list[str]) -> int:
    from micromouse.cli import main
    return main(argv)


def test_cli_prints_text_without_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert _main(["maze", "generate", "--kind", "perfect", "--size", "4x4", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert len(out.strip().splitlines()) == 9


def test_cli_writes_file_and_json(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    from planner.maze import formats
    path = tmp_path / "m.maz"
    code = _main(["maze", "generate", "--kind", "braid", "--size", "16x16", "--seed", "5",
                  "--contest", "-o", str(path), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["kind"] == "braid" and summary["size"] == [16, 16] and summary["seed"] == 5
    assert summary["dead_ends"] == 0 and summary["output"] == str(path)
    loaded = formats.load_maze(path)
    expected = generate("braid", 16, 16, seed=5, contest=True)
    assert loaded.horizontal == expected.horizontal and loaded.vertical == expected.vertical


@pytest.mark.parametrize("argv, fragment", [
    (["--kind", "perfect", "--size", "4by4"], "WxH"),
    (["--kind", "perfect", "--size", "0x4"], "1..64"),
    (["--kind", "wobbly", "--size", "4x4"], "invalid choice"),
    (["--kind", "braid", "--size", "4x4", "--braid-fraction", "2"], "0..1"),
])
def test_cli_rejects_bad_arguments(argv: list[str], fragment: str,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        _main(["maze", "generate", *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err


def test_cli_reports_impossible_contest_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert _main(["maze", "generate", "--kind", "braid", "--size", "4x4", "--contest"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("micromouse:") and "6x6" in err and "\n" not in err


def test_cli_kinds_match_the_generator() -> None:
    from micromouse.commands.maze import generate as maze_generate
    assert maze_generate.KINDS == MAZE_KINDS
