"""tests/requirements.py: a missing package or tool skips a test (or, at module level, its whole
file) on a developer's machine, and fails the run under CI=true, where a skip would hide it. Run
in a pytest subprocess, to see the outcome and the exit status a CI run would see."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
MISSING_MODULE = "micromouse_no_such_module"
MISSING_TOOL = "micromouse-no-such-tool"

MODULE_LEVEL = f"""
from requirements import need_module

need_module("{MISSING_MODULE}")


def test_never_collected():
    pass
"""

IN_TESTS = f"""
from requirements import need_module, need_tool


def test_module():
    need_module("{MISSING_MODULE}")


def test_tool():
    need_tool("{MISSING_TOOL}")


def test_present():
    assert need_module("os").sep
    assert need_tool("sh")
"""


PASSING = """
def test_elsewhere():
    pass
"""


def run_pytest(folder: Path, source: str, *, ci: bool) -> subprocess.CompletedProcess[str]:
    """pytest on test_probe.py (``source``) beside a file whose one test passes."""
    (folder / "test_probe.py").write_text(source)
    (folder / "test_zz_passing.py").write_text(PASSING)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci:
        env["CI"] = "true"
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider"],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("ci", [False, True], ids=["local", "ci"])
def test_a_missing_module_at_module_level_skips_the_file_locally_and_fails_the_run_under_ci(tmp_path, ci):
    done = run_pytest(tmp_path, MODULE_LEVEL, ci=ci)
    out = done.stdout + done.stderr
    assert MISSING_MODULE in out and "test_probe.py" in out, out
    if ci:
        assert done.returncode == 2, out      # a collection error: the run stops before any test
        assert "1 error" in out and "required under CI=true" in out, out
        assert "skipped" not in out and "passed" not in out, out
    else:
        assert done.returncode == 0, out
        assert "1 passed, 1 skipped" in out and "error" not in out, out


@pytest.mark.parametrize("ci", [False, True], ids=["local", "ci"])
def test_a_missing_module_or_tool_in_a_test_skips_it_locally_and_fails_it_under_ci(tmp_path, ci):
    done = run_pytest(tmp_path, IN_TESTS, ci=ci)
    out = done.stdout + done.stderr
    assert MISSING_MODULE in out and MISSING_TOOL in out, out
    if ci:
        assert done.returncode == 1, out
        assert "2 failed, 2 passed" in out and out.count("required under CI=true") >= 2, out
    else:
        assert done.returncode == 0, out
        assert "2 passed, 2 skipped" in out, out
