"""The board commands (emulate, stream, flash, run, monitor, calibrate, loop) as a new user
meets them, second sweep (issue 17): what the first sweep's fixes left. Each test failed
before its fix."""

from __future__ import annotations

import json

import pytest

from micromouse.cli import main

from .conftest import MAZE

EMU = f"emu://?maze={MAZE}&truth=fast&speed=0"
OPEN16 = MAZE.parent / "open16.txt"


def one_line(capsys, argv, code=2):
    """Run ``argv``; assert the exit code and one stderr line; return that line."""
    assert main(argv) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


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
