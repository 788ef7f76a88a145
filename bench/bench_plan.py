"""Benchmark the fastest-time planner, and write the kerikun parity table.

Planning time per maze is ``plan_fastest`` end to end (graph build, search and program
recovery), the median of ``--repeats`` runs after one warm-up run; reported per profile as
the median and max over the corpus's 16x16 and 32x32 mazes. Not a timed test: run it by
hand on a quiet machine.

    .venv/bin/python bench/bench_plan.py [--timing kerikun-halfsize] [--repeats 5] [--json]
        [--baseline REV|scipy] [--clock wall|cpu] [--limit N]

``--limit N`` times only the first N corpus mazes of each size (a quick before/after look).

``--baseline`` times an older planner in the same run, beside the new one: ``scipy`` is this
tree's numpy-graph-and-scipy search (``MICROMOUSE_PLANNER=scipy``), anything else a git
revision checked out into a temporary worktree (``git worktree add --detach``, removed after)
whose ``planner`` this script imports in a subprocess. ``--clock cpu`` measures process CPU
time instead of wall time (on a shared machine it leaves out the time other processes hold
the CPU).

``--compare`` also runs the shortest-versus-fastest comparison over every readable corpus
file for each preset and profile and writes ``bench/results/compare_corpus.tsv``.

Writes ``bench/results/kerikun_parity.tsv``: every kerikun11 maze, the library's reference
cost where one was measured, and the planner's cost with the library's move set
(``kerikun-fast``), with the full ``diagonal`` profile, and unrounded.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# --planner-root: time the planner of another checkout (the baseline's worktree)
_PLANNER_ROOT = (sys.argv[sys.argv.index("--planner-root") + 1] if "--planner-root" in sys.argv
                 else str(ROOT))
sys.path.insert(0, _PLANNER_ROOT)

from planner.errors import NoRouteError, PlannerError  # noqa: E402
from planner.route.fastest import plan_fastest  # noqa: E402
from planner.maze.formats import find_maze_files, load_maze  # noqa: E402
from planner.timing import load_timing, replace_params  # noqa: E402

CORPUS = ROOT.parent / "shared" / "mazes"
KERIKUN = CORPUS / "kerikun11-micromouse-maze-data" / "data"
REFERENCE_MS = {
    "16MM2012CX": 10136, "16MM2013CX": 13552, "16MM2015CX": 12486, "16MM2017CX": 16222,
    "16MM2018CX": 11216, "16MM2017HX_pre": 8666, "21MM2015HX_Taiwan": 12916,
    "32MM2008HX": 11856, "32MM2011HX": 9218, "32MM2012HX": 21478, "32MM2018HX": 27350,
    "32MM2023HX": 15596,
}


def corpus_mazes():
    """(path, maze) for every readable corpus maze of size 16x16 or 32x32, once per layout."""
    seen = set()
    for path in find_maze_files(CORPUS):
        try:
            maze = load_maze(path).known()
        except (PlannerError, OSError):
            continue
        if maze.size not in ((16, 16), (32, 32)):
            continue
        key = (maze.horizontal, maze.vertical, maze.start, maze.goals)
        if key in seen:
            continue
        seen.add(key)
        yield path, maze


PROFILES = ("pivot", "smooth", "diagonal", "kerikun-fast")


def time_plan(maze, model, profile, repeats, clock=time.perf_counter):
    try:
        plan_fastest(maze, model, profile)
    except NoRouteError:
        return None
    runs = []
    for _ in range(repeats):
        start = clock()
        plan_fastest(maze, model, profile)
        runs.append(clock() - start)
    return statistics.median(runs)


def measure(timing: str, repeats: int, clock_name: str, limit: int | None = None) -> dict:
    """Median and max over the corpus mazes of each profile and size (ms); the first
    ``limit`` mazes of each size only, when given."""
    model = load_timing(timing)
    clock = time.process_time if clock_name == "cpu" else time.perf_counter
    mazes = list(corpus_mazes())
    if limit is not None:
        mazes = [m for size in ((16, 16), (32, 32)) for m in [m for m in mazes if m[1].size == size][:limit]]
    results = {}
    for profile in PROFILES:
        for size in ((16, 16), (32, 32)):
            times = [t for _, m in mazes if m.size == size
                     for t in [time_plan(m, model, profile, repeats, clock)] if t is not None]
            key = f"{profile} {size[0]}x{size[1]}"
            results[key] = {"mazes": len(times),
                            "median_ms": round(1000 * statistics.median(times), 3) if times else None,
                            "max_ms": round(1000 * max(times), 3) if times else None}
    return results


def measure_baseline(baseline: str, timing: str, repeats: int, clock_name: str,
                     limit: int | None = None) -> dict:
    """:func:`measure` for the baseline planner, in a subprocess (see the module doc)."""
    command = [sys.executable, str(Path(__file__).resolve()), "--measure-only", "--timing", timing,
               "--repeats", str(repeats), "--clock", clock_name]
    if limit is not None:
        command += ["--limit", str(limit)]
    env = dict(os.environ)
    if baseline == "scipy":
        env["MICROMOUSE_PLANNER"] = "scipy"
        out = subprocess.run(command, env=env, capture_output=True, text=True, check=True).stdout
        return json.loads(out)
    with tempfile.TemporaryDirectory(prefix="bench-plan-baseline-") as folder:
        tree = Path(folder) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(tree),
                        baseline], check=True)
        try:
            env["MICROMOUSE_PLANNER"] = "scipy"  # (a revision from before the kernel ignores it)
            out = subprocess.run(command + ["--planner-root", str(tree)], env=env,
                                 capture_output=True, text=True, check=True).stdout
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                           check=False)
    return json.loads(out)


def parity_rows():
    model = load_timing("kerikun-halfsize")
    unrounded = replace_params(model, quantum_s=0.0)
    rows = []
    for path in sorted(KERIKUN.glob("*.maze")):
        maze = load_maze(path)
        row = {"maze": path.stem, "size": f"{maze.width}x{maze.height}",
               "reference_ms": REFERENCE_MS.get(path.stem)}
        for label, m, profile in (("library_moves_ms", model, "kerikun-fast"),
                                  ("diagonal_ms", model, "diagonal"),
                                  ("diagonal_unrounded_ms", unrounded, "diagonal")):
            try:
                row[label] = round(plan_fastest(maze, m, profile).time_s * 1000, 3)
            except NoRouteError:
                row[label] = None
        ref = row["reference_ms"]
        row["diagonal_minus_reference_ms"] = (None if ref is None or row["diagonal_ms"] is None
                                              else round(row["diagonal_ms"] - ref, 3))
        rows.append(row)
    return rows


def compare_corpus(path: Path) -> list[dict]:
    from planner.route.compare import compare_maze, summarise

    files = find_maze_files(CORPUS)
    mazes = []
    for file in files:
        try:
            mazes.append((file, load_maze(file)))
        except (PlannerError, OSError):
            continue
    rows = []
    for preset in ("stuart", "kerikun-halfsize", "classic"):
        model = load_timing(preset)
        for profile in ("pivot", "smooth", "diagonal"):
            s = summarise(compare_maze(m, model, profile, str(f)) for f, m in mazes)
            rows.append({"timing": preset, "profile": profile, "files": s.maze_count,
                         "compared": s.compared,
                         "median_saved_s": round(s.median_saved_s, 4),
                         "median_saved_pct": round(100 * s.median_saved_fraction, 2),
                         "mean_saved_s": round(s.mean_saved_s, 4),
                         "mean_saved_pct": round(100 * s.mean_saved_fraction, 2),
                         "max_saved_s": round(s.max_saved_s, 4),
                         "max_saved_pct": round(100 * s.max_saved_fraction, 2)})
    with open(path, "w", encoding="utf-8") as out:
        out.write("\t".join(rows[0]) + "\n")
        for row in rows:
            out.write("\t".join(str(v) for v in row.values()) + "\n")
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timing", default="kerikun-halfsize")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--compare", action="store_true",
                        help="also summarise micromouse compare over the corpus per preset and profile")
    parser.add_argument("--tsv", default=str(ROOT / "bench" / "results" / "kerikun_parity.tsv"))
    parser.add_argument("--baseline", metavar="REV",
                        help="also time this planner: 'scipy' or a git revision (see above)")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    parser.add_argument("--limit", type=int, help="time only the first N corpus mazes of each size")
    parser.add_argument("--measure-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--planner-root", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if not CORPUS.is_dir():
        print(f"corpus not found at {CORPUS}", file=sys.stderr)
        return 2
    if args.measure_only:
        print(json.dumps(measure(args.timing, args.repeats, args.clock, args.limit)))
        return 0
    model = load_timing(args.timing)
    old = (measure_baseline(args.baseline, args.timing, args.repeats, args.clock, args.limit)
           if args.baseline else None)
    results = measure(args.timing, args.repeats, args.clock, args.limit)
    rows = parity_rows() if KERIKUN.is_dir() else []
    if rows:
        columns = list(rows[0])
        with open(args.tsv, "w", encoding="utf-8") as out:
            out.write("\t".join(columns) + "\n")
            for row in rows:
                out.write("\t".join("" if row[c] is None else str(row[c]) for c in columns) + "\n")
    parity = [r for r in rows if r["reference_ms"] is not None]
    compared = compare_corpus(ROOT / "bench" / "results" / "compare_corpus.tsv") if args.compare else []
    if args.json:
        print(json.dumps({"timing": model.name, "clock": args.clock, "plan_time": results,
                          "baseline": args.baseline, "baseline_plan_time": old,
                          "parity": parity, "compare": compared}, indent=2))
        return 0
    print(f"planning time, timing {model.name} (plan_fastest end to end, median of {args.repeats} "
          f"runs per maze, {args.clock} clock)" + (f"; old = {args.baseline}" if old else ""))
    for key, r in results.items():
        line = f"  {key:22s} {r['mazes']:4d} mazes  median {r['median_ms']} ms  max {r['max_ms']} ms"
        if old and key in old:
            o = old[key]
            line += f"   (old median {o['median_ms']} ms  max {o['max_ms']} ms)"
        print(line)
    if parity:
        print(f"kerikun parity ({args.tsv}):")
        print(f"  {'maze':20s} {'reference':>9s} {'lib moves':>9s} {'diagonal':>9s} {'unrounded':>10s}")
        for r in parity:
            print(f"  {r['maze']:20s} {r['reference_ms']:9d} {r['library_moves_ms']:9.0f} "
                  f"{r['diagonal_ms']:9.0f} {r['diagonal_unrounded_ms']:10.2f}")
    for r in compared:
        print(f"  compare {r['timing']:17s} {r['profile']:9s} {r['compared']}/{r['files']}: saved median "
              f"{r['median_saved_s']} s ({r['median_saved_pct']}%), mean {r['mean_saved_s']} s "
              f"({r['mean_saved_pct']}%), max {r['max_saved_s']} s ({r['max_saved_pct']}%)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
