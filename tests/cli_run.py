"""Running the CLI in-process from a test, written once: the exit status with what it printed,
the one error line a user reads, the JSON object it printed."""

from __future__ import annotations

import contextlib
import io
import json
from dataclasses import dataclass
from typing import Any

import pytest

from micromouse.cli import main


@dataclass(frozen=True)
class Result:
    """What one ``micromouse ...`` run gave: exit status, stdout, stderr."""

    code: int
    out: str
    err: str

    def json(self) -> Any:
        return json.loads(self.out)


def cli(*argv: object) -> Result:
    """Run ``micromouse ARGV`` in-process; argparse's refusals give their exit status too."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as stop:  # argparse refusing an option
            code = int(stop.code or 0)
    return Result(code, out.getvalue(), err.getvalue())


def one_line(err: str) -> str:
    """The single ``micromouse: ...`` line of ``err`` (fails on a traceback or more lines)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("micromouse: "), err
    return lines[0]


def run_json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict]:
    """Exit status and the JSON object printed, for a run under capsys."""
    code = main(argv)
    return code, json.loads(capsys.readouterr().out)


def error_line(capsys: pytest.CaptureFixture[str], argv: list[str], code: int = 2) -> str:
    """Run ``argv`` under capsys; assert the exit status and one stderr line; return that line."""
    assert main(argv) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]
