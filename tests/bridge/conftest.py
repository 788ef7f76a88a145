"""Backends for the bridge's integration suite: one suite, run over every Link backend
(python-can's back-to-back tests, one class per interface).

* ``emu``: the mock MCU inside the process, virtual time (``emu://?speed=0``);
* ``pty``: the mock MCU served on a raw pty pair in real time, opened as a serial port;
* ``tcp``: the mock MCU served on TCP loopback, opened as ``tcp://``;
* ``socket``: the same server through pyserial's ``socket://`` URL;
* ``c-pty``, ``c-stdio``: the C MCU library (firmware_bridge/c) built as a stand-in firmware,
  on a raw pty or on its stdin/stdout (tests/csim_support.py);
* ``hardware``: a real board on ``$MICROMOUSE_TEST_PORT`` (skipped unless it is set; the board
  must be in the maze ``$MICROMOUSE_TEST_MAZE``, default the bundled headline maze).
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from firmware_bridge.emulator import Emulator, EmulatorConfig, load_truth
from firmware_bridge.links import open_link
from firmware_bridge.links.serve import EmulatorServer, PtyEndpoint, TcpEndpoint
from planner.maze.formats import load_maze

ROOT = Path(__file__).resolve().parents[2]
MAZE = Path(os.environ.get("MICROMOUSE_TEST_MAZE", ROOT / "mazes" / "headline.txt"))


class Board:
    """One opened backend: its link, and the emulator behind it when there is one."""

    def __init__(self, link: Any, emulator: Emulator | None, server: EmulatorServer | None = None) -> None:
        self.link = link
        self.emulator = emulator
        self.server = server

    def close(self) -> None:
        self.link.close()
        if self.server is not None:
            self.server.stop()


def _emulator(**changes: Any) -> Emulator:
    return Emulator(load_maze(MAZE), load_truth("fast"), replace(EmulatorConfig(), **changes))


def open_board(kind: str, **changes: Any) -> Any:
    if kind.startswith("c-"):          # the C MCU library's stand-in firmware (tests/csim_support.py)
        from csim_support import open_c_board
        return open_c_board(kind, MAZE, **changes)
    if kind == "emu":
        query = "".join(f"&{k}={v}" for k, v in changes.items())
        link = open_link(f"emu://?maze={MAZE}&truth=fast&speed=0{query}")
        return Board(link, link.emulator)
    if kind == "hardware":
        port = os.environ.get("MICROMOUSE_TEST_PORT")
        if not port:
            pytest.skip("set MICROMOUSE_TEST_PORT to run the suite on a real board")
        if changes:
            pytest.skip("needs an emulated board option")
        return Board(open_link(port, baud=int(os.environ.get("MICROMOUSE_TEST_BAUD", "115200"))), None)
    emulator = _emulator(**changes)
    endpoint = PtyEndpoint() if kind == "pty" else TcpEndpoint(0)
    server = EmulatorServer(emulator, endpoint).start()
    url = endpoint.path if kind != "tcp" else f"tcp://127.0.0.1:{endpoint.port}"  # type: ignore[attr-defined]
    return Board(open_link(url), emulator, server)


BACKENDS = ("emu", "pty", "tcp", "socket", "hardware", "c-pty", "c-stdio")


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def board_factory(backend: str):
    opened: list[Board] = []

    def make(**changes: Any) -> Board:
        board = open_board(backend, **changes)
        opened.append(board)
        return board

    yield make
    for board in opened:
        board.close()


@pytest.fixture(scope="session")
def maze_path() -> Path:
    return MAZE
