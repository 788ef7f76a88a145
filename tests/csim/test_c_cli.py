"""`micromouse flash/run/stream --port PATH` talk to the C stand-in exactly as to a board."""

import json

from export.program import ProgramFile, compile_program, maze_digest, save_program_file
from micromouse.cli import main
from planner.commands import parse_program
from planner.maze.formats import load_maze
from planner.timing.telemetry import read_telemetry

from csim_support import StandIn

MAZE_TEXT = "mazes/headline.txt"


def test_the_cli_streams_flashes_and_runs_on_the_c_stand_in(tmp_path, capsys):
    from pathlib import Path
    maze_path = Path(__file__).resolve().parents[2] / MAZE_TEXT
    maze = load_maze(maze_path)
    program = tmp_path / "goal.prog"
    save_program_file(program, ProgramFile(compile_program(parse_program("F9 R F8 R F2 R F2")), str(maze_path),
                                           maze_digest(maze), "fastest", "stuart", "pivot"))
    board = StandIn(tmp_path / "board", pty=True, maze_path=maze_path)
    try:
        logs = tmp_path / "telemetry"
        assert main(["stream", str(program), "--port", board.path, "--json", "--telemetry-dir", str(logs)]) == 0
        streamed = json.loads(capsys.readouterr().out)
        assert streamed["commands_executed"] == streamed["commands"] == 7
        assert main(["flash", str(program), "--port", board.path, "--json"]) == 0
        capsys.readouterr()
        assert main(["run", str(program), "--port", board.path, "--json", "--telemetry-dir", str(logs)]) == 0
        capsys.readouterr()
    finally:
        board.stop()
    ran = board.view.executed_log
    assert [r.index for r in ran if r.source == "stream"] == list(range(7))
    assert [r.index for r in ran if r.source == "program"] == list(range(7))
    assert board.view.at_goal() and not board.view.crashes
    tables = sorted(logs.rglob("*.csv"))
    assert len(tables) == 2 and all([r.index for r in read_telemetry(t)] == list(range(7)) for t in tables)
