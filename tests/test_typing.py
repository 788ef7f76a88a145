"""The public API stays mypy-clean (DESIGN.md: typed, like httpx and attrs)."""

import subprocess
import sys
from pathlib import Path

from requirements import need_module

ROOT = Path(__file__).resolve().parents[1]


def test_mypy_finds_no_errors():
    need_module("mypy")
    done = subprocess.run([sys.executable, "-m", "mypy", "--cache-dir", str(ROOT / ".mypy_cache")],
                          cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
