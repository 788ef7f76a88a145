"""``micromouse maze show MAZE``: draw a maze, with a planned route over it.

In the terminal one route is drawn; --compare draws the BFS and the fastest route together
and needs --png.
"""

from __future__ import annotations

import argparse

from micromouse.options import add_profile_argument, add_timing_argument, plain
from planner.plan import PLANNERS


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("show", help="draw a maze in the terminal or as a PNG",
                            description=plain(__doc__))
    parser.add_argument("maze", metavar="MAZE", help="maze file (text grid, .maz or .num)")
    parser.add_argument("--route", nargs="?", const="bfs", choices=PLANNERS,
                        help="draw the route of this planner (--route alone: bfs; without "
                             "--route or --compare the maze is drawn with no route)")
    parser.add_argument("--compare", action="store_true",
                        help="draw the BFS and the fastest route together (needs --png)")
    add_timing_argument(parser, purpose="times the route (fastest, rl and --compare: their "
                                        "default model when not given; bfs and dijkstra are "
                                        "untimed without it)")
    add_profile_argument(parser, purpose="the command set routes are run with (default: pivot)")
    parser.add_argument("--png", metavar="FILE.png", help="write a picture to FILE.png instead "
                                                         "of drawing in the terminal")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from micromouse.inputs import about_maze, load_maze
    from micromouse.output import output_path
    from micromouse.render import render_text, write_png
    from micromouse.render_route import outcome_line
    from planner.errors import PlanOptionError
    from planner.plan import plan

    if args.compare and args.route:
        raise PlanOptionError("--compare draws the bfs and fastest routes; it takes no --route")
    if args.compare and not args.png:
        raise PlanOptionError("--compare draws two routes: give --png FILE.png (the terminal "
                              "view draws one)")
    if args.png:
        output_path(args.png, suffixes=(".png",))
    maze = load_maze(args.maze)
    planners = ["bfs", "fastest"] if args.compare else [args.route] if args.route else []
    if not planners and (args.timing or args.profile):
        raise PlanOptionError("--timing and --profile time a route: give --route or --compare")
    timing = args.timing or ("stuart" if args.compare else None)
    with about_maze(args.maze):
        outcomes = [plan(maze, name, timing=timing, profile=args.profile) for name in planners]
    if args.png:
        write_png(maze, args.png, [outcome_line(o) for o in outcomes], title=args.maze)
        print(f"wrote {args.png}")
        return 0
    print(render_text(maze, outcomes[0].route if outcomes else None))
    from planner.words import plural

    for outcome in outcomes:  # plan's line: the time says which model and profile it is under
        time_text = ("" if outcome.time_s is None else
                     f", predicted {outcome.time_s:.3f} s ({outcome.timing}, {outcome.profile})")
        print(f"{outcome.planner}: {plural(outcome.moves, 'move')}, "
              f"{plural(outcome.turns, 'turn')}{time_text}")
    return 0
