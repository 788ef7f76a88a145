"""The board commands (emulate, flash, run, stream, monitor) as a new user meets them: bad
ports and paths give one line and exit 2, an ``emu://`` board keeps its flash in a file,
Ctrl-C says what ran, and the telemetry CSV names its units (issue 17)."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest

from cli_run import error_line as one_line
from micromouse.cli import main

from .conftest import MAZE

EMU = f"emu://?maze={MAZE}&truth=fast&speed=0"


def documented_json_names():
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "json.md").read_text(encoding="utf-8")
    return set(re.findall(r"^\| `([a-z0-9_]+)` \|", text, flags=re.MULTILINE))


# ---- 1. emulate --link, --tcp, --seconds 0 ---------------------------------------------------

def test_a_link_in_a_missing_folder_is_one_line(capsys, tmp_path):
    link = tmp_path / "nope" / "tty"
    line = one_line(capsys, ["emulate", str(MAZE), "--pty", "--link", str(link), "--seconds", "0"])
    assert str(link) in line and f"no folder {tmp_path / 'nope'}" in line


@pytest.mark.parametrize("kind", ["file", "folder"])
def test_a_link_over_a_file_or_folder_is_refused_and_kept(capsys, tmp_path, kind):
    there = tmp_path / "there"
    if kind == "file":
        there.write_text("keep me")
    else:
        there.mkdir()
    assert main(["emulate", str(MAZE), "--pty", "--link", str(there), "--seconds", "0", "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert f"a {kind} is there" in out["error"] and out["file"] == str(there)
    assert there.read_text() == "keep me" if kind == "file" else there.is_dir()


def test_a_stale_link_is_replaced_and_removed_at_the_end(capsys, tmp_path):
    link = tmp_path / "tty"
    link.symlink_to(tmp_path / "gone")
    assert main(["emulate", str(MAZE), "--pty", "--link", str(link), "--seconds", "0"]) == 0
    assert "/dev/pts/" in capsys.readouterr().out and not link.is_symlink()


def test_link_without_pty_is_refused(capsys, tmp_path):
    line = one_line(capsys, ["emulate", str(MAZE), "--tcp", "0", "--link", str(tmp_path / "x"), "--seconds", "0"])
    assert "--link" in line and "needs --pty" in line


def test_a_tcp_port_in_use_is_one_line(capsys):
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen(1)
    try:
        port = holder.getsockname()[1]
        line = one_line(capsys, ["emulate", str(MAZE), "--tcp", str(port), "--seconds", "0"])
        assert f"127.0.0.1:{port}" in line
    finally:
        holder.close()


def test_seconds_0_starts_and_stops(capsys):
    assert main(["emulate", str(MAZE), "--tcp", "0", "--seconds", "0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["port"].startswith("socket://127.0.0.1:")
    assert main(["monitor", "--port", EMU, "--seconds", "0", "--no-log", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["telemetry_rows"] == 0 and result["elapsed_s"] < 1


# ---- bad ports and URLs: one line, never a traceback ----------------------------------------

@pytest.mark.parametrize("port, words", [
    ("tcp://127.0.0.1:99999", "1..65535"),
    ("tcp://127.0.0.1:x", "1..65535"),
    ("socket://127.0.0.1:99999", "1..65535"),
    (f"emu://?maze={MAZE}&baud=0", "baud=0 is outside 50..12000000"),
    (f"emu://?maze={MAZE}&baud=-5", "baud=-5 is outside"),
    (f"emu://?maze={MAZE}&speed=nan", "speed=nan is outside"),
    (f"emu://?maze={MAZE}&stream_capacity=0", "stream_capacity=0 is outside"),
    (f"emu://?maze={MAZE}&rx_capacity=10", "rx_capacity=10 is outside"),
    (f"emu://?maze={MAZE}&program_capacity=-1", "program_capacity=-1 is outside 1..1048576"),
    (f"emu://?maze={MAZE}&latency=-1", "latency=-1 is outside"),
    ("/dev/nope", "/dev/nope not found"),
])
@pytest.mark.parametrize("command", ["stream", "flash", "run", "monitor"])
def test_a_bad_port_is_one_line_and_json(capsys, command, port, words):
    argv = [command] + ([str(MAZE)] if command in ("stream", "flash") else []) + ["--port", port, "--no-log"]
    assert words in one_line(capsys, argv)
    assert main(argv + ["--json"]) == 2
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert set(out) >= {"error", "file"} and words in out["error"]


# ---- 2. run with no program; an emu:// board's flash kept in a file -------------------------

def _program_file(tmp_path, text="F1 R L", name="p.prog"):
    from export.program import Program, ProgramFile, maze_digest, save_program_file
    from planner.maze.formats import load_maze

    path = tmp_path / name
    save_program_file(path, ProgramFile(Program.from_text(text), str(MAZE), maze_digest(load_maze(MAZE))))
    return path


def test_run_on_an_empty_board_says_flash_it_first(capsys, tmp_path):
    program = _program_file(tmp_path)
    for argv in (["run", str(program)], ["run"]):
        line = one_line(capsys, argv + ["--port", EMU, "--no-log"])
        assert "holds no program" in line and "micromouse flash" in line and "no_program" not in line
        assert "flash=" in line     # an emu:// board without a flash file: how to keep one


def test_flash_then_run_in_two_processes_with_a_flash_file(capsys, tmp_path):
    from firmware_bridge.flash_file import load_flash
    from export.program import load_program_file

    program = _program_file(tmp_path)
    state = tmp_path / "out" / "board.flash"
    port = f"{EMU}&flash={state}"
    assert main(["flash", str(program), "--port", port, "--json"]) == 0
    stored = json.loads(capsys.readouterr().out)
    assert state.exists() and not state.with_name("board.flash.tmp").exists()
    image = load_flash(state)
    code = load_program_file(program).program
    assert image.program == code.to_bytes() and image.crc == code.crc32 and stored["program_crc"] == f"0x{code.crc32:08x}"
    assert main(["run", str(program), "--port", port, "--no-log", "--json"]) == 0   # a new board, same flash
    ran = json.loads(capsys.readouterr().out)
    assert ran["commands_executed"] == len(code) == 3
    assert main(["run", "--port", port, "--no-log", "--json"]) == 0                # the board's own CRC
    other = _program_file(tmp_path, "F1 L R", "other.prog")
    line = one_line(capsys, ["run", str(other), "--port", port, "--no-log"])
    assert "holds another program" in line and f"0x{code.crc32:08x}" in line and "micromouse flash" in line


def test_an_interrupted_flash_file_write_keeps_the_old_image(tmp_path, monkeypatch):
    import os

    from firmware_bridge.errors import BadFlashFile
    from firmware_bridge.flash_file import FlashImage, load_flash, save_flash
    from protocol.frames import crc32

    path = tmp_path / "board.flash"
    old = FlashImage(bytes([0x81]), crc32(bytes([0x81])))
    save_flash(path, old)

    def power_cut(src, dst):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, "replace", power_cut)
    with pytest.raises(BadFlashFile, match="cannot write the flash file"):
        save_flash(path, FlashImage(bytes([0x80]), crc32(bytes([0x80]))))
    monkeypatch.undo()
    assert load_flash(path) == old


@pytest.mark.parametrize("damage, words", [
    (lambda data: data[:20], "truncated"),
    (lambda data: b"XXXX" + data[4:], "not b'MMEF'"),
    (lambda data: data[:16] + bytes([data[16] ^ 1]) + data[17:], "damaged"),
    (lambda data: data[:4] + b"\x02" + data[5:], "format 2"),
])
def test_a_bad_flash_file_is_one_line_naming_it(capsys, tmp_path, damage, words):
    program = _program_file(tmp_path)
    state = tmp_path / "board.flash"
    assert main(["flash", str(program), "--port", f"{EMU}&flash={state}"]) == 0
    capsys.readouterr()
    state.write_bytes(damage(state.read_bytes()))
    assert main(["run", "--port", f"{EMU}&flash={state}", "--no-log", "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert out["file"] == str(state) and words in out["error"]


def test_a_flash_file_larger_than_the_board_is_refused(capsys, tmp_path):
    program = _program_file(tmp_path, " ".join(["L", "R"] * 20))
    state = tmp_path / "board.flash"
    assert main(["flash", str(program), "--port", f"{EMU}&flash={state}"]) == 0
    capsys.readouterr()
    line = one_line(capsys, ["run", "--port", f"{EMU}&flash={state}&program_capacity=16", "--no-log"])
    assert str(state) in line and "program_capacity" in line


# ---- 3. Ctrl-C: what ran, whether the stop was confirmed, how to finish ----------------------

def ctrl_c_when(monkeypatch, link_class, ready):
    """Ctrl-C (once) in the link's read as soon as ``ready(link)`` holds: the session is
    interrupted at that point, as by a real Ctrl-C arriving while it waits on the port."""
    read = link_class.read
    fired = []

    def interrupting(self, timeout):
        if not fired and ready(self):
            fired.append(True)
            raise KeyboardInterrupt
        return read(self, timeout)

    monkeypatch.setattr(link_class, "read", interrupting)
    return fired


def stream_ran(emulator):
    return [r.index for r in emulator.executed_log if r.source == "stream"]


@pytest.mark.parametrize("json_flag", [False, True])
def test_an_interrupted_stream_says_what_ran_and_resume_finishes_it(capsys, tmp_path, monkeypatch, json_flag):
    import shlex

    from firmware_bridge.links.serve import EmulatorServer, TcpEndpoint
    from firmware_bridge.links.tcp import TcpLink

    from .conftest import _emulator

    program = _program_file(tmp_path, " ".join(["L", "R"] * 20))
    emulator = _emulator()
    endpoint = TcpEndpoint(0)
    server = EmulatorServer(emulator, endpoint).start()
    port = f"tcp://127.0.0.1:{endpoint.port}"
    try:
        fired = ctrl_c_when(monkeypatch, TcpLink, lambda link: len(stream_ran(emulator)) >= 10)
        argv = ["stream", str(program), "--port", port, "--telemetry-dir", str(tmp_path / "logs")]
        assert main(argv + (["--json"] if json_flag else [])) == 130 and fired
        captured = capsys.readouterr()
        err = captured.err.strip().splitlines()
        assert len(err) == 1, err
        done = len(stream_ran(emulator))
        assert 10 <= done < 40
        assert f"interrupted after {done} of 40 commands; the mouse's stop was confirmed" in err[0]
        if json_flag:
            result = json.loads(captured.out)
            assert result["interrupted"] is True and result["stop_confirmed"] is True
            assert result["commands_executed"] == done and result["commands"] == 40
        again = err[0].split("`")[1]
        assert again.endswith("--resume") and "finishes the rest" in err[0]
        words = shlex.split(again)
        assert words[:2] == ["micromouse", "stream"]
        assert main(words[1:]) == 0                      # the printed command finishes it
        assert stream_ran(emulator) == list(range(40))   # every command once, in order
    finally:
        server.stop()


def test_an_interrupted_stream_without_a_log_says_from(capsys, tmp_path, monkeypatch):
    from firmware_bridge.links.serve import EmulatorServer, TcpEndpoint
    from firmware_bridge.links.tcp import TcpLink

    from .conftest import _emulator

    program = _program_file(tmp_path, " ".join(["L", "R"] * 20))
    emulator = _emulator()
    endpoint = TcpEndpoint(0)
    server = EmulatorServer(emulator, endpoint).start()
    try:
        ctrl_c_when(monkeypatch, TcpLink, lambda link: len(stream_ran(emulator)) >= 5)
        line = one_line(capsys, ["stream", str(program), "--port", f"tcp://127.0.0.1:{endpoint.port}",
                                 "--no-log"], code=130)
    finally:
        server.stop()
    done = len(stream_ran(emulator))
    assert f"after {done} of 40 commands; the mouse's stop was confirmed" in line
    assert f"--from {done}` runs the rest as a new stream" in line


def test_an_interrupted_emu_stream_says_to_stream_again(capsys, tmp_path, monkeypatch):
    from firmware_bridge.links.emu import EmuLink

    program = _program_file(tmp_path, " ".join(["L", "R"] * 20))
    ctrl_c_when(monkeypatch, EmuLink, lambda link: len(stream_ran(link.emulator)) >= 5)
    line = one_line(capsys, ["stream", str(program), "--port", EMU, "--telemetry-dir", str(tmp_path)], code=130)
    assert "of 40 commands; the mouse's stop was confirmed" in line and "stream again" in line


def test_an_interrupted_run_says_what_ran(capsys, tmp_path, monkeypatch):
    from firmware_bridge.links.emu import EmuLink

    program = _program_file(tmp_path, " ".join(["L", "R"] * 20))
    port = f"{EMU}&flash={tmp_path / 'board.flash'}"
    assert main(["flash", str(program), "--port", port]) == 0
    capsys.readouterr()
    ctrl_c_when(monkeypatch, EmuLink, lambda link: len(link.emulator.executed_log) >= 7)
    assert main(["run", str(program), "--port", port, "--no-log", "--json"]) == 130
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["interrupted"] is True and result["stop_confirmed"] is True
    assert set(result) <= documented_json_names()
    line = captured.err.strip()
    assert line.startswith("micromouse: interrupted after ") and " of 40 commands; the mouse's stop was confirmed" in line


def test_an_interrupted_flash_keeps_the_old_program(capsys, tmp_path, monkeypatch):
    from firmware_bridge.links.emu import EmuLink

    ctrl_c_when(monkeypatch, EmuLink, lambda link: link.bytes_written > 20)
    line = one_line(capsys, ["flash", str(_program_file(tmp_path, " ".join(["L"] * 60))), "--port", EMU], code=130)
    assert "interrupted during the upload: the board keeps its previous program" in line


def test_an_interrupted_monitor_exits_130_with_its_summary(capsys, monkeypatch):
    from firmware_bridge.links.emu import EmuLink

    ctrl_c_when(monkeypatch, EmuLink, lambda link: link.time() > 1.0)
    assert main(["monitor", "--port", EMU, "--no-log", "--json"]) == 130
    captured = capsys.readouterr()
    result = json.loads(captured.out.strip().splitlines()[-1])
    assert result["interrupted"] is True and result["stop_confirmed"] is None and result["elapsed_s"] >= 1.0
    assert captured.err.strip() == "micromouse: interrupted after 0 telemetry records"


def test_ctrl_c_before_the_board_answers(capsys, tmp_path, monkeypatch):
    from firmware_bridge.links.emu import EmuLink

    ctrl_c_when(monkeypatch, EmuLink, lambda link: True)
    line = one_line(capsys, ["stream", str(_program_file(tmp_path)), "--port", EMU, "--no-log"], code=130)
    assert "before the board answered" in line


# ---- 4. the telemetry CSV names its units -----------------------------------------------------

def test_the_telemetry_csv_names_the_unit_of_every_number(capsys, tmp_path):
    import planner.timing.telemetry as telemetry
    from planner.timing.telemetry import COLUMNS, UNITS_LINE, read_telemetry

    program = _program_file(tmp_path, "F1 R L")
    assert main(["stream", str(program), "--port", EMU, "--telemetry-dir", str(tmp_path), "--run-id", "r1"]) == 0
    capsys.readouterr()
    path = tmp_path / "emulator" / "r1.csv"
    first, header = path.read_text(encoding="utf-8").splitlines()[:2]
    assert first == UNITS_LINE and header.split(",") == list(COLUMNS)
    assert "x, y half-cells" in first and "heading 45-degree steps" in first
    numeric = (telemetry._INT | telemetry._FLOAT) - {"schema"}
    assert all(name in first for name in numeric), [n for n in numeric if n not in first]
    rows = read_telemetry(path)                     # the reader skips the comment line
    assert [r.index for r in rows] == [0, 1, 2] and rows[0].x is not None
    docs = (Path(__file__).resolve().parents[2] / "docs" / "bridge.md").read_text(encoding="utf-8")
    assert all(f"`{name}`" in docs for name in COLUMNS)   # every column's unit in the docs too


def test_old_and_new_telemetry_files_both_read_and_calibrate(capsys, tmp_path):
    import io

    from planner.timing.telemetry import (TelemetryFormatError, TelemetryRow, TelemetryWriter, dumps_telemetry,
                                   iter_telemetry, read_telemetry)

    row = TelemetryRow(run_id="r", robot="bot", source="stream", index=0, opcode="0x01", command="F1",
                       measured_s=0.5, x=1, y=3, heading=0)
    old, new = dumps_telemetry([row]), dumps_telemetry([row], units=True)
    assert not old.startswith("#") and new.startswith("# ")
    assert list(iter_telemetry(io.StringIO(old))) == list(iter_telemetry(io.StringIO(new))) == [row]
    with pytest.raises(TelemetryFormatError, match=r"t.csv:3: column 'index'"):   # lines count the comment
        list(iter_telemetry(io.StringIO(new.replace(",0,0x01,", ",x,0x01,")), path="t.csv"))
    path = tmp_path / "old.csv"
    path.write_text(old, encoding="utf-8")
    with TelemetryWriter(path) as writer:           # appending to an old file adds no comment
        writer.write(row)
    assert path.read_text(encoding="utf-8").count("#") == 0 and len(read_telemetry(path)) == 2
    shipped = Path(__file__).resolve().parents[2] / "timing_data" / "stuart"
    assert main(["calibrate", str(shipped), "--model", "stuart", "--json"]) == 0   # old files
    capsys.readouterr()
    logs = tmp_path / "logs"
    assert main(["stream", str(MAZE), "--port", EMU, "--telemetry-dir", str(logs), "--robot", "emu"]) == 0
    capsys.readouterr()
    (written,) = (logs / "emu").glob("*.csv")
    assert written.read_text(encoding="utf-8").startswith("# ")
    assert main(["calibrate", str(written), "--model", "stuart", "--json"]) == 0     # new files
    assert json.loads(capsys.readouterr().out)["observations"] > 0


def test_the_generic_ctrl_c_line(capsys, monkeypatch):
    """A Ctrl-C outside a session says ``interrupted``; one from a session says what ran."""
    from firmware_bridge.errors import Interrupted

    for raised, line in ((KeyboardInterrupt(), "micromouse: interrupted"),
                         (Interrupted("explore", executed=4, stop_confirmed=True),
                          "micromouse: interrupted after 4 commands; the mouse's stop was confirmed")):
        def boom(path, raised=raised):
            raise raised

        monkeypatch.setattr("micromouse.inputs.load_maze", boom)
        assert main(["plan", str(MAZE)]) == 130
        assert capsys.readouterr().err.strip() == line
