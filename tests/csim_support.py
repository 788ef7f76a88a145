"""The C stand-in firmware (firmware_bridge/c/standin) for tests: built once per configuration and
session, started on a pty or on stdin/stdout, and a view of its log shaped like the Python
emulator's (``executed_log``, ``crashes``, ``at_goal()``, ``mcu.program_crc``) so the bridge's
integration suite checks the same facts against both."""

from __future__ import annotations

import hashlib
import os
import select
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from firmware_bridge.links import open_link
from firmware_bridge.links.base import Link
from firmware_bridge.errors import PortLost
from requirements import need_tool

ROOT = Path(__file__).resolve().parents[1]
C_DIR = ROOT / "firmware_bridge" / "c"
_BUILT: dict[str, Path] = {}
#: identify fields a test may ask for, as the compile-time macro that sizes them
_SIZES = {"program_capacity": "MM_CFG_PROGRAM_CAPACITY", "stream_capacity": "MM_CFG_STREAM_CAPACITY",
          "rx_capacity": "MM_CFG_RX_CAPACITY"}


def require(tool: str) -> str:
    """The tool's path; skips where it is absent (fails under CI=true, where scripts/c_tools.sh
    installs it)."""
    return need_tool(tool)


def make(target: str, *, config: str = "", build: str = "build", timeout: float = 240.0,
         variables: tuple[str, ...] = (), folder: Path = C_DIR) -> str:
    """Run ``make TARGET`` in firmware_bridge/c (or ``folder``, a copy of it); returns its stdout
    and stderr (fails the test on error)."""
    require("make")
    done = subprocess.run(["make", "-s", f"BUILD={build}", f"CONFIG={config}", *variables, target], cwd=folder,
                          capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        pytest.fail(f"make {target} failed:\n{done.stdout}\n{done.stderr}")
    return done.stdout + done.stderr


def standin(config: str = "", *, sanitized: bool = True) -> Path:
    """The stand-in binary for a -D configuration, built once per session (sanitizers on)."""
    key = f"{config}|{sanitized}"
    if key not in _BUILT:
        require("gcc")
        tag = hashlib.sha1(config.encode()).hexdigest()[:8] if config else "default"
        build = f"build/tests-{tag}"
        target = "asan" if sanitized else "standin"
        make(target, config=config, build=build)
        _BUILT[key] = C_DIR / build / ("mm_standin_asan" if sanitized else "mm_standin")
    return _BUILT[key]


def lattice_file(maze_path: Path, out: Path) -> Path:
    """The maze as the stand-in reads it: the planner's lattice (cell centres and open walls)."""
    from planner.maze.lattice import lattice_open, start_pose
    from planner.maze.formats import load_maze
    maze = load_maze(maze_path)
    grid = lattice_open(maze)
    x, y, h = start_pose(maze)
    rows = ["".join("1" if grid[i, j] else "0" for j in range(grid.shape[1])) for i in range(grid.shape[0])]
    out.write_text(f"{grid.shape[0]} {grid.shape[1]} {x} {y} {h}\n" + "\n".join(rows) + "\n")
    return out


@dataclass(frozen=True)
class Executed:
    """One motion the stand-in started (as firmware_bridge.emulator's actuator record)."""

    source: str
    index: int
    raw: bytes


class _Mcu:
    def __init__(self, view: "StandInView") -> None:
        self._view = view

    @property
    def buffer(self) -> list[None]:
        """Stream commands waiting on the board (one entry each), as the stand-in last logged."""
        counts = [int(f[1]) for f in self._view.lines() if f[0] == "Q"]
        return [None] * (counts[-1] if counts else 0)

    @property
    def program_crc(self) -> int:
        crcs = [int(f[1], 16) for f in self._view.lines() if f[0] == "S"]
        return crcs[-1] if crcs else 0


class StandInView:
    """What the Python emulator tells tests, read from the stand-in's log."""

    def __init__(self, log: Path, maze_path: Path | None) -> None:
        self.log = log
        self.maze_path = maze_path
        self.mcu = _Mcu(self)

    def lines(self) -> list[list[str]]:
        if not self.log.exists():
            return []
        return [line.split() for line in self.log.read_text().splitlines() if line.strip()]

    @property
    def executed_log(self) -> list[Executed]:
        return [Executed("stream" if f[1] == "0" else "program", int(f[2]), bytes.fromhex(f[3]))
                for f in self.lines() if f[0] == "X"]

    @property
    def crashes(self) -> list[Executed]:
        return [Executed("stream" if f[1] == "0" else "program", int(f[2]), b"")
                for f in self.lines() if f[0] == "C"]

    @property
    def boots(self) -> int:
        return sum(1 for f in self.lines() if f[0] == "B")

    def at_goal(self) -> bool:
        from planner.maze.formats import load_maze
        poses = [f for f in self.lines() if f[0] in ("P", "C", "X")]
        if not poses or poses[-1][0] != "P" or self.maze_path is None:
            return False
        x, y = int(poses[-1][1]), int(poses[-1][2])
        return x % 2 == 1 and y % 2 == 1 and ((x - 1) // 2, (y - 1) // 2) in load_maze(self.maze_path).goals


class StandIn:
    """One running stand-in process; :meth:`stop` ends it and fails on a sanitizer report."""

    def __init__(self, tmp: Path, *, pty: bool, maze_path: Path | None = None, config: str = "",
                 args: tuple[str, ...] = ()) -> None:
        tmp.mkdir(parents=True, exist_ok=True)
        self.log = tmp / "standin.log"
        self.stderr_path = tmp / "standin.stderr"
        command = [str(standin(config)), "--log", str(self.log), "--ms-per-cell", "3", "--ms-per-turn", "4"]
        if maze_path is not None:
            command += ["--maze", str(lattice_file(maze_path, tmp / "maze.lattice"))]
        command += list(args)
        if pty:
            command.append("--pty")
        env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0",
                   UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
        self._stderr = self.stderr_path.open("w")
        self.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=self._stderr, env=env)
        self.path = ""
        if pty:
            assert self.process.stdout is not None
            self.path = self.process.stdout.readline().decode().strip()
            assert self.path.startswith("/dev/"), self.path
        self.view = StandInView(self.log, maze_path)
        # its first boot is logged once its signal handlers are in place: a stop before that
        # (a test that opens a board and closes it at once) would kill it instead of ending it
        deadline = time.monotonic() + 20.0
        while self.view.boots == 0 and self.process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)

    def reset(self) -> None:
        """A warm reset (SIGUSR1): RAM lost but the retained block and the flash kept."""
        self.process.send_signal(signal.SIGUSR1)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._stderr.close()
        report = self.stderr_path.read_text()
        assert self.process.returncode == 0 and "Sanitizer" not in report and "runtime error" not in report, \
            f"stand-in exited {self.process.returncode}:\n{report[-4000:]}"


