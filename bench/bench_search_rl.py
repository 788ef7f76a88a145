"""Benchmark the learned search policy against flood-fill (issue 14 item 6), zero-shot on the
contest 16x16 mazes of ../shared/mazes (once per wall layout; the training mazes left out).

The search phase (start to the first goal cell) of every maze, in the exploration sim
(:class:`planner.explore.learned.SearchSim`: the RL sim's pivot commands, each timed from
rest to rest by the timing model; front, left and right sensors; moves masked by the known
walls only, a straight meeting a wall it assumed open stops short). Both agents run in the
same sim: the policy greedy, flood-fill as :class:`~planner.explore.learned.SimFloodFill`.
Per agent: success, crash and timeout rates (timeout: ``--max-steps`` commands), the median
and worst search time, the median cells visited, and head to head how often the policy's
search was faster.

    .venv/bin/python bench/bench_search_rl.py                     # the shipped policy
    .venv/bin/python bench/bench_search_rl.py --policy runs/search/search.pt --limit 100

Writes ``bench/results/search_rl_16.md`` (the table, with the command) and ``.tsv`` (per maze).
"""

from __future__ import annotations

import argparse
import shlex
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from bench_explore import RESULTS, corpus_mazes  # noqa: E402
from planner.explore.learned import SimFloodFill, evaluate_search, load_search_policy  # noqa: E402
from planner.rl.sim import action_table, action_times  # noqa: E402
from planner.timing import load_timing  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="search", help="shipped name or checkpoint (default: search)")
    parser.add_argument("--timing", default="classic")
    parser.add_argument("--limit", type=int, default=None, help="only the first N mazes")
    parser.add_argument("--max-steps", type=int, default=1024, help="commands before a timeout (default: 1024)")
    parser.add_argument("--chunk", type=int, default=64, help="mazes per batched sim (default: 64)")
    args = parser.parse_args()
    started = time.perf_counter()
    named = corpus_mazes(16)[: args.limit]
    names, mazes = [n for n, _ in named], [m for _, m in named]
    table = action_times(action_table(16), load_timing(args.timing))
    policy, _ = load_search_policy(args.policy)
    agents = {"floodfill": SimFloodFill(), "rl": policy}
    per: dict[str, dict[str, list]] = {}
    for name, agent in agents.items():
        rows: dict[str, list] = {"outcome": [], "search_time_s": [], "cells_visited": []}
        for i in range(0, len(mazes), args.chunk):
            part = evaluate_search(agent, mazes[i:i + args.chunk], table, max_steps=args.max_steps, per_maze=True)
            for key in rows:
                rows[key] += part[key]
            print(f"{name}: {min(i + args.chunk, len(mazes))}/{len(mazes)}", file=sys.stderr, flush=True)
        per[name] = rows
    lines = [f"Search phase (start to goal) on {len(mazes)} contest 16x16 mazes, timing {args.timing}, "
             f"pivot commands timed from rest, sensors front/left/right, timeout {args.max_steps} commands; "
             f"{time.perf_counter() - started:.0f} s wall.",
             "", "    " + "python bench/bench_search_rl.py " + " ".join(shlex.quote(a) for a in sys.argv[1:]), "",
             "| agent | success | crash | timeout | median search s | worst search s | median cells visited |",
             "|---|---|---|---|---|---|---|"]
    for name, rows in per.items():
        n = len(rows["outcome"])
        ok = [i for i in range(n) if rows["outcome"][i] == "goal"]
        times = [rows["search_time_s"][i] for i in ok]
        cells = [rows["cells_visited"][i] for i in ok]
        rate = lambda what: f"{sum(o == what for o in rows['outcome']) / n:.1%}"  # noqa: E731
        lines.append(f"| {name} | {rate('goal')} | {rate('crash')} | {rate('timeout')} | "
                     f"{statistics.median(times):.2f} | {max(times):.2f} | {statistics.median(cells):.0f} |"
                     if ok else f"| {name} | 0 | {rate('crash')} | {rate('timeout')} | - | - | - |")
    both = [i for i in range(len(mazes)) if per["rl"]["outcome"][i] == per["floodfill"]["outcome"][i] == "goal"]
    if both:
        ratio = [per["rl"]["search_time_s"][i] / per["floodfill"]["search_time_s"][i] for i in both]
        faster = sum(r < 1 - 1e-9 for r in ratio)
        lines += ["", f"Head to head on the {len(both)} mazes both solved: the policy's search is faster on "
                      f"{faster} ({faster / len(both):.0%}), median time ratio rl/floodfill {statistics.median(ratio):.3f}, "
                      f"best {min(ratio):.3f}, worst {max(ratio):.3f}."]
    text = "\n".join(lines) + "\n"
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "search_rl_16.md").write_text(text, encoding="utf-8")
    with (RESULTS / "search_rl_16.tsv").open("w", encoding="utf-8") as out:
        out.write("maze\tagent\toutcome\tsearch_time_s\tcells_visited\n")
        for name, rows in per.items():
            for i, maze in enumerate(names):
                out.write(f"{maze}\t{name}\t{rows['outcome'][i]}\t{rows['search_time_s'][i]:.4f}\t{rows['cells_visited'][i]}\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
