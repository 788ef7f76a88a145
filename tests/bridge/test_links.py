"""Link backends and their registry; the emu:// pyserial handler; Ctrl-C; monitor; the CLI's
emulate --pty with stream on the printed path (the issue's "done when")."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial

from export.program import Program
from firmware_bridge.errors import BadLinkURL
from firmware_bridge.links import BACKENDS, backend_for, open_link
from firmware_bridge.links.emu import EmuLink, parse_emu_url
from firmware_bridge.links.serial_port import SerialLink
from firmware_bridge.recorder import TelemetryRecorder
from firmware_bridge.session import Session
from planner.timing.telemetry import read_telemetry

from .conftest import MAZE, ROOT

EMU = f"emu://?maze={MAZE}&truth=fast&speed=0"


def test_one_string_picks_the_backend():
    assert {backend_for(EMU), backend_for("tcp://127.0.0.1:1"), backend_for("/dev/ttyUSB0"),
            backend_for("COM3"), backend_for("socket://h:1"), backend_for("loop://")} == {"emu", "tcp", "serial"}
    assert set(BACKENDS) >= {"emu", "tcp", "serial"}
    assert isinstance(open_link(EMU), EmuLink)
    assert isinstance(open_link("loop://"), SerialLink)


def test_emu_url_options_are_typed_and_checked():
    options = parse_emu_url(f"emu://?maze={MAZE}&seed=3&faults=0.01&baud=921600&speed=0&unplug=1:2")
    assert options["seed"] == 3 and options["faults"] == 0.01 and options["baud"] == 921600
    assert options["unplug"] == (1.0, 2.0)
    for bad, reason in (("emu://?seed=1", "needs maze"), (f"emu://?maze={MAZE}&sped=1", "unknown emu:// option 'sped'"),
                        (f"emu://?maze={MAZE}&faults=x", "not a number"), (f"emu://?maze={MAZE}&faults=2", "0..1")):
        with pytest.raises(BadLinkURL, match=reason):
            parse_emu_url(bad)


def test_emu_is_a_pyserial_url_too():
    port = serial.serial_for_url(f"{EMU}", baudrate=115200, timeout=0.5)
    try:
        from firmware_bridge.links.base import Link  # noqa: F401 - the handler needs no more
        from protocol import messages as M
        from protocol.definitions import VERSION
        from protocol.frames import FrameDecoder, encode_frame

        port.write(encode_frame(M.to_frame(M.Hello(VERSION, 1, 7, 0))))
        frames = []
        deadline = time.monotonic() + 3
        decoder = FrameDecoder()
        while time.monotonic() < deadline and not any(getattr(f, "msg", 0) == M.Identify.ID for f in frames):
            frames += [f for f in decoder.feed(port.read(64)) if not isinstance(f, Exception)]
        assert any(f.msg == M.Identify.ID and f.session == 7 for f in frames)
    finally:
        port.close()


def test_ctrl_c_stops_the_mouse_first():
    link = open_link(EMU)
    program = Program.from_text(" ".join(["L", "R"] * 300))

    def interrupt(done, total):
        if done >= 30:
            raise KeyboardInterrupt

    session = Session(link, on_progress=interrupt)
    with pytest.raises(KeyboardInterrupt):
        session.stream(program)
    assert session.watch.stopped is not None
    ran = len(link.emulator.executed_log)
    link.wait(2.0)
    link.emulator.advance(link.time())
    assert len(link.emulator.executed_log) == ran < len(program)


def test_monitor_prints_telemetry_of_a_program_started_elsewhere(tmp_path):
    link = open_link(EMU)
    program = Program.from_text(" ".join(["L", "R"] * 50))
    starter = Session(link)
    starter.flash(program)
    starter.host.run(program.crc32)
    for _ in range(3):
        starter.step()
    seen = []
    recorder = TelemetryRecorder(tmp_path, "bot")
    monitor = Session(link, recorder=recorder, on_telemetry=seen.append)
    monitor.monitor(seconds=2.0)
    assert len(seen) > 20 and all(t.source == 1 for t in seen)
    assert len(read_telemetry(recorder.path)) == len(seen)


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pty")
def test_emulate_pty_then_stream_on_the_printed_path_reaches_the_goal(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    server = subprocess.Popen([sys.executable, "-m", "micromouse", "emulate", str(MAZE), "--pty", "--json",
                               "--truth", "fast", "--seconds", "60"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        info = json.loads(server.stdout.readline())
        done = subprocess.run([sys.executable, "-m", "micromouse", "stream", str(MAZE), "--port", info["port"],
                               "--json", "--telemetry-dir", str(tmp_path / "td")],
                              capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
        assert done.returncode == 0, done.stderr
        result = json.loads(done.stdout)
        assert result["commands_executed"] == result["commands"] > 0
        rows = read_telemetry(result["telemetry"])
        assert len(rows) == result["commands"]
        assert Path(result["telemetry"]).parent == tmp_path / "td" / "mouse"
    finally:
        server.terminate()                          # SIGTERM ends it like Ctrl-C, with its summary
        _, err = server.communicate(timeout=10)
    assert "commands executed, 0 crashes" in err


def test_plan_writes_a_program_file_that_stream_reads(tmp_path, monkeypatch, capsys):
    from export.program import load_program_file
    from micromouse.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["plan", str(MAZE), "--planner", "fastest", "-o", "out/run.prog"]) == 0
    file = load_program_file(tmp_path / "out" / "run.prog")
    assert file.planner == "fastest" and file.timing == "stuart" and file.predicted_s > 0
    capsys.readouterr()
    assert main(["stream", "out/run.prog", "--port", EMU, "--json", "--no-log"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["program"] == file.program.text and result["predicted_s"] == file.predicted_s
    assert main(["plan", str(MAZE), "-o", "/proc/no-such-folder/run.prog"]) == 2
    assert "cannot create its folder /proc/no-such-folder" in capsys.readouterr().err
