"""Issue 17, what a new user met in plan, compare, demo, loop, calibrate and maze: JSON errors,
counts named ``*_count``, human output (cells, plurals, floats), paths as shown, ``wrote``
lines, timing defaults, half-size mazes in ``maze check``, ``maze convert`` and the route as a
C header."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from micromouse.cli import build_parser, main
from planner.errors import PlannerError
from planner.maze.formats import MazeWriteError, dump_maze, find_maze_files, parse_maze
from planner.maze import classic_goals

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = str(ROOT / "mazes" / "headline.txt")
KERIKUN = Path("kerikun11-micromouse-maze-data") / "data"
LONG_FLOAT = re.compile(r"\d\.\d{4,}")


def out_json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, object]:
    code = main(argv)
    return code, json.loads(capsys.readouterr().out)


# ----------------------------------------------------------------- 1. JSON errors are {error, file}

@pytest.fixture
def bad_files(tmp_path: Path) -> dict[str, str]:
    ragged = tmp_path / "ragged.txt"
    ragged.write_text("o---o---o\n|   |\no---o---o\n")
    return {"missing": str(tmp_path / "missing.txt"), "ragged": str(ragged)}


@pytest.mark.parametrize("which", ["missing", "ragged"])
def test_maze_check_json_on_an_unreadable_file_is_the_error_object(bad_files, which, capsys) -> None:
    code, result = out_json(["maze", "check", "--json", HEADLINE, bad_files[which]], capsys)
    assert code == 2
    assert set(result) == {"error", "file"} and result["file"] == bad_files[which]
    assert result["error"].startswith(bad_files[which])


def test_compare_with_one_missing_file_refuses_the_run_naming_it(bad_files, capsys) -> None:
    code = main(["compare", HEADLINE, bad_files["missing"], "--json"])
    out, err = capsys.readouterr()
    assert code == 2
    assert json.loads(out) == {"error": f"{bad_files['missing']}: no such file",
                               "file": bad_files["missing"]}
    assert err.strip() == f"micromouse: {bad_files['missing']}: no such file"
    assert main(["compare", HEADLINE, bad_files["missing"]]) == 2
    out, _ = capsys.readouterr()
    assert out == ""  # nothing planned: every maze is read first


# ----------------------------------------------------------------- 2. mazes is a list, counts *_count

def test_compare_summary_counts_mazes_as_maze_count(capsys) -> None:
    code, result = out_json(["compare", HEADLINE, HEADLINE, "--json"], capsys)
    assert code == 0
    assert isinstance(result["mazes"], list) and len(result["mazes"]) == 2
    assert result["summary"]["maze_count"] == 2 and "mazes" not in result["summary"]
    assert "errors" not in result


# ----------------------------------------------------------------- 3. human output

def test_goals_are_cells_not_a_python_list(capsys) -> None:
    assert main(["plan", HEADLINE]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.endswith("start (0,0) facing north, goal (6,7)")
    kerikun = Path(__file__).resolve().parents[2] / "shared" / "mazes" / KERIKUN / "32MM2012HX.maze"
    if kerikun.is_file():
        main(["plan", str(kerikun)])
        first = capsys.readouterr().out.splitlines()[0]
        assert "[(" not in first and "goals (21,25) (21,26) (21,27) (22,25)" in first


def test_one_file_is_not_files(capsys) -> None:
    main(["maze", "check", HEADLINE])
    assert capsys.readouterr().out.splitlines()[-1] == "1 file: 1 clean, 0 with problems, 0 unreadable"
    main(["compare", HEADLINE])
    assert "1 of 1 maze compared" in capsys.readouterr().out


def test_no_unrounded_float_in_human_output(tmp_path, capsys) -> None:
    png = str(tmp_path / "d.png")
    for argv in (["plan", HEADLINE, "--planner", "fastest", "--timing", "classic", "--profile", "diagonal"],
                 ["compare", HEADLINE, "--timing", "classic"], ["demo", "--png", png],
                 ["maze", "check", HEADLINE], ["maze", "show", HEADLINE, "--route", "fastest"]):
        main(argv)
        out = capsys.readouterr().out
        assert not LONG_FLOAT.search(out), (argv, LONG_FLOAT.search(out))


# ----------------------------------------------------------------- 4. demo shows mazes/headline.txt

def test_demo_shows_the_bundled_maze_relative_to_the_current_folder(tmp_path, capsys, monkeypatch) -> None:
    png = str(tmp_path / "d.png")
    monkeypatch.chdir(ROOT)
    assert main(["demo", "--png", png]) == 0
    assert capsys.readouterr().out.startswith("mazes/headline.txt: 10x10 text maze, check: ok")
    _, result = out_json(["demo", "--png", png, "--json"], capsys)
    assert result["maze"] == "mazes/headline.txt" == result["bfs"]["maze"]
    monkeypatch.chdir(tmp_path)
    main(["demo", "--png", png])
    assert capsys.readouterr().out.startswith(f"{HEADLINE}: 10x10")  # outside: in full
    shutil.copy(HEADLINE, tmp_path / "mine.txt")
    main(["demo", "--png", png, "--maze", "./mine.txt"])
    assert capsys.readouterr().out.startswith("./mine.txt: 10x10")  # as given


# ----------------------------------------------------------------- 7. every writer prints wrote

def test_maze_generate_o_prints_wrote(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["maze", "generate", "--seed", "3", "-o", "out/m.txt"]) == 0
    assert capsys.readouterr().out == "wrote out/m.txt\n"
    assert main(["plan", "out/m.txt", "-o", "out/m.prog"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "wrote out/m.prog"


# ----------------------------------------------------------------- 8. one timing default, or a reason

def _subparser(*names: str):
    parser = build_parser()
    for name in names:
        sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
        parser = sub.choices[name]
    return parser


def _timing(*names: str):
    return next(a for a in _subparser(*names)._actions if "--timing" in a.option_strings)


def test_known_maze_commands_default_to_stuart_and_the_search_says_why_not() -> None:
    for names in (("compare",), ("demo",), ("loop",)):
        assert _timing(*names).default == "stuart", names
    plan = _timing("plan")
    assert plan.default is None and "stuart for fastest" in plan.help
    assert "stuart" in _timing("maze", "show").help
    for names in (("explore",), ("mms",)):
        action = _timing(*names)
        assert action.default == "classic" and "not stuart" in action.help
    assert "stuart" in (ROOT / "docs" / "timing.md").read_text().split("## Top level")[0]


# ----------------------------------------------------------------- 9. half-size mazes in maze check

def test_kerikun_32x32_contest_mazes_pass_maze_check(corpus, capsys) -> None:
    files = sorted(str(p) for p in (corpus / KERIKUN).glob("32MM*HX.maze"))
    assert len(files) >= 8
    code, result = out_json(["maze", "check", "--json", *files], capsys)
    assert code == 0, [f["problems"] for f in result["files"] if not f["ok"]]
    assert {f["rules"] for f in result["files"]} == {"half-size"}
    # the classic rule still finds their bare posts (none inside a goal area)
    code, result = out_json(["maze", "check", "--json", "--rules", "classic", *files], capsys)
    assert code == 1
    for report in result["files"]:
        goals = {tuple(g) for g in report["goals"]}
        for problem in report["problems"]:
            assert problem["code"] == "post-without-wall"
            for i, j in problem["cells"]:
                assert not {(i - 1, j - 1), (i, j - 1), (i - 1, j), (i, j)} <= goals


# ----------------------------------------------------------------- 10. --out folders are named

def test_loop_out_names_the_folder_that_cannot_be_made(capsys) -> None:
    code, result = out_json(["loop", "--out", "/proc/nope", "--json"], capsys)
    assert code == 2 and result["file"] == "/proc/nope" and "loop.png" not in result["error"]


def test_calibrate_collect_names_the_telemetry_folder(capsys) -> None:
    port = f"emu://?maze={ROOT / 'mazes' / 'open16.txt'}"
    code = main(["calibrate", "--port", port, "--collect", "--telemetry-dir", "/proc/nope"])
    assert code == 2
    assert capsys.readouterr().err.startswith("micromouse: /proc/nope/emulator: cannot create")


# ----------------------------------------------------------------- 11. maze convert

def _same_walls(a, b) -> bool:
    return (np.array_equal(a.horizontal_array(), b.horizontal_array())
            and np.array_equal(a.vertical_array(), b.vertical_array()))


def test_convert_round_trips_every_corpus_maze_through_each_format(corpus) -> None:
    read = written = 0
    for path in find_maze_files(corpus):
        try:
            maze = parse_maze(path.read_bytes(), path=str(path)).maze
        except PlannerError:
            continue
        read += 1
        for fmt in ("text", "maz", "num"):
            try:
                data = dump_maze(maze, fmt)
            except MazeWriteError:
                # what the format cannot hold, and nothing else
                square = maze.width == maze.height and maze.width in (16, 32)
                assert (fmt != "text" and (maze.has_unknown_walls() or (fmt == "maz" and not square))
                        or fmt == "text" and maze.start in maze.goals), (path, fmt)
                continue
            back = parse_maze(data).maze
            written += 1
            assert _same_walls(back, maze), (path, fmt)
            if fmt == "text" or (maze.goals == classic_goals(maze.width, maze.height)
                                 and maze.start == (0, 0)):
                assert back.goals == maze.goals and back.start == maze.start, (path, fmt)
                assert back.start_heading == maze.start_heading, (path, fmt)
    assert read > 900 and written > 2500, (read, written)


def test_convert_cli_writes_each_format_and_says_what_is_lost(corpus, tmp_path, capsys) -> None:
    source = str(corpus / KERIKUN / "32MM2021HX.maze")
    original = parse_maze(Path(source).read_bytes()).maze
    for name, fmt in (("m.maz", "maz"), ("m.num", "num"), ("m.txt", "text"), ("m.bin", "num")):
        out = str(tmp_path / name)
        extra = ["--format", fmt] if name.endswith(".bin") else []
        assert main(["maze", "convert", source, "-o", out, *extra]) == 0
        captured = capsys.readouterr()
        assert captured.out == f"wrote {out}\n"
        assert ("stores no goal" in captured.err) == (fmt != "text")
        back = parse_maze(Path(out).read_bytes()).maze
        assert _same_walls(back, original)
        assert (back.goals == original.goals) == (fmt == "text")
    code, result = out_json(["maze", "convert", source, "-o", str(tmp_path / "j.num"), "--json"], capsys)
    assert code == 0 and result["format"] == "num" and result["output"] == str(tmp_path / "j.num")
    assert result["size"] == [32, 32] and len(result["notes"]) == 1


def test_convert_refuses_what_the_format_cannot_hold_in_one_line(corpus, tmp_path, capsys) -> None:
    unknown = str(corpus / KERIKUN / "32_unknown.maze")
    code, result = out_json(["maze", "convert", unknown, "-o", str(tmp_path / "u.maz"), "--json"], capsys)
    assert code == 2 and set(result) == {"error", "file"} and "--unknown-as-walls" in result["error"]
    assert main(["maze", "convert", unknown, "-o", str(tmp_path / "u.maz"), "--unknown-as-walls"]) == 0
    capsys.readouterr()
    assert main(["maze", "convert", HEADLINE, "-o", str(tmp_path / "h.maz")]) == 2
    assert "16x16 or 32x32" in capsys.readouterr().err
    assert main(["maze", "convert", HEADLINE, "-o", str(tmp_path / "h.bin")]) == 2
    assert "--format" in capsys.readouterr().err
    assert not (tmp_path / "h.maz").exists() and not (tmp_path / "h.bin").exists()


# ----------------------------------------------------------------- 12. the route as a C header

GCC = shutil.which("gcc")


def require_gcc() -> str:
    if GCC is None:
        if os.environ.get("CI") == "true":
            pytest.fail("gcc is missing (CI installs it)")
        pytest.skip("gcc not installed")
    return GCC


PRINT_ROUTE = r"""
#include <stdio.h>
#include "route.h"
#include "route.h" /* the guard holds */

