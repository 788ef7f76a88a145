"""``micromouse compare MAZE...``: the BFS route and the fastest route side by side.

Per maze: moves, turns and predicted time of the shortest (BFS) route run as fast as the
profile allows, the same for the fastest route, and the time saved; then the median, mean
and max saving, each maximum with its maze. Exit status 1 when a maze has no route (each
named with the reason), 2 when a file cannot be read: every maze is read before any is
planned, so a bad file stops the run at once with one line per bad file on stderr (under
--json the one error object ``{"error", "file"}`` naming the first), like any bad input.
"""

from __future__ import annotations

import argparse

import os
import sys

from micromouse.exit_codes import EXIT_OK, EXIT_PROBLEMS, EXIT_USER_ERROR
from micromouse.options import add_json_argument, add_profile_argument, add_timing_argument, plain


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("compare", help="shortest versus fastest route over many mazes",
                            description=plain(__doc__))
    parser.add_argument("mazes", metavar="MAZE", nargs="+", help="maze files")
    add_timing_argument(parser, default="stuart")
    add_profile_argument(parser, default="pivot")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def _fmt(value: float | int | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}%"


def run(args: argparse.Namespace) -> int:
    from micromouse.inputs import load_maze
    from micromouse.output import print_json, progress
    from planner.route.compare import compare_maze, summarise
    from planner.errors import PlannerError
    from planner.words import plural
    from planner.timing import load_timing

    model = load_timing(args.timing)
    mazes = []
    errors: list[PlannerError] = []
    for path in args.mazes:
        try:
            mazes.append((path, load_maze(path)))
        except PlannerError as error:
            errors.append(error)
            print(f"micromouse: {error}", file=sys.stderr)
    if errors:
        if args.json:
            from micromouse.cli import error_json

            print_json(error_json(errors[0]))
        return EXIT_USER_ERROR
    rows = [compare_maze(maze, model, args.profile, path)
            for path, maze in progress(mazes, label="compare")]
    summary = summarise(rows)
    if args.json:
        print_json({"timing": args.timing, "profile": args.profile,
                    "mazes": [r.as_json() for r in rows], "summary": summary.as_json()})
    else:
        print(f"timing {model.name}, profile {args.profile}")
        print(f"{'maze':40s} {'bfs mv':>6s} {'turns':>5s} {'time s':>8s}  {'fast mv':>7s} {'turns':>5s} {'time s':>8s}  {'saved s':>8s} {'saved':>6s}")
        for r in rows:
            b, f = r.bfs, r.fastest
            print(f"{os.path.basename(r.name)[-40:]:40s} "
                  f"{_fmt(None if b is None else b.moves, 'd'):>6s} {_fmt(None if b is None else b.turns, 'd'):>5s} "
                  f"{_fmt(None if b is None else b.time_s, '.3f'):>8s}  "
                  f"{_fmt(None if f is None else f.moves, 'd'):>7s} {_fmt(None if f is None else f.turns, 'd'):>5s} "
                  f"{_fmt(None if f is None else f.time_s, '.3f'):>8s}  {_fmt(r.saved_s, '.3f'):>8s} "
                  f"{_pct(r.saved_fraction):>6s}")
        for r in rows:
            if r.reason is not None:
                print(f"{r.name}: {r.reason}")
        s = summary
        print(f"{s.compared} of {plural(s.maze_count, 'maze')} compared")
        if s.compared:
            print(f"saved: median {_fmt(s.median_saved_s, '.3f')} s ({_pct(s.median_saved_fraction)}), "
                  f"mean {_fmt(s.mean_saved_s, '.3f')} s ({_pct(s.mean_saved_fraction)})")
            print(f"  most seconds saved: {_fmt(s.max_saved_s, '.3f')} s on {s.max_saved_s_maze}")
            if s.max_saved_fraction_maze is not None:  # no share where every BFS time is 0
                print(f"  largest share saved: {_pct(s.max_saved_fraction)} on {s.max_saved_fraction_maze}")
    return EXIT_PROBLEMS if any(r.reason is not None for r in rows) else EXIT_OK
