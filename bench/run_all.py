"""Run every benchmark in this folder (``bench_*.py``) one after another, with defaults.

``make bench`` runs this. Each benchmark prints its own figures; this prints a heading per
benchmark and, at the end, which ones failed (exit status 1 if any did). Benchmarks are run
by hand, never in the test suite: the machines are shared and their timings noisy.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def benchmarks() -> list[Path]:
    """Every benchmark script here, in name order."""
    return sorted(HERE.glob("bench_*.py"))


def main() -> int:
    failed = []
    for script in benchmarks():
        print(f"== {script.name}", flush=True)
        started = time.perf_counter()
        done = subprocess.run([sys.executable, str(script)], cwd=HERE.parent)
        print(f"== {script.name}: exit {done.returncode} in {time.perf_counter() - started:.0f} s",
              flush=True)
        if done.returncode != 0:
            failed.append(script.name)
    if failed:
        print("failed: " + ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
