"""``micromouse compare MAZE...``: the BFS route and the fastest route side by side.

Per maze: moves, turns and predicted time of the shortest (BFS) route run as fast as the
profile allows, the same for the fastest route, and the time saved; then the median, mean
and max saving. Unreadable files are reported on stderr and skipped (exit status 2).
"""

from __future__ import annotations

import argparse
import math
import os
import sys

from micromouse.exit_codes import EXIT_OK, EXIT_USER_ERROR
from micromouse.options import add_json_argument, add_profile_argument, add_timing_argument


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("compare", help="shortest versus fastest route over many mazes",
                            description=__doc__)
    parser.add_argument("mazes", metavar="MAZE", nargs="+", help="maze files")
    add_timing_argument(parser, default="stuart")
    add_profile_argument(parser, default="pivot")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def run(args: argparse.Namespace) -> int:
    from micromouse.output import print_json, progress
    from planner.compare import compare_maze, summarise
    from planner.errors import PlannerError
    from planner.formats import load_maze
    from planner.timing import load_timing

    model = load_timing(args.timing)
    rows = []
    errors = []
    for path in progress(args.mazes, label="compare"):
        try:
            maze = load_maze(path)
        except (PlannerError, OSError) as error:
            errors.append({"maze": path, "error": str(error)})
            print(f"micromouse: {error}", file=sys.stderr)
            continue
        rows.append(compare_maze(maze, model, args.profile, path))
    summary = summarise(rows)
    if args.json:
        print_json({"timing": model.name, "profile": args.profile,
                    "mazes": [r.as_json() for r in rows], "summary": summary.as_json(),
                    "errors": errors})
    else:
        print(f"timing {model.name}, profile {args.profile}")
        print(f"{'maze':40s} {'bfs mv':>6s} {'turns':>5s} {'time s':>8s}  {'fast mv':>7s} {'turns':>5s} {'time s':>8s}  {'saved s':>8s} {'saved':>6s}")
        for r in rows:
            b, f = r.bfs, r.fastest
            fraction = r.saved_fraction
            print(f"{os.path.basename(r.name)[-40:]:40s} "
                  f"{_fmt(None if b is None else b.moves, 'd'):>6s} {_fmt(None if b is None else b.turns, 'd'):>5s} "
                  f"{_fmt(None if b is None else b.time_s, '.3f'):>8s}  "
                  f"{_fmt(None if f is None else f.moves, 'd'):>7s} {_fmt(None if f is None else f.turns, 'd'):>5s} "
                  f"{_fmt(None if f is None else f.time_s, '.3f'):>8s}  {_fmt(r.saved_s, '.3f'):>8s} "
                  f"{_fmt(None if fraction is None else 100 * fraction, '.1f'):>5s}%")
        s = summary
        print(f"{s.compared} of {s.mazes} mazes compared (the rest: no route with this profile)")
        print(f"saved: median {_fmt(s.median_saved_s, '.3f')} s ({_fmt(100 * s.median_saved_fraction, '.1f')}%), "
              f"mean {_fmt(s.mean_saved_s, '.3f')} s ({_fmt(100 * s.mean_saved_fraction, '.1f')}%), "
              f"max {_fmt(s.max_saved_s, '.3f')} s ({_fmt(100 * s.max_saved_fraction, '.1f')}%)")
    return EXIT_USER_ERROR if errors else EXIT_OK
