"""Issue 17, second new-user sweep over the maze and planning commands (maze check / generate /
convert / show, plan, compare, demo, export): what a micromouse builder trying the tool from
outside still met after the first round of fixes. One test per defect, each failing before
its fix."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cli_run import run_json
from micromouse.cli import main
from requirements import need_module

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = str(ROOT / "mazes" / "headline.txt")
CLASSIC_TOML = ROOT / "planner" / "timing" / "presets" / "classic.toml"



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


# ----------------------------------------------------------------- cells as (x,y) in file errors

def _check_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    main(["maze", "check", *argv])
    captured = capsys.readouterr()
    return captured.err + captured.out


@pytest.mark.parametrize("name, data, cell_text", [
    # a .num with one cell listed twice, and one with a cell missing
    ("twice.num", b"0 0 1 0 1 1\n0 0 1 0 1 1\n", "cell (0,0) is listed twice"),
    ("gap.num", b"0 0 0 1 1 1\n1 0 1 1 1 0\n1 1 1 1 0 0\n", "the first (0,1)"),
    # a .maz byte with a fifth bit, in cell (0,5)
    ("bits.maz", bytes([0x0F] * 5 + [0x1F] + [0x0F] * 250), "(cell (0,5))"),
    # a text cell with a stray mark in its middle
    ("mark.txt", b"o---o\n| x |\no---o\n", "in cell (0,0)"),
])
def test_file_errors_write_cells_as_every_message_does(tmp_path, capsys, name, data, cell_text) -> None:
    """Format errors wrote cells as Python tuples, ``(0, 5)``; every other message ``(0,5)``."""
    path = tmp_path / name
    path.write_bytes(data)
    assert cell_text in _check_line([str(path)], capsys)


def test_a_wall_disagreement_writes_its_cells_as_every_message_does(tmp_path, capsys) -> None:
    cells = bytearray([0x00] * 256)
    for x in range(16):            # the outer walls, on both sides where they are inner
        for y in range(16):
            i = x * 16 + y
            cells[i] |= (0x01 if y == 15 else 0) | (0x04 if y == 0 else 0)
            cells[i] |= (0x02 if x == 15 else 0) | (0x08 if x == 0 else 0)
    cells[5] |= 0x01                # (0,5) says it has a north wall, (0,6) does not
    path = tmp_path / "one-sided.maz"
    path.write_bytes(bytes(cells))
    code, result = run_json(["maze", "check", str(path), "--json"], capsys)
    (problem,) = [p for p in result["files"][0]["problems"] if p["code"] == "wall-disagreement"]
    assert problem["message"] == ("the wall between (0,5) and (0,6): (0,5) has a wall on its "
                                  "north side, (0,6) has none (kept as a wall)")


# ----------------------------------------------------------------- maze generate / convert -o

def test_generate_names_the_output_file_the_format_cannot_hold(tmp_path, capsys) -> None:
    """``generate --size 8x8 -o x.maz`` said what .maz holds but not which file (file null)."""
    out = str(tmp_path / "x.maz")
    code, result = run_json(["maze", "generate", "--size", "8x8", "-o", out, "--json"], capsys)
    assert code == 2
    assert result == {"error": f"{out}: the .maz format holds 16x16 or 32x32 mazes, not 8x8",
                      "file": out}


def test_generate_refuses_an_unknown_suffix_first_naming_the_file_and_format(tmp_path, capsys) -> None:
    out = str(tmp_path / "x.bogus")
    code, result = run_json(["maze", "generate", "-o", out, "--json"], capsys)
    assert code == 2 and result["file"] == out
    assert result["error"].startswith(f"{out}: cannot tell the format from the suffix .bogus")
    assert result["error"].endswith("or give --format")


def test_convert_names_a_missing_suffix_without_quotes(tmp_path, capsys) -> None:
    out = str(tmp_path / "noext")
    code, result = run_json(["maze", "convert", HEADLINE, "-o", out, "--json"], capsys)
    assert code == 2 and "from the suffix (none):" in result["error"]


def test_generate_help_states_every_range(capsys) -> None:
    """--seed said no range; both now go through add_number_argument (range in the help)."""
    with pytest.raises(SystemExit):
        main(["maze", "generate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "random seed (range >= 0; default: 0)" in text
    assert "(range 0..1)" in text.rsplit("--braid-fraction F", 1)[1].split("-o FILE", 1)[0]
    with pytest.raises(SystemExit):
        main(["maze", "generate", "--seed", "-1"])
    assert "argument --seed: -1 is outside >= 0" in capsys.readouterr().err


def test_generate_refuses_a_braid_fraction_its_kind_ignores(capsys) -> None:
    """``--kind perfect --braid-fraction 0.3`` silently made a perfect maze (plan refuses a
    --turn-cost its planner ignores; generate now does the same)."""
    code, result = run_json(["maze", "generate", "--braid-fraction", "0.3", "--json"], capsys)
    assert code == 2 and result["file"] is None
    assert result["error"] == "--braid-fraction applies to --kind partial-braid only, not perfect"
    code, result = run_json(["maze", "generate", "--kind", "partial-braid", "--json"], capsys)
    assert code == 0 and result["braid_fraction"] == 0.5


# ----------------------------------------------------------------- export

def _sixteen(tmp_path: Path, seed: int) -> str:
    path = tmp_path / f"m{seed}.txt"
    assert main(["maze", "generate", "--kind", "braid", "--seed", str(seed), "--contest",
                 "-o", str(path)]) == 0
    return str(path)


def test_export_table_crc32_tells_two_tables_apart(tmp_path, capsys) -> None:
    """The CRC of a file that ends in its own CRC is one constant: every table reported
    crc32 0x2144df1c. It is now the CRC the file stores (of every byte before it)."""
    need_module("torch")
    seen = []
    for seed in (1, 2):
        out = tmp_path / f"t{seed}.mmlt"
        maze = _sixteen(tmp_path, seed)
        capsys.readouterr()
        code, result = run_json(["export", "general", "--format", "table", "--maze", maze,
                                 "-o", str(out), "--json"], capsys)
        assert code == 0
        data = out.read_bytes()
        assert result["crc32"] == f"0x{int.from_bytes(data[-4:], 'little'):08x}"
        seen.append(result["crc32"])
    assert seen[0] != seen[1]
    help_text = " ".join(_help(["export"], capsys).split())
    assert "crc32 (of the file; of a table, the CRC it ends in)" in help_text


def test_export_option_error_says_a_table_not_an_table(capsys) -> None:
    assert main(["export", "general", "--format", "c-header", "--timing", "stuart",
                 "-o", "never.h"]) == 2
    assert "(a c-header export has no predicted time)" in capsys.readouterr().err


# ----------------------------------------------------------------- maze show, plan --planner rl

def _help(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit):
        main([*argv, "--help"])
    return " ".join(capsys.readouterr().out.split())


def test_show_help_says_no_route_is_drawn_without_route(capsys) -> None:
    """--route said "(default: bfs)", but without --route no route is drawn."""
    text = _help(["maze", "show"], capsys)
    assert "(default: bfs)" not in text and "--route alone: bfs" in text
    assert main(["maze", "show", HEADLINE]) == 0
    assert "moves" not in capsys.readouterr().out   # the maze alone


def test_show_names_the_model_a_route_is_timed_under(capsys) -> None:
    """``show --route fastest`` printed "…, 7.57 s" with no model; the default models of the
    planners differ (fastest: stuart, rl: the policy's), so the time must say which."""
    assert main(["maze", "show", HEADLINE, "--route", "fastest", "--profile", "diagonal"]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert last == "fastest: 13 moves, 2 turns, predicted 7.570 s (stuart, diagonal)"


def test_plan_rl_is_timed_by_the_policy_model_as_help_and_docs_say(tmp_path, capsys) -> None:
    """plan's help and docs/timing.md said rl is untimed without --timing; it is timed under
    the policy's own model (classic for general)."""
    need_module("torch")
    maze = _sixteen(tmp_path, 3)
    capsys.readouterr()
    code, result = run_json(["plan", maze, "--planner", "rl", "--json"], capsys)
    assert code == 0 and result["timing"] == "classic" and result["time_s"] is not None
    text = _help(["plan"], capsys)
    assert "none for bfs and dijkstra" in text and "rl: the policy's own model" in text
    timing_doc = " ".join((ROOT / "docs" / "timing.md").read_text().split())
    assert "with another planner is untimed" not in timing_doc
    assert "`plan --planner rl` uses the policy's own model" in timing_doc


# ----------------------------------------------------------------- compare

def test_compare_never_prints_none_for_a_maze(tmp_path, capsys) -> None:
    """A maze whose start is its goal has no share saved (0 s of 0 s): the summary printed
    "largest share saved: - on None"."""
    one = tmp_path / "one.txt"
    one.write_text("o---o\n| S |\no---o\n")
    assert main(["compare", str(one)]) == 0
    out = capsys.readouterr().out
    assert "None" not in out and "1 of 1 maze compared" in out


# ----------------------------------------------------------------- --json and argparse

@pytest.mark.parametrize("argv", [
    ["plan", HEADLINE, "--planner", "dijkstra", "--turn-cost", "nan", "--json"],
    ["maze", "check", "--json", "--rules", "bogus", HEADLINE],
    ["maze", "generate", "--seed", "-1", "--json"],
    ["compare", "--json"],
])
def test_a_bad_option_under_json_is_the_error_object(argv, capsys) -> None:
    """A bad option value printed argparse's usage on stderr and nothing on stdout, where
    docs/json.md promises {"error", "file"} for every failure under --json."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert set(result) == {"error", "file"} and result["file"] is None
    assert result["error"] in captured.err          # the same line as on stderr
    with pytest.raises(SystemExit):
        main([a for a in argv if a != "--json"])
    assert capsys.readouterr().out == ""             # human output is as before


def test_a_timing_file_without_a_turn_the_profile_needs_is_named(tmp_path, capsys) -> None:
    """A TOML file (its name key copied from the classic preset) with no [turns] tables under
    --profile smooth said "timing model 'classic' has no FS90 turn": a preset the user did not
    give, and no file. The error now names the file and the key, file set in the JSON."""
    text = CLASSIC_TOML.read_text()
    path = tmp_path / "mine.toml"
    path.write_text(text[:text.index("[turns.")])
    for command in (["plan", HEADLINE, "--planner", "fastest"], ["compare", HEADLINE]):
        code, result = run_json([*command, "--timing", str(path), "--profile", "smooth", "--json"],
                                capsys)
        assert code == 2 and result["file"] == str(path)
        assert result["error"].startswith(f"{path}: turns.FS90: missing")
        assert "'classic'" not in result["error"]
    code, result = run_json(["plan", HEADLINE, "--planner", "fastest", "--timing", str(path),
                             "--json"], capsys)
    assert code == 0 and result["time_s"] is not None      # pivot needs no turn table


def test_a_tab_in_a_text_maze_is_named_where_it_is(tmp_path, capsys) -> None:
    """An editor's tab gave "ragged line: 62 characters where line 1 has 65" at the line's
    end: the tab, the cause, was never named."""
    path = tmp_path / "tab.txt"
    path.write_text("o---o---o\n|\t|\no---o---o\n")
    assert main(["maze", "check", str(path)]) == 2
    assert capsys.readouterr().err.splitlines()[0] == (
        f"micromouse: {path}:2:2: a tab: an ASCII maze is drawn with spaces (4 columns a cell)")


def test_a_program_file_given_as_a_maze_says_what_it_is(tmp_path, capsys) -> None:
    """``maze check run.prog`` said "stray character '#'": the file is plan -o's own output."""
    prog = tmp_path / "run.prog"
    assert main(["plan", HEADLINE, "-o", str(prog)]) == 0
    capsys.readouterr()
    assert main(["maze", "check", str(prog)]) == 2
    assert capsys.readouterr().err.splitlines()[0] == (
        f"micromouse: {prog}:1:1: a micromouse program file (what plan -o writes), not a maze file")


def test_plan_says_unknown_walls_are_taken_as_walls(tmp_path, capsys) -> None:
    """``maze check`` says unknown walls are "taken as walls for routes"; plan planned through
    such a maze and said nothing."""
    text = Path(HEADLINE).read_text().splitlines()
    text[1] = text[1][:4] + "." + text[1][5:]   # the wall between (0,9) and (1,9): unknown
    path = tmp_path / "unknown.txt"
    path.write_text("\n".join(text) + "\n")
    assert main(["plan", str(path)]) == 0
    assert (f"micromouse: note: {path}: unknown walls are taken as walls for the route"
            in capsys.readouterr().err)
    assert main(["plan", HEADLINE]) == 0
    assert "unknown" not in capsys.readouterr().err
