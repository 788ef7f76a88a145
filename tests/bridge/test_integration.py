"""The integration suite, written once, run over every backend (see conftest.py)."""

from __future__ import annotations

import os

import pytest

from export.program import Program, compile_program
from firmware_bridge.errors import BadResumeFile, Crashed, ProgramTooLarge, RunFailedError
from firmware_bridge.recorder import TelemetryRecorder
from firmware_bridge.session import ResumeState, Session
from planner.maze.formats import load_maze
from planner.plan import plan
from planner.timing.telemetry import read_telemetry
from planner.timing import load_timing


def goal_program(maze_path) -> Program:
    maze = load_maze(maze_path)
    return compile_program(plan(maze, "fastest", timing="stuart").program)


def stream_log(emulator):
    return [(r.index, r.raw) for r in emulator.executed_log if r.source == "stream"]


def test_handshake_reports_what_the_board_holds(board_factory):
    board = board_factory()
    identify = Session(board.link).connect()
    assert identify.stream_capacity > 0 and identify.program_capacity > 0 and identify.rx_capacity > 0


def test_stream_drives_to_the_goal_once_with_telemetry_logged(board_factory, maze_path, tmp_path):
    board = board_factory()
    maze = load_maze(maze_path)
    program = goal_program(maze_path)
    recorder = TelemetryRecorder(tmp_path, "bot", timing=load_timing("stuart"), maze=maze)
    session = Session(board.link, recorder=recorder)
    stats = session.stream(program)
    assert stats.commands_executed == len(program)
    if board.emulator is not None:
        assert board.emulator.at_goal()
        assert stream_log(board.emulator) == list(enumerate(program.opcode_chunks()))
    rows = read_telemetry(recorder.path)
    assert [r.index for r in rows] == list(range(len(program)))
    assert [r.command for r in rows] == [c.text for c in program.commands]
    assert all(r.measured_s > 0 and r.predicted_s is not None and r.x is not None for r in rows)
    if board.emulator is not None:                      # over any link: the sensors' walls
        from planner.maze import Heading
        for r in rows:
            cell = ((r.x - 1) // 2, (r.y - 1) // 2)
            if r.x % 2 == 0 or r.y % 2 == 0 or r.heading % 2:
                assert r.walls == ""                    # between cells nothing is sensed
                continue
            ahead = Heading(r.heading // 2)
            looked = {ahead, ahead.left, ahead.right}   # front, left and right sensors
            assert r.walls == "".join(h.letter for h in Heading if h in looked and not maze.is_open(cell, h))
        assert any(r.walls for r in rows)
    final = rows[-1]
    assert ((final.x - 1) // 2, (final.y - 1) // 2) in maze.goals


def test_flash_then_run_the_stored_program(board_factory, maze_path):
    board = board_factory()
    program = goal_program(maze_path)
    session = Session(board.link)
    session.flash(program)
    session.run_stored(program)
    if board.emulator is not None:
        ran = [r.raw for r in board.emulator.executed_log if r.source == "program"]
        assert ran == list(program.opcode_chunks())
        assert board.emulator.at_goal()
        assert board.emulator.mcu.program_crc == program.crc32


def test_an_interrupted_flash_leaves_the_old_program(board_factory, maze_path):
    board = board_factory()
    old = goal_program(maze_path)
    session = Session(board.link)
    session.flash(old)
    new = Program.from_text(" ".join(["L", "R"] * 600))
    session.host.upload(new.to_bytes())
    for _ in range(5):            # part of the upload is on its way ...
        session.step()
    # ... and the host process dies (Ctrl-C, a crash): a new one connects to the same board
    rerun = Session(board.link)
    rerun.run_stored(old)         # the old program is still the stored one and runs
    if board.emulator is not None:
        assert board.emulator.mcu.program_crc == old.crc32


def test_stop_overrides_the_queue(board_factory):
    board = board_factory()
    program = Program.from_text(" ".join(["L", "R"] * 200))
    session = Session(board.link)
    session.connect()
    session.host.stream(program.motions)
    while session.host.executed < 20:
        session.step()
    stopped = session.stop()
    assert stopped is not None and stopped.discarded > 0
    ran = session.host.executed
    assert ran < len(program)
    for _ in range(20):
        session.step()
    if board.emulator is not None:
        assert len(stream_log(board.emulator)) == ran


def test_driving_into_a_wall_is_a_crash_with_its_telemetry(board_factory, maze_path, tmp_path, backend):
    if backend == "hardware" and os.environ.get("MICROMOUSE_TEST_CRASH") != "1":
        pytest.skip("drives a real mouse into a wall: set MICROMOUSE_TEST_CRASH=1 to allow it")
    board = board_factory()
    maze = load_maze(maze_path)
    program = Program.from_text("F1 L F3 R F2")        # the first turn faces the west boundary
    recorder = TelemetryRecorder(tmp_path, "bot", maze=maze)
    session = Session(board.link, recorder=recorder)
    with pytest.raises(Crashed, match="crashed into a wall at \\(0, 1\\) heading W, command 2 \\(F3\\)"):
        session.stream(program)
    rows = read_telemetry(recorder.path)
    assert rows[-1].index == 2 and rows[-1].crashed == 1
    assert (rows[-1].x, rows[-1].y, rows[-1].heading) == (1, 3, 6)    # the board's pose: (0, 1) facing W
    assert "W" in rows[-1].walls                                    # and the wall it met
    if board.emulator is not None:
        assert [r.index for r in board.emulator.crashes] == [2]
        assert len(stream_log(board.emulator)) == 3     # nothing after the crash ran


def test_a_program_larger_than_the_store_is_refused_before_upload(board_factory):
    board = board_factory(program_capacity=16)
    session = Session(board.link)
    with pytest.raises(ProgramTooLarge, match="20 bytes; .* stores at most 16"):
        session.flash(Program.from_text(" ".join(["L"] * 20)))


def test_a_refused_run_is_one_clear_failure(board_factory):
    board = board_factory()
    session = Session(board.link)
    with pytest.raises(RunFailedError, match="holds no program: store one first with `micromouse flash"):
        session.run_stored(program_crc=0x12345678, timeout=5.0)


def test_a_new_host_process_resumes_a_stream_exactly_once(board_factory, maze_path, tmp_path):
    board = board_factory()
    program = Program.from_text(" ".join(["L", "R", "U"] * 60))
    state_file = tmp_path / "bot" / "stream-resume.json"

    class HostDied(Exception):
        pass

    def die_at_40(done, total):
        if done >= 40:
            raise HostDied

    first = Session(board.link, resume_path=state_file, on_progress=die_at_40)
    with pytest.raises(HostDied):     # the host process dies mid-stream (no stop, no close) ...
        first.stream(program)
    # ... with commands buffered on the board that it never saw run
    saved = ResumeState.load(state_file)
    assert saved.session == first.host.session and 0 < saved.executed <= first.host.executed
    if board.emulator is not None:
        assert len(board.emulator.mcu.buffer) > 0
    second = Session(board.link, resume_path=state_file)    # a fresh HostLink, another session id
    second.stream(program, resume=saved)
    assert second.host.session != saved.session
    if board.emulator is not None:    # zero lost, zero duplicated, in order
        assert stream_log(board.emulator) == list(enumerate(program.opcode_chunks()))
    assert not state_file.exists()    # finished: nothing is left to resume


def test_resume_refuses_another_program(board_factory, tmp_path):
    board = board_factory()
    saved = ResumeState(5, 0, 0, 0xDEADBEEF, 3)
    with pytest.raises(BadResumeFile, match="another program"):
        Session(board.link).stream(Program.from_text("L R"), resume=saved)