class ProcessLink(Link):
    """A Link over a child process's stdin/stdout (the stand-in's stdio mode)."""

    backend = "stdio"

    def __init__(self, process: subprocess.Popen[bytes]) -> None:
        super().__init__("stdio")
        self.process = process

    def write(self, data: bytes) -> None:
        assert self.process.stdin is not None
        try:
            self.process.stdin.write(data)
            self.process.stdin.flush()
        except (BrokenPipeError, ValueError):
            raise PortLost("stdio: the stand-in is gone") from None
        self.bytes_written += len(data)

    def read(self, timeout: float) -> bytes:
        assert self.process.stdout is not None
        fd = self.process.stdout.fileno()
        ready, _, _ = select.select([fd], [], [], max(timeout, 0.0))
        if not ready:
            return b""
        data = os.read(fd, 65536)
        if not data:
            time.sleep(timeout)
            return b""
        self.bytes_read += len(data)
        return data

    def close(self) -> None:
        if self.process.stdin is not None and not self.process.stdin.closed:
            try:
                self.process.stdin.close()
            except BrokenPipeError:
                pass


class CBoard:
    """A C stand-in behind a link, shaped like tests/bridge/conftest.py's Board."""

    def __init__(self, kind: str, tmp: Path, maze_path: Path, **changes: Any) -> None:
        unknown = sorted(set(changes) - set(_SIZES))
        if unknown:
            pytest.skip(f"the C stand-in has no option {unknown[0]}")
        config = " ".join(f"-D{_SIZES[k]}={int(v)}u" for k, v in sorted(changes.items()))
        self.standin = StandIn(tmp, pty=kind == "c-pty", maze_path=maze_path, config=config)
        self.link: Link = open_link(self.standin.path) if kind == "c-pty" else ProcessLink(self.standin.process)
        self.emulator = self.standin.view
        self.server = None

    def close(self) -> None:
        self.link.close()
        self.standin.stop()


_COUNTER = [0]


def open_c_board(kind: str, maze_path: Path, **changes: Any) -> CBoard:
    """A C stand-in board for the bridge's integration suite (kinds ``c-pty``, ``c-stdio``)."""
    import tempfile
    _COUNTER[0] += 1
    tmp = Path(tempfile.mkdtemp(prefix=f"csim-{kind}-{_COUNTER[0]}-"))
    return CBoard(kind, tmp, maze_path, **changes)
