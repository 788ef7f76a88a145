"""The Maze value type: walls stored once, immutable, compared by value."""

import numpy as np
import pytest

from planner.errors import InvalidMazeError
from planner.maze import Heading, Maze, WallState, classic_goals


def test_a_wall_reads_the_same_from_both_sides():
    maze = Maze.empty(3, 2).with_walls([((0, 0), Heading.EAST, WallState.WALL),
                                        ((1, 1), Heading.SOUTH, WallState.UNKNOWN)])
    assert maze.wall((0, 0), Heading.EAST) == maze.wall((1, 0), Heading.WEST) == WallState.WALL
    assert maze.wall((1, 1), Heading.SOUTH) == maze.wall((1, 0), Heading.NORTH) == WallState.UNKNOWN
    assert maze.wall((2, 0), Heading.WEST) == WallState.OPEN


def test_boundary_is_walled_by_default_and_every_size_from_1_to_64_builds():
    for w, h in [(1, 1), (2, 3), (64, 64), (64, 1)]:
        maze = Maze.empty(w, h)
        assert all(maze.wall((x, 0), Heading.SOUTH) == WallState.WALL for x in range(w))
        assert all(maze.wall((w - 1, y), Heading.EAST) == WallState.WALL for y in range(h))
    for w, h in [(0, 4), (65, 2), (4, 65)]:
        with pytest.raises(InvalidMazeError):
            Maze.empty(w, h)


def test_frozen_hashable_and_equal_by_value():
    a = Maze.empty(4, 4)
    b = Maze.empty(4, 4)
    assert a == b and hash(a) == hash(b)
    with pytest.raises(AttributeError):
        a.width = 5  # type: ignore[misc]
    c = a.with_walls([((0, 0), Heading.NORTH, WallState.WALL)])
    assert c != a and a.is_open((0, 0), Heading.NORTH)


def test_arrays_are_read_only_views():
    maze = Maze.empty(2, 2)
    with pytest.raises(ValueError):
        maze.horizontal_array()[1, 0] = 1


def test_classic_goal_rule():
    assert classic_goals(16, 16) == {(7, 7), (7, 8), (8, 7), (8, 8)}
    assert classic_goals(9, 9) == {(4, 4)}
    assert classic_goals(1, 1) == {(0, 0)}
    assert Maze.empty(16, 16).goals == classic_goals(16, 16)


def test_start_heading_faces_the_open_side():
    walls = [((0, 0), Heading.NORTH, WallState.WALL)]
    assert Maze.empty(4, 4).start_heading == Heading.NORTH
    maze = Maze.empty(4, 4).with_walls(walls)
    assert maze.replace(start=(0, 0)).start_heading == Heading.EAST
    assert maze.replace(start=(3, 3)).start_heading == Heading.SOUTH


def test_known_turns_unknown_walls_into_walls():
    maze = Maze.empty(2, 2, inner=WallState.UNKNOWN)
    assert maze.has_unknown_walls() and not maze.known().has_unknown_walls()
    assert maze.known().wall((0, 0), Heading.EAST) == WallState.WALL


def test_bad_arguments_are_typed_errors():
    with pytest.raises(InvalidMazeError):
        Maze.empty(4, 4, start=(4, 0))
    with pytest.raises(InvalidMazeError):
        Maze.empty(4, 4, goals=[(9, 9)])
    with pytest.raises(InvalidMazeError):
        Maze.from_arrays(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(InvalidMazeError):
        Maze.from_arrays(np.full((3, 2), 7), np.zeros((2, 3)))


def test_heading_arithmetic():
    assert Heading.NORTH.right == Heading.EAST and Heading.NORTH.left == Heading.WEST
    assert Heading.EAST.back == Heading.WEST
    assert Heading.between((1, 1), (1, 0)) == Heading.SOUTH
    with pytest.raises(InvalidMazeError):
        Heading.between((0, 0), (1, 1))