int main(void)
{
    unsigned i;
    printf("%u %u %lu\n", (unsigned)MM_ROUTE_COMMANDS, (unsigned)MM_ROUTE_BYTES,
           (unsigned long)MM_ROUTE_CRC32);
    for (i = 0; i < MM_ROUTE_BYTES; i++) {
        printf("%u\n", (unsigned)mm_route[i]);
    }
    return (sizeof mm_route == MM_ROUTE_BYTES) ? 0 : 1;
}
"""


@pytest.mark.parametrize("argv", [
    ["--planner", "fastest"],
    ["--planner", "fastest", "--timing", "classic", "--profile", "diagonal"],
])
def test_the_route_header_compiles_and_holds_the_program_bytes(argv, tmp_path, capsys) -> None:
    gcc = require_gcc()
    from export.program import load_program_file

    header, program = tmp_path / "route.h", tmp_path / "route.prog"
    assert main(["plan", HEADLINE, *argv, "-o", str(header)]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"wrote {header}"
    assert main(["plan", HEADLINE, *argv, "-o", str(program)]) == 0
    capsys.readouterr()
    expected = load_program_file(program).program
    text = header.read_text()
    for command in expected.commands:
        assert f"/* {command.text} */" in text
    (tmp_path / "print_route.c").write_text(PRINT_ROUTE)
    exe = tmp_path / "print_route"
    built = subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                            f"-I{tmp_path}", str(tmp_path / "print_route.c"), "-o", str(exe)],
                           capture_output=True, text=True, timeout=60)
    assert built.returncode == 0, built.stderr
    printed = subprocess.run([str(exe)], capture_output=True, text=True, timeout=10, check=True)
    head, *data = printed.stdout.split("\n")[:-1]
    assert head == f"{len(expected)} {expected.size} {expected.crc32}"
    assert bytes(int(b) for b in data) == expected.to_bytes()


def test_format_c_writes_a_header_whatever_the_suffix(tmp_path, capsys) -> None:
    out = tmp_path / "route.inc"
    assert main(["plan", HEADLINE, "-o", str(out), "--format", "c"]) == 0
    assert "static const uint8_t mm_route[MM_ROUTE_BYTES]" in out.read_text()
    assert main(["plan", HEADLINE, "--format", "c"]) == 2
    assert "give -o FILE" in capsys.readouterr().err
