"""``micromouse maze check``: the report per file, the exit status, --json, and bad files
getting one line on stderr without stopping the others or showing a traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from micromouse.cli import main
from micromouse.exit_codes import EXIT_OK, EXIT_PROBLEMS, EXIT_USER_ERROR
from planner.maze.formats import dump_maze, parse_maze
from planner.maze import Maze
from samples import CLEAN

ROOT = Path(__file__).resolve().parents[1]



@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    """A clean maze, a maze with problems, and one of each kind of unreadable file."""
    made = {
        "clean": ("clean.txt", CLEAN.encode()),
        "blank": ("blank.maz", dump_maze(Maze.empty(16, 16), "maz")),
        "empty": ("empty.txt", b""),
        "ragged": ("ragged.txt", CLEAN.replace("| S |           |", "| S |").encode()),
        "binary": ("binary.dat", bytes(range(256)) * 3),
        "not-text": ("latin1.txt", CLEAN.replace("S", "\xe9").encode("latin-1")),
    }
    paths = {}
    for key, (name, data) in made.items():
        paths[key] = tmp_path / name
        paths[key].write_bytes(data)
    huge = tmp_path / "huge.txt"
    with open(huge, "wb") as file:
        file.truncate(50 * 1024 * 1024)
    paths["huge"] = huge
    paths["missing"] = tmp_path / "missing.txt"
    paths["directory"] = tmp_path
    return paths


def test_clean_file_reports_everything_and_exits_0(files, capsys) -> None:
    assert main(["maze", "check", str(files["clean"])]) == EXIT_OK
    out, err = capsys.readouterr()
    assert err == ""
    assert out.splitlines() == [
        f"{files['clean']}: 4x4 text, start (0,0) facing north, "
        "goals (1,1) (1,2) (2,1) (2,2)",
        "  ok",
        "  note: no goal is marked (G): the classic centre goal is assumed",
        "1 file: 1 clean, 0 with problems, 0 unreadable"]


def test_problems_are_listed_and_exit_1(files, capsys) -> None:
    assert main(["maze", "check", str(files["clean"]), str(files["blank"])]) == EXIT_PROBLEMS
    out, _ = capsys.readouterr()
    assert f"{files['blank']}: 16x16 maz, start (0,0) facing north" in out
    assert "  post-without-wall: " in out and "  start-not-enclosed: " in out
    assert out.count("  ok") == 1


def test_unreadable_files_get_one_line_each_and_the_rest_are_still_checked(files, capsys) -> None:
    bad = ["empty", "ragged", "binary", "not-text", "huge", "missing", "directory"]
    argv = ["maze", "check", str(files["clean"])] + [str(files[k]) for k in bad] \
        + [str(files["blank"])]
    assert main(argv) == EXIT_USER_ERROR
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert len(lines) == len(bad)
    for key, line in zip(bad, lines):
        assert line.startswith(f"micromouse: {files[key]}"), line
    assert f"{files['ragged']}:8:6: ragged line" in err
    assert f"{files['not-text']}:8:3: " in err and "not text" in err
    assert "too large" in err and "no such file" in err and "is a directory" in err
    assert out.count("  ok") == 1 and f"{files['blank']}: 16x16 maz" in out


def test_json_lists_every_file(files, capsys) -> None:
    argv = ["maze", "check", "--json", str(files["clean"]), str(files["blank"])]
    assert main(argv) == EXIT_PROBLEMS
    out, err = capsys.readouterr()
    result = json.loads(out)
    clean, blank = result["files"]
    assert result["summary"] == {"checked": 2, "clean": 1, "with_problems": 1, "unreadable": 0,
                                 "allowed": []}
    assert clean == {"maze": str(files["clean"]), "ok": True, "format": "text", "rules": "classic",
                     "size": [4, 4], "start": [0, 0], "heading": "N",
                     "goals": [[1, 1], [1, 2], [2, 1], [2, 2]], "problems": [],
                     "notes": ["no goal is marked (G): the classic centre goal is assumed"]}
    assert blank["ok"] is False and blank["format"] == "maz"
    assert {p["code"] for p in blank["problems"]} == {"post-without-wall", "start-not-enclosed"}
    assert all(set(p) == {"code", "message", "cells", "allowed"} for p in blank["problems"])
    assert err == ""


def test_json_exit_status_without_unreadable_files(files, capsys) -> None:
    assert main(["maze", "check", "--json", str(files["clean"])]) == EXIT_OK
    assert main(["maze", "check", "--json", str(files["blank"])]) == EXIT_PROBLEMS
    capsys.readouterr()


def test_allow_relaxes_a_rule_but_still_reports_it(files, capsys) -> None:
    blank = str(files["blank"])
    assert main(["maze", "check", blank, "--allow", "post-without-wall"]) == EXIT_PROBLEMS
    assert main(["maze", "check", blank, "--allow", "post-without-wall",
                 "--allow", "start-not-enclosed"]) == EXIT_OK
    out = capsys.readouterr().out
    assert "  post-without-wall (allowed): " in out
    assert out.splitlines()[-1] == "1 file: 1 clean, 0 with problems, 0 unreadable"


def test_a_marked_goal_gets_no_note(tmp_path, capsys) -> None:
    marked = CLEAN.replace("|   |       |   |", "|   | G   G |   |").replace(
        "|   |       |   |\no   o---o", "|   | G   G |   |\no   o---o")
    assert marked != CLEAN
    path = tmp_path / "marked.txt"
    path.write_text(marked)
    main(["maze", "check", "--json", str(path)])
    assert json.loads(capsys.readouterr().out)["files"][0]["notes"] == []


def test_no_route_is_reported(tmp_path, capsys) -> None:
    walled = CLEAN.replace("o   o---o   o   o", "o---o---o   o   o")
    assert parse_maze(walled.encode()).maze.size == (4, 4)
    path = tmp_path / "walled.txt"
    path.write_text(walled)
    assert main(["maze", "check", str(path)]) == EXIT_PROBLEMS
    assert "  no-route: no route from start (0,0)" in capsys.readouterr().out


def test_module_entry_point_shows_no_traceback(files) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-m", "micromouse", "maze", "check",
                           str(files["ragged"]), str(files["binary"]), str(files["clean"])],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=60)
    assert done.returncode == EXIT_USER_ERROR
    assert "Traceback" not in done.stderr
    assert len(done.stderr.splitlines()) == 2
    assert str(files["ragged"]) in done.stderr and str(files["binary"]) in done.stderr
    assert "  ok" in done.stdout
