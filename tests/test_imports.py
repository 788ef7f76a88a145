"""``import planner`` stays light: no torch, scipy or numba at import (the RL, calibration
and the compiled planner load them inside the function that needs them)."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("torch", "scipy", "numba", "matplotlib")


@pytest.mark.parametrize("modules", [
    "planner",
    "planner.route.fastest, planner.maze.lattice, planner.timing.program, planner.plan, planner.commands, "
    "planner.timing, planner.route.compare, planner.route.search, planner.maze.formats",
])
def test_importing_the_planner_loads_no_heavy_library(modules):
    code = (f"import sys, {modules}\n"
            f"heavy = [m for m in {HEAVY!r} if m in sys.modules]\n"
            "assert not heavy, heavy\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
