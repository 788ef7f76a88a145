"""Maze generation time per kind and size, with and without contest rules.

    .venv/bin/python bench/bench_generate.py [--seeds 50] [--json]

Median and max over seeds 0..N-1 of one ``generate`` call each. Run by hand, not in CI.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.maze.generate import MAZE_KINDS, generate  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = []
    for size in (16, 32):
        for contest in (False, True):
            for kind in MAZE_KINDS:
                samples = []
                for seed in range(args.seeds):
                    start = time.perf_counter()
                    generate(kind, size, size, seed=seed, contest=contest)
                    samples.append(1e3 * (time.perf_counter() - start))
                rows.append({"kind": kind, "size": f"{size}x{size}", "contest": contest,
                             "median_ms": round(statistics.median(samples), 3),
                             "max_ms": round(max(samples), 3)})
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for row in rows:
        label = f"{row['size']}{' contest' if row['contest'] else ''}"
        print(f"{label:14s} {row['kind']:14s} median {row['median_ms']:7.3f} ms  max {row['max_ms']:7.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
