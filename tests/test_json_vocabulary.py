"""One JSON vocabulary: every key any command prints under --json is listed in docs/json.md."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Iterator

import pytest

from micromouse.cli import main
from samples import CLEAN

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = str(ROOT / "mazes" / "headline.txt")
EMU = f"emu://?maze={HEADLINE}&truth=fast&speed=0"


def documented_names() -> set[str]:
    """The names in docs/json.md's table (rows like "| `name` | meaning |")."""
    text = (ROOT / "docs" / "json.md").read_text(encoding="utf-8")
    return set(re.findall(r"^\| `([a-z0-9_]+)` \|", text, flags=re.MULTILINE))


def keys(value: Any) -> Iterator[str]:
    if isinstance(value, dict):
        for key, item in value.items():
            yield key
            yield from keys(item)
    elif isinstance(value, list):
        for item in value:
            yield from keys(item)


def json_of(argv: list[str], capsys: pytest.CaptureFixture[str]) -> Any:
    main(argv)
    return json.loads(capsys.readouterr().out)


@pytest.fixture
def maze_files(tmp_path: Path) -> dict[str, str]:
    clean = tmp_path / "clean.txt"
    clean.write_text(CLEAN)
    return {"clean": str(clean), "missing": str(tmp_path / "missing.txt"),
            "png": str(tmp_path / "demo.png"), "generated": str(tmp_path / "g.txt")}


def command_lines(files: dict[str, str]) -> list[list[str]]:
    """Every reporting command, in the variants that print different objects."""
    return [
        ["plan", HEADLINE, "--json"],
        ["calibrate", str(ROOT / "timing_data" / "stuart"), "--model", "stuart", "--json"],
        ["plan", HEADLINE, "--planner", "fastest", "--timing", "classic", "--json"],
        ["plan", files["missing"], "--json"],
        ["demo", "--json", "--png", files["png"]],
        ["compare", HEADLINE, files["clean"], "--json"],
        ["maze", "check", "--json", HEADLINE, files["clean"], files["missing"]],
        ["maze", "generate", "--kind", "partial-braid", "--size", "5x5", "-o",
         files["generated"], "--json"],
        ["maze", "convert", HEADLINE, "-o", files["generated"] + ".num", "--json"],
        ["plan", HEADLINE, "-o", files["generated"] + ".h", "--json"],
        ["explore", files["clean"], "--strategy", "fastest", "--json"],
        ["stream", HEADLINE, "--port", EMU, "--json", "--no-log"],
        ["flash", HEADLINE, "--port", EMU, "--json"],
        ["run", "--port", EMU, "--json", "--no-log"],
        ["monitor", "--port", EMU, "--seconds", "0.5", "--json", "--no-log"],
    ]


def test_every_command_speaks_the_documented_vocabulary(maze_files, capsys) -> None:
    names = documented_names()
    assert {"maze", "program", "time_s", "error", "file"} <= names
    for argv in command_lines(maze_files):
        printed = set(keys(json_of(argv, capsys)))
        assert printed, argv
        assert printed <= names, f"{argv[0]}: undocumented JSON names {sorted(printed - names)}"


def test_an_error_under_json_is_a_json_object(maze_files, capsys) -> None:
    assert main(["plan", maze_files["missing"], "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert out == {"error": f"{maze_files['missing']}: no such file",
                   "file": maze_files["missing"]}


def test_the_same_objects_have_the_same_names(maze_files, capsys) -> None:
    planned = json_of(["plan", HEADLINE, "--planner", "fastest", "--json"], capsys)
    compared = json_of(["compare", HEADLINE, "--json"], capsys)["mazes"][0]["fastest"]
    demo = json_of(["demo", "--json", "--png", maze_files["png"]], capsys)["fastest"]
    for other in (compared, demo):
        for name in ("planner", "moves", "turns", "time_s", "route", "program"):
            assert other[name] == planned[name], name
