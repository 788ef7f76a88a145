"""``micromouse plan MAZE``: the route from start to goal and its program.

--planner bfs gives the fewest moves, dijkstra the cheapest under a per-cell and
per-quarter-turn cost, fastest the exact minimum of predicted time under a timing model,
rl the greedy rollout of a trained policy (--policy, default the shipped general policy).
"""

from __future__ import annotations

import argparse
from typing import Any

from micromouse.options import (add_json_argument, add_number_argument, add_profile_argument,
                                add_timing_argument, number, plain)
from planner.plan import PLANNERS


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("plan", help="plan a route from start to goal",
                            description=plain(__doc__))
    parser.add_argument("maze", metavar="MAZE", help="maze file (text grid, .maz or .num)")
    parser.add_argument("--planner", choices=PLANNERS, default="bfs",
                        help="bfs (fewest moves), dijkstra (with --turn-cost), fastest "
                             "(least predicted time) or rl (a trained policy) (default: bfs)")
    add_timing_argument(parser, purpose="fills time_s (default: none for bfs and dijkstra, "
                                        "which are then untimed; stuart for fastest, as in "
                                        "every command on a known maze; rl: the policy's own "
                                        "model, classic for general: docs/timing.md)")
    add_profile_argument(parser, purpose="with bfs or dijkstra and --timing, their route is "
                                         "run as fast as it allows (default: pivot)")
    add_number_argument(parser, "--turn-cost", kind=number(0, 1000), default=None, metavar="CELLS",
                        help="dijkstra only: cost of a quarter turn, in cell moves (default: 1)")
    parser.add_argument("--policy", metavar="NAME|FILE", default=None,
                        help="rl only: a shipped policy name or a checkpoint (default: general)")
    parser.add_argument("-o", "--output", metavar="FILE",
                        help="also write the program: a program file (for micromouse flash / "
                             "stream), or a C99 header with the opcodes as a const uint8_t "
                             "array when FILE ends in .h or --format c")
    parser.add_argument("--format", choices=("program", "c"), default=None,
                        help="what -o writes: program (a program file) or c (a C99 header) "
                             "(default: c for a .h file, else program)")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from micromouse.inputs import about_maze, load_maze
    from micromouse.output import print_json
    from planner.plan import plan

    from planner.errors import PlanOptionError

    if args.format and not args.output:
        raise PlanOptionError("--format says what -o writes: give -o FILE")
    as_c = args.output is not None and (args.format == "c" or (
        args.format is None and args.output.lower().endswith(".h")))
    maze = load_maze(args.maze)
    if maze.has_unknown_walls():  # the route is planned as if they were walls: say so
        import sys

        print(f"micromouse: note: {args.maze}: unknown walls are taken as walls for the route",
              file=sys.stderr)
    if args.output:
        from micromouse.output import output_path

        output_path(args.output)  # a folder that cannot be made is named before any work
    with about_maze(args.maze):
        outcome = plan(maze, args.planner, timing=args.timing, profile=args.profile,
                       turn_cost=args.turn_cost, policy=args.policy)
    if args.output:
        from export.program import write_plan_program
        from micromouse.output import write_failed

        try:
            if as_c:
                write_route_header(args.output, outcome, maze, args.maze)
            else:
                write_plan_program(args.output, outcome, maze, args.maze)
        except OSError as error:
            raise write_failed(args.output, error) from None
    if args.json:
        result = outcome.as_json(args.maze)
        if args.output:
            result["output"] = args.output
        print_json(result)
        return 0
    from planner.words import cell_text, cells_text, plural

    route = outcome.route
    time_text = ("" if outcome.time_s is None
                 else f", predicted {outcome.time_s:.3f} s ({outcome.timing}, {outcome.profile})")
    print(f"{args.maze}: {maze.width}x{maze.height}, start {cell_text(maze.start)} facing "
          f"{maze.start_heading.name.lower()}, goal{'s' if len(maze.goals) > 1 else ''} "
          f"{cells_text(maze.goals)}")
    print(f"{outcome.planner}: {plural(outcome.moves, 'move')}, {plural(outcome.turns, 'turn')}{time_text}")
    print("route:   " + " ".join(cell_text(c) for c in route.cells))
    print("program: " + " ".join(c.text for c in outcome.program))
    if args.output:
        print(f"wrote {args.output}")
    return 0


def write_route_header(path: str, outcome: Any, maze: Any, maze_path: str) -> None:
    """``plan -o route.h``: the program file's program, as a C99 header (export.route_c)."""
    from export.program import program_file_from_plan
    from export.route_c import route_header
    from planner.files import write_atomically

    file = program_file_from_plan(outcome, maze, maze_path)
    about = {key: value for key, value in file.header().items()
             if key in ("maze", "maze_digest", "planner", "timing", "profile", "predicted_s")}
    write_atomically(path, route_header(file.program, about=about).encode("ascii"))
