"""``micromouse maze show MAZE``: draw a maze, with a planned route over it."""

from __future__ import annotations

import argparse

from micromouse.options import add_profile_argument, add_timing_argument


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("show", help="draw a maze in the terminal or as a PNG")
    parser.add_argument("maze", metavar="MAZE")
    parser.add_argument("--route", nargs="?", const="bfs", choices=("bfs", "dijkstra", "fastest"),
                        help="draw the route of this planner (default bfs)")
    parser.add_argument("--compare", action="store_true",
                        help="draw the BFS and the fastest route together (PNG)")
    add_timing_argument(parser, purpose="for fastest and --compare (default: stuart)")
    add_profile_argument(parser, purpose="the command set routes are run with (default: pivot)")
    parser.add_argument("--png", metavar="FILE", help="write a picture instead of text")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from planner.plan import plan
    from micromouse.render import render_text, write_png
    from planner.formats import load_maze

    maze = load_maze(args.maze)
    outcomes = []
    planners = ["bfs", "fastest"] if args.compare else [args.route] if args.route else []
    timing = args.timing or ("stuart" if args.compare else None)
    for name in planners:
        outcomes.append(plan(maze, name, timing=timing, profile=args.profile))
    if args.png:
        write_png(maze, args.png, [(o.summary, o.route) for o in outcomes], title=args.maze)
        print(f"wrote {args.png}")
        return 0
    print(render_text(maze, outcomes[0].route if outcomes else None))
    for outcome in outcomes:
        print(outcome.summary)
    return 0
