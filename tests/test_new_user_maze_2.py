"""Issue 17, second new-user sweep over the maze and planning commands (maze check / generate /
convert / show, plan, compare, demo, export): what a micromouse builder trying the tool from
outside still met after the first round of fixes. One test per defect, each failing before
its fix."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from micromouse.cli import main

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = str(ROOT / "mazes" / "headline.txt")
CLASSIC_TOML = ROOT / "planner" / "timing_presets" / "classic.toml"


def run_json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict]:
    code = main(argv)
    return code, json.loads(capsys.readouterr().out)


# ----------------------------------------------------------------- timing files

def _broken_timing(tmp_path: Path, old: str, new: str) -> str:
    text = CLASSIC_TOML.read_text()
    assert old in text
    path = tmp_path / "mouse.toml"
    path.write_text(text.replace(old, new, 1))
    return str(path)


def test_a_toml_syntax_error_is_file_line_column(tmp_path, capsys) -> None:
    """tomllib's "(at line 17, column 9)" tail became file:line:column like every other file."""
    path = _broken_timing(tmp_path, "cell_m = ", "cell_m == ")
    line = next(n for n, text in enumerate(Path(path).read_text().splitlines(), 1)
                if text.startswith("cell_m"))
    code, result = run_json(["plan", HEADLINE, "--planner", "fastest", "--timing", path, "--json"],
                            capsys)
    assert code == 2 and result["file"] == path
    assert result["error"].startswith(f"{path}:{line}:9: bad TOML: ")
    assert "(at line" not in result["error"]


def test_an_unknown_top_level_key_is_named_as_written_with_its_line(tmp_path, capsys) -> None:
    """A top-level key was named ``.cel_m`` (a leading dot no file has) and so had no line."""
    path = _broken_timing(tmp_path, "[pivot]", "[pivots]")
    line = Path(path).read_text().splitlines().index("[pivots]") + 1
    assert main(["plan", HEADLINE, "--planner", "fastest", "--timing", path]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"micromouse: {path}:{line}: pivots: unknown key")
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    assert main(["plan", HEADLINE, "--planner", "fastest", "--timing", str(empty)]) == 2
    assert capsys.readouterr().err.strip() == f"micromouse: {empty}: cell_m: missing (required)"
