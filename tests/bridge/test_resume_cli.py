"""``micromouse stream --resume``: a new process continues an unfinished stream exactly once."""

from __future__ import annotations

import json

import pytest

from export.program import Program, ProgramFile, maze_digest, save_program_file
from firmware_bridge.links import open_link
from firmware_bridge.links.serve import EmulatorServer, TcpEndpoint
from firmware_bridge.session import RESUME_FILE, Session
from micromouse.cli import main
from planner.maze.formats import load_maze
from planner.timing.telemetry import read_telemetry

from .conftest import MAZE, _emulator


def test_stream_resume_continues_where_the_board_is(capsys, tmp_path):
    program = Program.from_text(" ".join(["L", "R", "U"] * 40))
    path = tmp_path / "turns.prog"
    save_program_file(path, ProgramFile(program, str(MAZE), maze_digest(load_maze(MAZE))))
    emulator = _emulator()
    endpoint = TcpEndpoint(0)
    server = EmulatorServer(emulator, endpoint).start()
    port = f"tcp://127.0.0.1:{endpoint.port}"
    try:
        class HostDied(Exception):
            pass

        def die_at_30(done, total):
            if done >= 30:
                raise HostDied

        from firmware_bridge.recorder import TelemetryRecorder
        state = tmp_path / "logs" / "bot" / RESUME_FILE
        link = open_link(port)
        first = Session(link, recorder=TelemetryRecorder(tmp_path / "logs", "bot", run_id="run1"),
                        resume_path=state, on_progress=die_at_30)
        with pytest.raises(HostDied):   # the first process dies mid-stream, port and all
            first.stream(program)
        link.close()
        assert state.exists()
        assert main(["stream", str(path), "--port", port, "--robot", "bot", "--telemetry-dir",
                     str(tmp_path / "logs"), "--resume", "--json"]) == 0
        result = json.loads(capsys.readouterr().out)
        ran = [r.raw for r in emulator.executed_log if r.source == "stream"]
        assert ran == list(program.opcode_chunks())            # zero lost, zero duplicated
        assert [r.index for r in emulator.executed_log if r.source == "stream"] == list(range(len(program)))
        assert result["run_id"] == "run1"                      # the same telemetry log goes on
        rows = read_telemetry(tmp_path / "logs" / "bot" / "run1.csv")
        indices = [r.index for r in rows]
        assert len(indices) == len(set(indices))              # no row twice
        assert all(r.command == program.commands[r.index].text for r in rows)   # indices line up
        # what ran while no host listened has no row (telemetry is best effort); the rest has
        assert set(range(30)) <= set(indices) and len(program) - 1 in indices
        assert not state.exists()
    finally:
        server.stop()


def test_resume_without_a_resume_file_is_one_line(capsys, tmp_path):
    program = Program.from_text("L R")
    path = tmp_path / "p.prog"
    save_program_file(path, ProgramFile(program, str(MAZE), maze_digest(load_maze(MAZE))))
    code = main(["stream", str(path), "--port", f"emu://?maze={MAZE}&truth=fast&speed=0",
                 "--telemetry-dir", str(tmp_path), "--resume"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "no stream to resume" in err[0]
