"""check_maze: each problem code, found where it is and only there."""

from __future__ import annotations

import pytest
from hypothesis import given, settings

from planner.maze.check import CheckReport, check_maze, posts_without_wall
from planner.maze.formats import ParsedMaze, dump_maze, parse_maze
from planner.maze import Heading, Maze, WallState, reachable_cells
from planner.maze.problems import (CODES, NO_ROUTE, OPEN_BOUNDARY, POST_WITHOUT_WALL,
                              START_NOT_ENCLOSED, UNKNOWN_BOUNDARY, UNKNOWN_WALLS,
                              WALL_DISAGREEMENT, Problem)
from strategies import mazes
from samples import CLEAN



def codes(problems: tuple[Problem, ...]) -> list[str]:
    return [p.code for p in problems]


def check_text(text: str) -> tuple[Problem, ...]:
    return check_maze(parse_maze(text.encode()))


def test_clean_maze_has_no_problems_and_centre_post_is_exempt() -> None:
    maze = parse_maze(CLEAN.encode()).maze
    assert maze.goals == frozenset({(1, 1), (1, 2), (2, 1), (2, 2)})
    assert check_text(CLEAN) == ()


def test_post_without_wall_is_found_outside_the_goal() -> None:
    lines = CLEAN.splitlines()
    lines[5] = "|   |           |"                  # drop the east wall of (2, 1)
    problems = check_text("\n".join(lines))
    assert codes(problems) == [POST_WITHOUT_WALL]
    assert problems[0].cells == ((3, 1),)


def test_every_post_inside_a_big_goal_area_is_exempt() -> None:
    maze = Maze.empty(5, 5, goals=[(x, y) for x in range(1, 4) for y in range(1, 4)])
    bare = posts_without_wall(maze)
    assert (2, 2) not in bare and (3, 3) not in bare     # inside the 3x3 goal
    assert (1, 1) in bare and (4, 4) in bare             # corners of it touch non-goal cells
    assert len(bare) == 16 - 4


def test_unknown_walls_next_to_a_post_do_not_make_it_bare() -> None:
    maze = Maze.empty(3, 3, inner=WallState.UNKNOWN)
    assert posts_without_wall(maze) == ()
    problems = check_maze(ParsedMaze(maze, "text"))
    assert UNKNOWN_WALLS in codes(problems)
    unknown = next(p for p in problems if p.code == UNKNOWN_WALLS)
    assert "12 walls" in unknown.message and len(unknown.cells) == 9


def test_open_and_unknown_boundary() -> None:
    lines = CLEAN.splitlines()
    lines[0] = "o---o   o---o---o"               # north wall of (1, 3) missing
    lines[3] = lines[3][:-1] + "."             # east wall of (3, 2) unknown
    problems = check_text("\n".join(lines))
    assert codes(problems)[:2] == [OPEN_BOUNDARY, UNKNOWN_BOUNDARY]
    assert problems[0].cells == ((1, 3),) and problems[1].cells == ((3, 2),)
    assert "1 outer wall is missing" in problems[0].message


def test_no_route_is_reported_with_start_and_goals() -> None:
    walled = CLEAN.replace("o   o---o   o   o", "o---o---o   o   o")
    problems = check_text(walled)
    assert NO_ROUTE in codes(problems)
    no_route = next(p for p in problems if p.code == NO_ROUTE)
    assert no_route.cells[0] == (0, 0)
    assert "no route from start (0,0)" in no_route.message


def test_start_not_enclosed() -> None:
    maze = Maze.empty(4, 4)
    problems = check_maze(ParsedMaze(maze, "maz"))
    assert START_NOT_ENCLOSED in codes(problems)
    assert next(p for p in problems if p.code == START_NOT_ENCLOSED).cells == ((0, 0),)


def test_format_problems_come_first() -> None:
    cells = bytearray(dump_maze(Maze.empty(16, 16), "maz"))
    cells[3] |= 0x02
    problems = check_maze(parse_maze(bytes(cells)))
    assert problems[0].code == WALL_DISAGREEMENT


def test_report_json_and_ok() -> None:
    parsed = parse_maze(CLEAN.encode())
    report = CheckReport("clean.txt", parsed, check_maze(parsed))
    assert report.ok
    doc = report.to_json()
    assert doc["size"] == [4, 4] and doc["format"] == "text" and doc["heading"] == "N"
    assert doc["goals"] == [[1, 1], [1, 2], [2, 1], [2, 2]] and doc["problems"] == []
    broken = CheckReport("x", error="x: empty file")
    assert not broken.ok and broken.to_json() == {"maze": "x", "ok": False,
                                                  "error": "x: empty file"}


@settings(max_examples=60, deadline=None)
@given(mazes(min_size=1, max_size=8, unknown=True))
def test_no_route_exactly_when_no_goal_is_reachable(maze: Maze) -> None:
    problems = check_maze(ParsedMaze(maze, "text"))
    assert set(codes(problems)) <= set(CODES)
    reachable = reachable_cells(maze)
    assert (NO_ROUTE in codes(problems)) == (not (reachable & maze.goals))
    assert (UNKNOWN_WALLS in codes(problems)) == maze.has_unknown_walls()
    assert OPEN_BOUNDARY not in codes(problems)           # the strategy closes the boundary


def test_start_heading_faces_the_open_side() -> None:
    maze = parse_maze(CLEAN.encode()).maze
    assert maze.start_heading == Heading.NORTH


def test_start_heading_never_faces_out_through_an_open_boundary() -> None:
    maze = parse_maze(b"o   o---o\n| S   G |\no---o---o\n").maze
    assert maze.start_heading == Heading.EAST
    problems = check_maze(ParsedMaze(maze, "text"))
    assert codes(problems) == [OPEN_BOUNDARY, START_NOT_ENCLOSED]


def test_no_route_messages_write_cells_as_every_command_does() -> None:
    from planner.errors import NoRouteError
    from planner.words import cells_text
    from planner.plan import no_route_reason, plan

    maze = Maze.empty(4, 4).with_walls([((0, 0), Heading.NORTH, WallState.WALL),
                                        ((0, 0), Heading.EAST, WallState.WALL)])
    reason = no_route_reason(maze)
    assert f"start (0,0) to the goal {cells_text(maze.goals)}" in reason and "[" not in reason
    for planner in ("bfs", "fastest"):
        with pytest.raises(NoRouteError) as info:
            plan(maze, planner, timing="classic")
        assert "[" not in str(info.value) and "(0,0)" in str(info.value)
    assert cells_text([(2, 1), (1, 2), (1, 1)], limit=2) == "(1,1) (1,2) and 1 more"
