"""Every bad condition of issue 9 item 6: one clear line, a non-zero exit code, no traceback."""

from __future__ import annotations

import errno
import json
import os

import pytest
import serial

from export.program import ProgramFile, compile_program, maze_digest, save_program_file
from firmware_bridge.errors import PortBusy, PortLost
from firmware_bridge.links import open_link
from firmware_bridge.links.serve import PtyEndpoint
from firmware_bridge.session import Session
from micromouse.cli import main
from planner.commands import parse_program
from planner.maze.formats import load_maze

from .conftest import MAZE

EMU = f"emu://?maze={MAZE}&truth=fast&speed=0"


@pytest.fixture
def program_file(tmp_path):
    maze = load_maze(MAZE)
    path = tmp_path / "goal.prog"
    save_program_file(path, ProgramFile(compile_program(parse_program("F9 R F8 R F2 R F2")),
                                        str(MAZE), maze_digest(maze), "fastest", "stuart", "pivot"))
    return path


def one_line_error(capsys, code, argv, expected_code, pattern):
    assert code == expected_code, capsys.readouterr()
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("micromouse: "), captured.err
    assert "Traceback" not in captured.err
    import re
    assert re.search(pattern, lines[0]), lines[0]
    return lines[0]


def run_cli(capsys, argv, expected_code, pattern):
    return one_line_error(capsys, main(argv), argv, expected_code, pattern)


def test_the_good_path_for_comparison(capsys, program_file, tmp_path):
    assert main(["stream", str(program_file), "--port", EMU, "--json", "--telemetry-dir", str(tmp_path)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["commands_executed"] == result["commands"] == 7 and result["at_goal"]
    for key in ("commands_sent", "retransmits", "duplicates_dropped", "crc_errors", "resets_seen",
                "elapsed_s", "predicted_s", "measured_s"):
        assert key in result


def test_port_missing(capsys, program_file):
    run_cli(capsys, ["stream", str(program_file), "--port", "/dev/ttyNOPE9"], 2,
            r"port /dev/ttyNOPE9 not found")


def test_permission_denied(capsys, program_file, monkeypatch):
    def refuse(url, **kwargs):
        raise serial.SerialException(errno.EACCES, f"could not open port {url}: [Errno 13] Permission denied: '{url}'")

    monkeypatch.setattr(serial, "serial_for_url", refuse)
    run_cli(capsys, ["flash", str(program_file), "--port", "/dev/ttyACM0"], 2,
            r"permission denied opening port /dev/ttyACM0 .*dialout")


def test_port_busy(capsys, program_file):
    endpoint = PtyEndpoint()
    try:
        first = open_link(endpoint.path)
        with pytest.raises(PortBusy):
            open_link(endpoint.path)
        run_cli(capsys, ["run", "--port", endpoint.path], 2, rf"port {endpoint.path} is busy")
        first.close()
    finally:
        endpoint.close()


def test_wrong_baud_is_handshake_garbage(capsys, program_file):
    run_cli(capsys, ["stream", str(program_file), "--port", f"{EMU}&baud=57600", "--baud", "115200"], 2,
            r"no answer from .* at 115200 baud: .*no valid frame.*wrong --baud")


def test_protocol_version_mismatch(capsys, program_file):
    run_cli(capsys, ["stream", str(program_file), "--port", f"{EMU}&version=0x12345678"], 2,
            r"protocol version mismatch: host 0x[0-9a-f]{8}, MCU 0x12345678")


def test_unplugged_mid_stream_resumes_without_losing_or_repeating(capsys, program_file, tmp_path):
    slow = f"emu://?maze={MAZE}&speed=0&unplug=3:1.5"       # the default (slow) truth: still running at 3 s
    assert main(["stream", str(program_file), "--port", slow, "--json", "--no-log"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["reconnects"] == 1 and result["commands_executed"] == 7 and result["at_goal"]


def test_unplugged_for_good_names_what_was_confirmed(capsys, program_file):
    gone = f"emu://?maze={MAZE}&speed=0&unplug=3:1000"
    line = run_cli(capsys, ["stream", str(program_file), "--port", gone, "--reconnect-timeout", "1", "--no-log"], 2,
                   r"lost .* of 7 commands confirmed executed .*--from \d")
    assert "not back after 1 s" in line


def test_unplugged_then_resumed_session_runs_every_command_once():
    link = open_link(f"emu://?maze={MAZE}&speed=0&unplug=3:2")
    session = Session(link, reconnect_timeout=5)
    from export.program import Program
    program = Program.from_text("F9 R F8 R F2 R F2")
    session.stream(program)
    ran = [(r.index, r.raw) for r in link.emulator.executed_log if r.source == "stream"]
    assert ran == list(enumerate(program.opcode_chunks()))
    assert session.stats.reconnects == 1


def test_program_too_large_for_the_store(capsys, program_file):
    run_cli(capsys, ["flash", str(program_file), "--port", f"{EMU}&program_capacity=4"], 2,
            r"program is 7 bytes; .* stores at most 4")


def test_a_program_that_crashes_into_a_wall(capsys, tmp_path):
    maze = load_maze(MAZE)
    path = tmp_path / "crash.prog"
    save_program_file(path, ProgramFile(compile_program(parse_program("F3 L F2")), str(MAZE), maze_digest(maze)))
    run_cli(capsys, ["stream", str(path), "--port", EMU, "--no-log"], 1,
            r"crashed into a wall at \(0, 3\) heading W, command 2 \(F2\); it stopped there$")


def test_a_corrupt_program_file(capsys, program_file):
    program_file.write_text(program_file.read_text().replace("F8", "F5"))
    run_cli(capsys, ["stream", str(program_file), "--port", EMU], 2,
            rf"{program_file}:\d+:1: corrupt program: header says")


def test_a_program_file_for_another_maze(capsys, program_file, tmp_path):
    other = tmp_path / "other.txt"
    text = MAZE.read_text().splitlines()
    text[1] = "|   |" + text[1][5:]                          # one more wall in the top row
    other.write_text("\n".join(text) + "\n")
    run_cli(capsys, ["stream", str(program_file), "--port", f"emu://?maze={other}&truth=fast&speed=0"], 2,
            r"made for maze .*headline.txt \(digest [0-9a-f]{16}\), not .*other.txt")


def test_errors_under_json_are_one_object(capsys, program_file):
    assert main(["stream", str(program_file), "--port", "/dev/ttyNOPE9", "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert "not found" in out["error"]


def test_a_port_lost_while_idle_is_a_one_line_error():
    link = open_link(f"{EMU}&unplug=0:100")
    with pytest.raises(PortLost):
        Session(link, reconnect_timeout=0.5).connect()
