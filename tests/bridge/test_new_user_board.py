"""The board commands (emulate, flash, run, stream, monitor) as a new user meets them: bad
ports and paths give one line and exit 2, an ``emu://`` board keeps its flash in a file,
Ctrl-C says what ran, and the telemetry CSV names its units (issue 17)."""

from __future__ import annotations

import json
import socket

import pytest

from micromouse.cli import main

from .conftest import MAZE

EMU = f"emu://?maze={MAZE}&truth=fast&speed=0"


def one_line(capsys, argv, code=2):
    """Run ``argv``; assert the exit code and one stderr line; return that line."""
    assert main(argv) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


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
    (f"emu://?maze={MAZE}&program_capacity=-1", "program_capacity=-1 is outside 16..1048576"),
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
