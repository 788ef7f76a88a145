"""The board commands (emulate, stream, flash, run, monitor, calibrate, loop) as a new user
meets them, second sweep (issue 17): what the first sweep's fixes left. Each test failed
before its fix."""

from __future__ import annotations

import json

import pytest

from cli_run import error_line as one_line
from micromouse.cli import main

from .conftest import MAZE

EMU = f"emu://?maze={MAZE}&truth=fast&speed=0"
OPEN16 = MAZE.parent / "open16.txt"


def json_error(capsys, argv):
    """Run ``argv --json``; assert exit 2 and the {"error", "file"} object; return it."""
    assert main(argv + ["--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert {"error", "file"} <= set(out)
    return out


# ---- a maze planned on the fly for another maze than the mouse's ----------------------------

@pytest.mark.parametrize("command", ["stream", "flash"])
def test_a_maze_planned_on_the_fly_must_be_the_mouse_s_maze(capsys, command):
    """Before: the route planned on open16 was streamed into the headline maze and crashed."""
    argv = [command, str(OPEN16), "--port", EMU, "--no-log"]
    line = one_line(capsys, argv)
    assert str(OPEN16) in line and str(MAZE) in line and "another maze" in line
    assert json_error(capsys, argv)["file"] == str(OPEN16)


def test_the_emu_maze_itself_is_planned_and_streamed(capsys):
    assert main(["stream", str(MAZE), "--port", EMU, "--no-log"]) == 0


# ---- the telemetry folder and --run-id are checked before the mouse moves -------------------

def test_run_with_an_unwritable_telemetry_dir_is_one_line_before_it_runs(capsys, tmp_path):
    """Before: a traceback (FileNotFoundError) at the first telemetry row, exit 1."""
    state = tmp_path / "board.flash"
    assert main(["flash", str(MAZE), "--port", f"{EMU}&flash={state}", "--no-log"]) == 0
    capsys.readouterr()
    blocker = tmp_path / "file"
    blocker.write_text("")
    line = one_line(capsys, ["run", "--port", f"{EMU}&flash={state}", "--telemetry-dir", str(blocker / "td")])
    assert str(blocker) in line


@pytest.mark.parametrize("run_id", ["a/b", "../x", ""])
@pytest.mark.parametrize("command", ["stream", "calibrate"])
def test_a_run_id_with_folders_is_refused(capsys, tmp_path, command, run_id):
    """Before: ``--run-id ../x`` wrote the log outside timing_data/ROBOT/, exit 0."""
    argv = ([command, str(MAZE), "--port", EMU] if command == "stream"
            else [command, "--collect", "--port", f"emu://?maze={OPEN16}&truth=fast&speed=0"])
    line = one_line(capsys, argv + ["--telemetry-dir", str(tmp_path), "--run-id", run_id])
    assert "--run-id" in line and "without folders" in line
    assert not list(tmp_path.rglob("*.csv"))


# ---- emu:// options and emulate --faults: the message says the range it enforces -------------

@pytest.mark.parametrize("option, words", [
    ("faults=1", "faults=1 is outside 0..1: it must be below 1"),       # before: "must be in 0..1"
    ("version=-1", "version=-1 is outside 0..0xffffffff"),               # before: "identify: argument out of range"
    ("version=0x100000000", "version=0x100000000 is outside"),           # before: a struct error
    ("unplug=nan:1", "T and S must be seconds >= 0"),                    # before: accepted, exit 0
    ("unplug=-1:-1", "T and S must be seconds >= 0"),
    ("sensors=up,down", "unknown sensors 'up', 'down'"),                 # before: named only 'up'
    ("speed=0&seed=2&seed=3", "option seed is given 2 times"),           # before: the last one, silently
])
def test_a_bad_emu_option_is_named_with_its_range(capsys, option, words):
    argv = ["monitor", "--port", f"emu://?maze={MAZE}&{option}", "--seconds", "0", "--no-log"]
    assert words in one_line(capsys, argv)
    assert words in json_error(capsys, argv)["error"]


def test_emulate_faults_1_says_why_1_is_refused(capsys):
    line = one_line(capsys, ["emulate", str(MAZE), "--tcp", "0", "--faults", "1", "--seconds", "0"])
    assert "--faults 1 is outside 0..1: it must be below 1" in line


def test_the_largest_emu_version_is_accepted(capsys):
    line = one_line(capsys, ["monitor", "--port", f"emu://?maze={MAZE}&speed=0&version=0xffffffff",
                             "--seconds", "0", "--no-log"])
    assert "version" in line and "0xffffffff" in line and "outside" not in line   # a mismatch, named


# ---- truth files: the --json error names the file; fast is refused by loop up front ----------

@pytest.mark.parametrize("where", ["emulate", "emu", "loop"])
def test_a_bad_truth_file_is_named_in_the_json_error(capsys, tmp_path, where):
    """Before: "file": null, and a junk file gave a raw 'utf-8' codec message."""
    junk = tmp_path / "junk.toml"
    junk.write_bytes(bytes(range(200, 256)) * 4)
    argv = {"emulate": ["emulate", str(MAZE), "--tcp", "0", "--seconds", "0", "--truth", str(junk)],
            "emu": ["monitor", "--port", f"emu://?maze={MAZE}&truth={junk}", "--seconds", "0", "--no-log"],
            "loop": ["loop", "--truth", str(junk), "--out", str(tmp_path / "loop")]}[where]
    out = json_error(capsys, argv)
    assert out["file"] == str(junk) and "not UTF-8 text" in out["error"] and "codec" not in out["error"]


def test_loop_with_the_fast_truth_says_why_before_it_drives(capsys, tmp_path):
    """Before: 10 s of driving, then 'a record measured 0 s ... remove it' about its own CSV."""
    out = tmp_path / "loop"
    line = one_line(capsys, ["loop", "--truth", "fast", "--out", str(out)])
    assert "fast.toml" in line and "1 ms clock" in line and "measured 0 s" not in line
    assert not out.exists()


# ---- calibrate: --collect's options without --collect, a too large --area, robot mismatch ----

STUART = MAZE.parents[1] / "timing_data" / "stuart"


@pytest.mark.parametrize("flag, value", [("--area", "4x4"), ("--repeats", "3"), ("--seed", "0"),
                                         ("--telemetry-dir", "x"), ("--run-id", "r"), ("--baud", "9600")])
def test_a_collect_option_without_collect_is_refused(capsys, tmp_path, flag, value):
    """Before: silently ignored, the fit ran and exited 0."""
    line = one_line(capsys, ["calibrate", str(STUART), flag, value, "-o", str(tmp_path / "t.toml")])
    assert f"{flag} is for --collect" in line
    assert not (tmp_path / "t.toml").exists()


def test_an_area_larger_than_the_emu_maze_is_refused_before_driving(capsys, tmp_path):
    """Before: the mouse drove until it crashed into the maze's outer wall."""
    line = one_line(capsys, ["calibrate", "--collect", "--port", f"emu://?maze={OPEN16}&truth=fast&speed=0",
                             "--area", "17x16", "--telemetry-dir", str(tmp_path)])
    assert "--area 17x16" in line and "16x16" in line and "crashed" not in line
    assert not list(tmp_path.rglob("*.csv"))


def test_collect_with_runs_of_another_robot_is_refused_before_driving(capsys, tmp_path):
    """Before: the whole calibration plan was driven, then the fit refused the mix."""
    out = json_error(capsys, ["calibrate", "--collect", "--port", f"emu://?maze={OPEN16}&truth=fast&speed=0",
                              str(STUART), "--telemetry-dir", str(tmp_path)])
    assert "'stuart'" in out["error"] and "'emulator'" in out["error"] and out["file"].startswith(str(STUART))
    assert not list(tmp_path.rglob("*.csv"))


# ---- measured_s over lost telemetry says so ---------------------------------------------------

def test_a_stream_that_lost_telemetry_says_over_how_many_commands_it_measured(capsys):
    """Before: 'measured 10.90 s, predicted 21.79 s' for 7 commands of which 3 had no telemetry."""
    port = f"emu://?maze={MAZE}&faults=0.02&speed=0"
    assert main(["stream", str(MAZE), "--port", port, "--no-log", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    received = result["commands_executed"] - result["telemetry_missing"]
    assert result["telemetry_missing"] > 0 and received >= 1   # this seed loses some (faults are seeded)
    assert main(["stream", str(MAZE), "--port", port, "--no-log"]) == 0
    line = capsys.readouterr().out
    assert f"over the {received} of {result['commands_executed']} commands whose telemetry arrived" in line


def test_a_stream_with_all_its_telemetry_has_none_missing(capsys):
    assert main(["stream", str(MAZE), "--port", EMU, "--no-log", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["telemetry_missing"] == 0 and result["commands_executed"] == result["commands"]


def test_a_line_too_slow_for_the_handshake_says_so(capsys):
    """Before: '21 bytes arrived but no answer to hello: not micromouse firmware?' at 50 baud."""
    line = one_line(capsys, ["monitor", "--port", f"emu://?maze={MAZE}&speed=0", "--baud", "50",
                             "--seconds", "0", "--no-log"])
    assert "at 50 baud" in line and "use a faster --baud" in line and "not micromouse firmware" not in line
