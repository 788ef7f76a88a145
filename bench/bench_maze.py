"""Parse and BFS time per maze over the shared corpus, by maze size.

    .venv/bin/python bench/bench_maze.py [--corpus ../shared/mazes] [--repeat 20] [--json]

Prints, for 16x16 and 32x32 (and the other sizes found), the median and max over mazes of
each maze's median parse time and BFS time, and the same BFS through a plain heapq search
for comparison (why planner.route.search uses scipy's csgraph). Run by hand, never in CI: the
machines are shared and noisy, so only medians and ratios from one run mean anything.
"""

from __future__ import annotations

import argparse
import heapq
import json
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.errors import MazeFormatError, NoRouteError  # noqa: E402
from planner.maze.formats import find_maze_files, parse_maze  # noqa: E402
from planner.route.search import bfs  # noqa: E402


def heapq_bfs(maze):
    """Reference: the same (cell, heading) search with (moves, turns) keys in pure Python."""
    start = (maze.start, maze.start_heading)
    best = {start: (0, 0)}
    queue = [(0, 0, maze.start, maze.start_heading)]
    while queue:
        moves, turns, cell, heading = heapq.heappop(queue)
        if best[(cell, heading)] < (moves, turns):
            continue
        if cell in maze.goals:
            return moves
        for move, nxt in maze.open_moves(cell):
            q = (move - heading) % 4
            key = (moves + 1, turns + min(q, 4 - q))
            if key < best.get((nxt, move), (1 << 30, 0)):
                best[(nxt, move)] = key
                heapq.heappush(queue, (*key, nxt, move))
    return None


def median_time(fn, repeat):
    samples = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return statistics.median(samples)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "mazes")
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = defaultdict(lambda: defaultdict(list))
    for path in find_maze_files(args.corpus):
        data = path.read_bytes()
        try:
            maze = parse_maze(data, path=str(path)).maze.known()
        except MazeFormatError:
            continue
        size = f"{maze.width}x{maze.height}"
        rows[size]["parse_ms"].append(1e3 * median_time(lambda: parse_maze(data, path=str(path)), args.repeat))

        def run_bfs(search=bfs):
            try:
                search(maze)
            except NoRouteError:
                pass
        rows[size]["bfs_ms"].append(1e3 * median_time(run_bfs, args.repeat))
        rows[size]["heapq_bfs_ms"].append(1e3 * median_time(lambda: heapq_bfs(maze), max(3, args.repeat // 4)))
    summary = {size: {"mazes": len(m["parse_ms"]),
                      **{f"{k}_median": round(statistics.median(v), 4) for k, v in m.items()},
                      **{f"{k}_max": round(max(v), 4) for k, v in m.items()}}
               for size, m in sorted(rows.items(), key=lambda kv: -len(kv[1]["parse_ms"]))}
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"{'size':>7} {'mazes':>5} {'parse med':>10} {'parse max':>10} {'bfs med':>9} {'bfs max':>9} "
          f"{'heapq med':>10} {'ratio':>6}   (ms)")
    for size, s in summary.items():
        ratio = s["heapq_bfs_ms_median"] / s["bfs_ms_median"]
        print(f"{size:>7} {s['mazes']:>5} {s['parse_ms_median']:>10.3f} {s['parse_ms_max']:>10.3f} "
              f"{s['bfs_ms_median']:>9.3f} {s['bfs_ms_max']:>9.3f} {s['heapq_bfs_ms_median']:>10.3f} {ratio:>6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
