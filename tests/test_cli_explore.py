"""`micromouse explore` through the real entry point."""

import json

import pytest

from micromouse.cli import main
from planner.maze.formats import save_maze
from planner.maze.generate import generate
from planner.maze import Heading, Maze, WallState

KEYS = {"maze", "strategy", "success", "search_time_s", "return_time_s", "explore_time_s",
        "cells_visited", "fast_run_time_s", "optimal_fast_run_time_s"}


@pytest.fixture
def maze_file(tmp_path):
    path = tmp_path / "m8.txt"
    save_maze(generate("partial-braid", 8, 8, seed=11, contest=True), path)
    return path


@pytest.mark.parametrize("strategy", ["floodfill", "fastest"])
def test_explore_json_has_exactly_the_issue_names(maze_file, capsys, strategy):
    assert main(["explore", str(maze_file), "--strategy", strategy, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) == KEYS
    assert result["strategy"] == strategy and result["success"] is True
    assert result["fast_run_time_s"] == pytest.approx(result["optimal_fast_run_time_s"])
    assert 0 < result["search_time_s"] <= result["explore_time_s"]
    assert 1 < result["cells_visited"] <= 64


def test_explore_text_and_png(maze_file, tmp_path, capsys):
    picture = tmp_path / "explore.png"
    assert main(["explore", str(maze_file), "--profile", "pivot", "--timing", "stuart",
                 "--png", str(picture)]) == 0
    text = capsys.readouterr().out
    assert "explore (until proven)" in text and "wrote" in text
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_explore_reports_an_unreachable_goal_with_status_1(tmp_path, capsys):
    walls = [((1, 1), heading, WallState.WALL) for heading in Heading]
    path = tmp_path / "shut.txt"
    save_maze(Maze.empty(4, 4, goals=[(1, 1)]).with_walls(walls), path)
    assert main(["explore", str(path), "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["success"] is False and result["search_time_s"] is None


def test_explore_bad_input_is_one_line(tmp_path, maze_file, capsys):
    assert main(["explore", str(tmp_path / "missing.txt")]) == 2
    assert main(["explore", str(maze_file), "--sensors", "front,up"]) == 2
    assert main(["explore", str(maze_file), "--png", str(tmp_path / "explore.gif")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("micromouse: ") for line in err)
