"""Benchmark the search run (issue 14) over the contest corpus, per strategy.

Every readable 16x16 maze in ../shared/mazes (once per wall layout; ``--size 32`` for the
32x32 ones), searched from the start knowing only the boundary and the start cell, with
each strategy (floodfill, fastest; rl, the shipped learned search policy, with
``--strategies floodfill,rl``). Per strategy: runs that finished (goal reached, fast run
proven, back at the start), the median and worst search time (start to goal), explore time
(until the fast run is proven), return time, cells visited; the fast run on the final known
map against the fast run with the whole maze known (equal by the stopping rule: the ratio
checks it), and the fast run one could make on the map known on first reaching the goal
(what the explore phase buys); the planner's time per cell (strategy decision plus proof
upkeep; the median, 95th percentile and max over every step of every run).

Not a timed test: run it by hand (it takes minutes), report medians.

    .venv/bin/python bench/bench_explore.py                       # 16x16, classic timing
    .venv/bin/python bench/bench_explore.py --size 32 --timing kerikun-halfsize
    .venv/bin/python bench/bench_explore.py --limit 20 --jobs 2

Writes ``bench/results/explore_<size>.jsonl`` as runs finish (``--resume`` continues a
stopped run, ``--summarise`` only summarises), ``bench/results/explore_<size>.tsv`` (one row
per maze and strategy) and ``bench/results/explore_<size>.md`` (the summary table, with the
command that made it). Mazes run in a seeded shuffled order, so a part covers every
collection.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.errors import NoRouteError, PlannerError  # noqa: E402
from planner.explore import ExploreConfig, FastestSearch, FloodFill, Phase  # noqa: E402
from planner.explore.explorer import finish, run_steps  # noqa: E402
from planner.route.fastest import plan_fastest  # noqa: E402
from planner.maze.formats import find_maze_files, load_maze  # noqa: E402
from planner.timing import load_timing  # noqa: E402

CORPUS = ROOT.parent / "shared" / "mazes"
RESULTS = ROOT / "bench" / "results"
COLUMNS = ("maze", "strategy", "success", "search_time_s", "explore_time_s", "return_time_s",
           "cells_visited", "cells", "steps", "replans", "fast_run_time_s",
           "optimal_fast_run_time_s", "fast_run_at_goal_s", "planner_median_ms",
           "planner_max_ms", "wall_s")


def corpus_mazes(size: int, exclude: tuple[str, ...] = ("training",)) -> list[tuple[str, object]]:
    """(name, maze) for every readable ``size`` x ``size`` corpus maze, once per layout,
    leaving out paths with a part in ``exclude`` (the training mazes are not contest mazes)."""
    seen = set()
    found = []
    for path in find_maze_files(CORPUS):
        if set(path.relative_to(CORPUS).parts) & set(exclude):
            continue
        try:
            maze = load_maze(path).known()
        except (PlannerError, OSError):
            continue
        if maze.size != (size, size):
            continue
        key = (maze.horizontal, maze.vertical, maze.start, maze.goals)
        if key in seen:
            continue
        seen.add(key)
        found.append((str(path.relative_to(CORPUS)), maze))
    return found


_LEARNED: dict[str, object] = {}


def run_one(job: tuple[str, object, str, str, str, str]) -> dict[str, object]:
    name, truth, strategy_name, timing, search_profile, fast_profile = job
    model = load_timing(timing)
    config = ExploreConfig(model, search_profile=search_profile, fast_profile=fast_profile)
    strategy: object
    if strategy_name == "floodfill":
        strategy = FloodFill()
    elif strategy_name == "fastest":
        strategy = FastestSearch(model, search_profile)
    else:  # rl: the shipped learned search policy (planner/explore/learned.py)
        from planner.explore.learned import LearnedSearch

        strategy = _LEARNED.setdefault("search", LearnedSearch.load("search"))
    started = time.perf_counter()
    records = []
    at_goal: float | None = None
    state = None
    for state, record in run_steps(truth, strategy, config):  # type: ignore[arg-type]
        if record is not None:
            records.append(record)
            if record.phase == Phase.SEARCH and state.phase != Phase.SEARCH and state.phase != Phase.FAILED:
                try:
                    at_goal = plan_fastest(state.known.known(), model, fast_profile).time_s
                except NoRouteError:
                    at_goal = None
    assert state is not None
    result = finish(truth, strategy.name, state, tuple(records), config)  # type: ignore[arg-type]
    planner_ms = sorted(1000 * r.planner_s for r in records) or [0.0]
    return {"maze": name, "strategy": strategy_name, "success": result.success,
            "search_time_s": result.search_time_s, "explore_time_s": result.explore_time_s,
            "return_time_s": result.return_time_s, "cells_visited": result.cells_visited,
            "cells": truth.width * truth.height, "steps": state.steps,  # type: ignore[attr-defined]
            "replans": state.replans, "fast_run_time_s": result.fast_run_time_s,
            "optimal_fast_run_time_s": result.optimal_fast_run_time_s,
            "fast_run_at_goal_s": at_goal, "planner_median_ms": statistics.median(planner_ms),
            "planner_max_ms": planner_ms[-1], "wall_s": time.perf_counter() - started,
            "_planner_ms": [round(ms, 3) for ms in planner_ms]}


def _cell(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4f}"
    return str(value)


def _stats(values: list[float], fmt: str = ".2f") -> str:
    if not values:
        return "-"
    return f"{format(statistics.median(values), fmt)} / {format(max(values), fmt)}"


def summarise(rows: list[dict[str, object]], strategies: list[str]) -> list[str]:
    lines = ["| strategy | finished | search s (median / worst) | explore until proven s | "
             "return s | cells visited | % of maze | fast run / optimum | fast run at goal / optimum | "
             "planner ms per cell (median / p95 / max) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for strategy in strategies:
        mine = [r for r in rows if r["strategy"] == strategy]
        reachable = [r for r in mine if r["optimal_fast_run_time_s"] is not None]
        done = [r for r in reachable if r["success"]]
        ratio = [r["fast_run_time_s"] / r["optimal_fast_run_time_s"] for r in done]  # type: ignore[operator]
        at_goal = [r["fast_run_at_goal_s"] / r["optimal_fast_run_time_s"] for r in done  # type: ignore[operator]
                   if r["fast_run_at_goal_s"] is not None]
        planner = sorted(ms for r in mine for ms in r["_planner_ms"])  # type: ignore[attr-defined]
        p95 = planner[int(0.95 * (len(planner) - 1))] if planner else 0.0
        lines.append(
            f"| {strategy} | {len(done)}/{len(reachable)} | "
            f"{_stats([r['search_time_s'] for r in done])} | "  # type: ignore[misc]
            f"{_stats([r['explore_time_s'] for r in done])} | "  # type: ignore[misc]
            f"{_stats([r['return_time_s'] for r in done])} | "  # type: ignore[misc]
            f"{_stats([float(r['cells_visited']) for r in done], '.0f')} | "  # type: ignore[arg-type]
            f"{_stats([100 * r['cells_visited'] / r['cells'] for r in done], '.0f')} | "  # type: ignore[operator]
            f"{_stats(ratio, '.3f')} | {_stats(at_goal, '.3f')} | "
            f"{statistics.median(planner) if planner else 0:.2f} / {p95:.2f} / {planner[-1] if planner else 0:.1f} |")
    return lines


def write_summary(rows: list[dict[str, object]], strategies: list[str], args: argparse.Namespace,
                  timing: str, total: int, wall_s: float) -> list[str]:
    rows = sorted(rows, key=lambda r: (str(r["maze"]), str(r["strategy"])))
    tsv = RESULTS / f"explore_{args.size}{args.tag}.tsv"
    tsv.write_text("\t".join(COLUMNS) + "\n" + "".join(
        "\t".join(_cell(row[c]) for c in COLUMNS) + "\n" for row in rows))
    mazes = len({r["maze"] for r in rows})
    command = " ".join(["bench/bench_explore.py", *sys.argv[1:]])
    header = [f"# Search runs on {mazes} of {total} {args.size}x{args.size} corpus mazes",
              "", f"`{command}`: timing {timing}, search profile {args.profile}, fast run "
              f"{args.fast_profile}, sensors front/left/right; {wall_s:.0f} s wall.",
              "Times are the timing model's predictions; median / worst over the runs that "
              "finished (mazes with a route).", ""]
    table = header + summarise(rows, strategies)
    (RESULTS / f"explore_{args.size}{args.tag}.md").write_text("\n".join(table) + "\n")
    return table


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=16, choices=(16, 32))
    parser.add_argument("--timing", default=None, help="default: classic (16), kerikun-halfsize (32)")
    parser.add_argument("--profile", default="smooth", choices=("pivot", "smooth"),
                        help="search profile (default: smooth)")
    parser.add_argument("--fast-profile", default="diagonal")
    parser.add_argument("--strategies", default="floodfill,fastest")
    parser.add_argument("--limit", type=int, default=None, help="only the first N mazes")
    parser.add_argument("--tag", default="", help="suffix of the result files (explore_16<tag>.md), so a "
                                                  "partial or extra run leaves the full tables alone")
    parser.add_argument("--exclude", default="training",
                        help="leave out corpus folders with these names (default: training)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default: 1)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the runs already in explore_<size>.jsonl, run the rest")
    parser.add_argument("--summarise", action="store_true",
                        help="only summarise the runs in explore_<size>.jsonl")
    args = parser.parse_args()
    timing = args.timing or ("classic" if args.size == 16 else "kerikun-halfsize")
    strategies = args.strategies.split(",")
    mazes = corpus_mazes(args.size, tuple(args.exclude.split(",")) if args.exclude else ())[:args.limit]
    # A seeded shuffle, so that a run stopped part-way still covers every collection.
    order = random.Random(0).sample(range(len(mazes)), len(mazes))
    jobs = [(mazes[i][0], mazes[i][1], s, timing, args.profile, args.fast_profile)
            for i in order for s in strategies]
    RESULTS.mkdir(parents=True, exist_ok=True)
    log = RESULTS / f"explore_{args.size}{args.tag}.jsonl"
    rows: list[dict[str, object]] = []
    if args.resume or args.summarise:
        rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()] if log.exists() else []
    elif log.exists():
        log.unlink()
    done = {(r["maze"], r["strategy"]) for r in rows}
    jobs = [] if args.summarise else [job for job in jobs if (job[0], job[2]) not in done]
    started = time.perf_counter()

    def record(row: dict[str, object]) -> None:
        rows.append(row)
        with log.open("a") as out:
            out.write(json.dumps(row) + "\n")
        print(f"\r{len(rows)}/{len(rows) + len(jobs) - index}", end="", file=sys.stderr, flush=True)

    if args.jobs > 1:
        from multiprocessing import Pool

        with Pool(args.jobs) as pool:
            for index, row in enumerate(pool.imap_unordered(run_one, jobs), 1):
                record(row)
    else:
        for index, job in enumerate(jobs, 1):
            record(run_one(job))
    print(file=sys.stderr)
    table = write_summary(rows, strategies, args, timing, len(mazes), time.perf_counter() - started)
    print("\n".join(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
