"""The CLI defects found by trying every README command from outside (issue 7), each pinned."""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cli_run import run_json
from micromouse.cli import build_parser, main
from planner.maze.formats import save_maze
from planner.maze import Heading, Maze, WallState

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = str(ROOT / "mazes" / "headline.txt")
PRESET = ROOT / "planner" / "timing" / "presets" / "classic.toml"



def test_demo_times_the_bfs_route_with_the_chosen_profile(tmp_path, capsys) -> None:
    png = str(tmp_path / "d.png")
    _, demo = run_json(["demo", "--profile", "smooth", "--json", "--png", png], capsys)
    _, planned = run_json(["plan", HEADLINE, "--timing", "stuart", "--profile", "smooth",
                           "--json"], capsys)
    assert demo["bfs"]["time_s"] == planned["time_s"]
    assert demo["bfs"]["program"] == planned["program"]
    assert demo["time_ratio"] == pytest.approx(demo["fastest"]["time_s"] / planned["time_s"])


def test_every_make_target_runs_a_file_that_exists() -> None:
    makefile = (ROOT / "Makefile").read_text()
    for script in re.findall(r"\.venv/bin/python (\S+\.py)", makefile):
        assert (ROOT / script).is_file(), script


@pytest.mark.parametrize("name, message", [
    ("pic.txt", "must end in .png"),
    ("pic", "must end in .png"),
    ("/proc/x.png", "cannot write"),
    ("/proc/no-such-folder/x.png", "cannot create its folder /proc/no-such-folder"),
])
def test_show_png_refuses_or_names_the_path_in_one_line(name, message, capsys) -> None:
    assert main(["maze", "show", HEADLINE, "--png", name]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and name in err[0] and message in err[0]


def test_show_png_writes_exactly_the_path_and_creates_its_folders_anywhere(tmp_path, monkeypatch,
                                                                           capsys) -> None:
    (tmp_path / "here").mkdir()
    monkeypatch.chdir(tmp_path / "here")
    assert main(["maze", "show", HEADLINE, "--png", "sub/dir/pic.png"]) == 0
    assert (tmp_path / "here" / "sub" / "dir" / "pic.png").is_file()
    assert capsys.readouterr().out.strip() == "wrote sub/dir/pic.png"
    # a folder outside the current one is created too, as every tool a user knows does
    assert main(["maze", "generate", "-o", "../elsewhere/deep/m.txt"]) == 0
    assert (tmp_path / "elsewhere" / "deep" / "m.txt").is_file()


def test_compare_json_has_no_nan_and_names_the_reason(tmp_path, capsys) -> None:
    unknown = Maze.empty(4, 4)
    unknown = unknown.with_walls([((x, y), d, WallState.UNKNOWN) for x in range(4)
                                  for y in range(4) for d in (Heading.NORTH, Heading.EAST)
                                  if (d == Heading.NORTH and y < 3) or (d == Heading.EAST and x < 3)])
    path = tmp_path / "unknown.txt"
    save_maze(unknown, path)
    code = main(["compare", str(path), "--json"])
    text = capsys.readouterr().out
    assert "NaN" not in text and code == 1
    result = json.loads(text)
    assert result["summary"]["median_saved_s"] is None
    reason = result["mazes"][0]["reason"]
    assert "known-open walls" in reason and "unknown walls" in reason and "profile" not in reason


def test_compare_reports_each_maximum_with_its_maze(tmp_path, capsys) -> None:
    _, result = run_json(["compare", HEADLINE, "--json"], capsys)
    summary = result["summary"]
    assert summary["max_saved_s_maze"] == HEADLINE == summary["max_saved_fraction_maze"]


def test_timing_file_errors_name_the_file_line_and_key(tmp_path, capsys) -> None:
    text = PRESET.read_text()
    cases = {
        "neg.toml": (text.replace("accel = 8.0", "accel = -8.0"), "orthogonal.accel"),
        "pivot.toml": (text.replace("time90_s = 0.25", "time90_s = -1"), "pivot.time90_s"),
        "big.toml": (text.replace("cell_m = 0.18", 'cell_m = "big"'), "cell_m"),
    }
    for name, (body, key) in cases.items():
        path = tmp_path / name
        path.write_text(body)
        line = next(i for i, row in enumerate(body.splitlines(), 1)
                    if row.split("=")[0].strip() == key.split(".")[-1]
                    and (key == "cell_m" or "-" in row))
        assert main(["plan", HEADLINE, "--planner", "fastest", "--timing", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"micromouse: {path}:{line}: {key}: "), err
        assert "classic" not in err


def test_the_timing_format_is_documented_key_by_key() -> None:
    doc = (ROOT / "docs" / "timing.md").read_text()
    import tomllib
    data = tomllib.loads(PRESET.read_text())
    for key, value in data.items():
        assert f"`{key}`" in doc or f"[{key}]" in doc or f"[{key}." in doc, key
        if isinstance(value, dict) and key != "turns":
            for inner in value:
                assert f"`{inner}`" in doc, f"{key}.{inner}"


def test_no_route_names_the_file_the_same_way_in_every_command(tmp_path, capsys) -> None:
    shut = Maze.empty(4, 4).with_walls([((0, 0), Heading.NORTH, WallState.WALL),
                                        ((0, 0), Heading.EAST, WallState.WALL)])
    path = tmp_path / "shut.txt"
    save_maze(shut, path)
    assert main(["plan", str(path)]) == 2
    plan_line = capsys.readouterr().err.strip()
    assert plan_line.startswith(f"micromouse: {path}: no route from start (0,0)")
    assert main(["compare", str(path)]) == 1
    out = capsys.readouterr().out
    assert f"{path}: no route from start (0,0)" in out
    assert plan_line.split(f"{path}: ", 1)[1] in out


@pytest.mark.parametrize("argv, words", [
    (["plan", HEADLINE, "--turn-cost", "2"], "dijkstra"),
    (["plan", HEADLINE, "--planner", "fastest", "--turn-cost", "2"], "dijkstra"),
    (["plan", HEADLINE, "--profile", "diagonal"], "timing model"),
    (["maze", "show", HEADLINE, "--route", "dijkstra", "--compare", "--png", "x.png"], "--route"),
    (["maze", "show", HEADLINE, "--compare"], "--png"),
])
def test_an_option_that_would_be_ignored_is_refused(argv, words, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def _parsers(parser: argparse.ArgumentParser, name: str = "micromouse"):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def test_help_is_plain_text_and_every_option_says_what_it_does() -> None:
    for name, parser in _parsers(build_parser()):
        assert "``" not in (parser.description or ""), name
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction,
                                   argparse._VersionAction)):
                continue
            assert action.help, f"{name}: {action.option_strings or action.dest} has no help"
            assert "``" not in action.help, name


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert re.fullmatch(r"micromouse \S+\n", capsys.readouterr().out)


def test_a_text_maze_without_a_goal_gets_a_note(tmp_path, capsys) -> None:
    path = tmp_path / "nogoal.txt"
    save_maze(Maze.empty(4, 4), path)
    text = path.read_text().replace("G", " ")
    path.write_text(text)
    assert main(["plan", str(path)]) == 0
    assert "classic centre goal is assumed" in capsys.readouterr().err


def test_a_bare_pytest_collects_every_test_file(tmp_path) -> None:
    done = subprocess.run([sys.executable, "-c", "import sys, pytest; sys.exit(pytest.main("
                           "['--collect-only', '-q', '-p', 'no:cacheprovider', sys.argv[1]]))",
                           str(ROOT / "tests" / "test_fastest.py")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120,
                          env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]


def test_an_output_folder_that_is_a_file_is_named_once(tmp_path, capsys) -> None:
    from micromouse.output import OutputPathError, output_folder, output_path

    file = tmp_path / "taken.txt"
    file.write_text("x")
    with pytest.raises(OutputPathError) as info:
        output_folder(file)
    assert str(info.value) == f"{file}: is a file, not a folder"
    with pytest.raises(OutputPathError) as info:
        output_path(file / "pic.png")
    assert str(info.value) == f"{file / 'pic.png'}: {file} is a file, not a folder"
