"""`micromouse plan`, `maze show` and `demo` through the real entry point."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from micromouse.cli import main
from planner.maze.formats import save_maze
from planner.maze import Heading, Maze, WallState

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def corridor(tmp_path):
    """A 4x4 serpentine: the only route snakes north, south, north, south."""
    walls = [((1, y), Heading.WEST, WallState.WALL) for y in range(3)]
    walls += [((2, y), Heading.WEST, WallState.WALL) for y in range(1, 4)]
    walls += [((3, y), Heading.WEST, WallState.WALL) for y in range(3)]
    maze = Maze.empty(4, 4, goals=[(3, 0)]).with_walls(walls)
    path = tmp_path / "corridor.txt"
    save_maze(maze, path)
    return path


def test_plan_json_has_the_names_scripts_rely_on(corridor, capsys):
    assert main(["plan", str(corridor), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert {"planner", "moves", "turns", "time_s", "route", "program"} <= result.keys()
    assert result["planner"] == "bfs" and result["time_s"] is None
    assert result["route"][0] == [0, 0] and result["route"][-1] == [3, 0]
    assert result["program"] == "F3 R F1 R F3 L F1 L F3 R F1 R F3"
    assert result["moves"] == 15 and result["turns"] == 6


def test_plan_text(corridor, capsys):
    assert main(["plan", str(corridor), "--planner", "dijkstra"]) == 0
    out = capsys.readouterr().out
    assert "15 moves, 6 turns" in out and "program: F3 R F1 R F3 L F1 L F3 R F1 R F3" in out


def test_no_route_is_one_line_and_exit_2(tmp_path, capsys):
    maze = Maze.empty(4, 4).with_walls([((0, 0), Heading.NORTH, WallState.WALL),
                                        ((0, 0), Heading.EAST, WallState.WALL)])
    save_maze(maze, tmp_path / "shut.txt")
    assert main(["plan", str(tmp_path / "shut.txt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no route" in err[0]


def test_missing_file_names_the_file(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "nope.txt")]) == 2
    assert "nope.txt" in capsys.readouterr().err


def test_show_draws_the_route(corridor, capsys):
    assert main(["maze", "show", str(corridor), "--route"]) == 0
    out = capsys.readouterr().out.split("bfs:")[0]
    assert out.count("^") == 6 and out.count("v") == 6 and "*" in out


def test_show_png(corridor, tmp_path):
    png = tmp_path / "pic.png"
    assert main(["maze", "show", str(corridor), "--route", "--png", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_python_dash_m_runs_without_traceback(tmp_path):
    (tmp_path / "bad.txt").write_text("+---+\n| x |\n+---+\n")
    done = subprocess.run([sys.executable, "-m", "micromouse", "plan", str(tmp_path / "bad.txt")],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and "bad.txt" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_bfs_with_timing_runs_its_route_as_fast_as_the_profile_allows(capsys):
    headline = str(ROOT / "mazes" / "headline.txt")
    assert main(["plan", headline, "--timing", "stuart", "--json"]) == 0
    shortest = json.loads(capsys.readouterr().out)
    assert main(["plan", headline, "--planner", "fastest", "--timing", "stuart", "--json"]) == 0
    fastest = json.loads(capsys.readouterr().out)
    assert (shortest["moves"], shortest["turns"]) == (13, 11)
    assert (fastest["moves"], fastest["turns"]) == (21, 3)
    assert fastest["time_s"] / shortest["time_s"] == pytest.approx(0.72, abs=0.01)
    assert sum(step["time_s"] for step in fastest["breakdown"]) == pytest.approx(fastest["time_s"])
    assert main(["plan", headline, "--timing", "kerikun-halfsize", "--profile", "diagonal", "--json"]) == 0
    diagonal = json.loads(capsys.readouterr().out)
    assert diagonal["route"] == shortest["route"] and "D" in diagonal["program"]


def test_demo_writes_its_picture(tmp_path, capsys):
    png = tmp_path / "demo.png"
    assert main(["demo", "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "fastest / shortest time: 0.720" in out and png.stat().st_size > 1000


def test_plan_rl_rolls_out_the_shipped_policy_and_is_never_faster_than_fastest(tmp_path, capsys):
    from planner.maze.generate import generate

    path = tmp_path / "m16.txt"
    save_maze(generate("braid", 16, 16, seed=3, contest=True), path)
    assert main(["plan", str(path), "--planner", "rl", "--json"]) == 0
    rl = json.loads(capsys.readouterr().out)
    assert main(["plan", str(path), "--planner", "fastest", "--timing", rl["timing"], "--json"]) == 0
    fastest = json.loads(capsys.readouterr().out)
    assert rl["planner"] == "rl" and rl["profile"] == "pivot"
    assert rl["route"][0] == [0, 0] and tuple(rl["route"][-1]) in {(7, 7), (7, 8), (8, 7), (8, 8)}
    assert rl["time_s"] >= fastest["time_s"] - 1e-9


def test_plan_policy_needs_the_rl_planner(corridor, capsys):
    assert main(["plan", str(corridor), "--policy", "general"]) == 2
    assert "rl planner only" in capsys.readouterr().err


def test_one_turn_is_not_one_turns(capsys) -> None:
    from planner.plan import plan
    from planner.maze.formats import load_maze

    open16 = str(Path(__file__).resolve().parents[1] / "mazes" / "open16.txt")
    assert main(["plan", open16, "--planner", "bfs"]) == 0
    out = capsys.readouterr().out
    assert "bfs: 30 moves, 1 turn\n" in out and "1 turns" not in out
    assert plan(load_maze(open16), "bfs").summary.startswith("bfs: 30 moves, 1 turn")
