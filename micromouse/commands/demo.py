"""``micromouse demo``: the main job on the bundled default maze.

Checks the maze, plans the shortest (BFS) and the fastest route under a timing model,
prints both side by side and writes a picture of them. No hardware involved.
"""

from __future__ import annotations

import argparse

import os
from pathlib import Path

from micromouse.options import add_json_argument, add_profile_argument, add_timing_argument, plain

BUNDLED_MAZE = Path(__file__).resolve().parents[2] / "mazes" / "headline.txt"


def shown_path(given: str | None, default: Path) -> str:
    """A file as the user gave it; the bundled ``default`` (``given`` None) relative to the
    current folder when it is inside it (``mazes/headline.txt``), else in full."""
    if given is not None:
        return given
    try:
        relative = os.path.relpath(default)
    except ValueError:  # another drive
        return str(default)
    return str(default) if relative.startswith("..") else relative


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("demo", help="check and plan the bundled maze, draw the routes",
                            description=plain(__doc__))
    parser.add_argument("--maze", default=None, metavar="FILE",
                        help="maze file (default: the bundled headline maze)")
    add_timing_argument(parser, default="stuart")
    add_profile_argument(parser, default="pivot", purpose="both routes are run with it")
    parser.add_argument("--png", default="out/demo.png", metavar="FILE",
                        help="where to write the picture (default out/demo.png)")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from micromouse.output import print_json
    from micromouse.render import write_png
    from micromouse.render_route import outcome_line
    from planner.words import plural
    from planner.maze.check import check_maze
    from micromouse.inputs import about_maze, read_maze
    from micromouse.output import output_path
    from planner.plan import plan

    shown = shown_path(args.maze, BUNDLED_MAZE)
    output_path(args.png, suffixes=(".png",))
    parsed = read_maze(shown)
    problems = check_maze(parsed)
    maze = parsed.maze
    with about_maze(shown):
        shortest = plan(maze, "bfs", timing=args.timing, profile=args.profile)
        fastest = plan(maze, "fastest", timing=args.timing, profile=args.profile)
    ratio = fastest.time_s / shortest.time_s if fastest.time_s and shortest.time_s else None
    routes = [outcome_line(o) for o in (shortest, fastest)]
    write_png(maze, args.png, routes, title=f"{Path(shown).name}: timing {args.timing}")
    if args.json:
        print_json({"maze": shown, "problems": [p.to_json() for p in problems],
                    "bfs": shortest.as_json(shown), "fastest": fastest.as_json(shown),
                    "time_ratio": ratio, "png": args.png})
        return 0
    verdict = "ok" if not problems else "; ".join(p.message for p in problems)
    print(f"{shown}: {maze.width}x{maze.height} {parsed.format} maze, check: {verdict}")
    for outcome in (shortest, fastest):
        print(f"  {outcome.planner:8s} {plural(outcome.moves, 'move'):>9s} "
              f"{plural(outcome.turns, 'turn'):>9s} "
              f"{outcome.time_s:8.3f} s   {' '.join(c.text for c in outcome.program)}")
    if ratio is not None:
        print(f"  fastest / shortest time: {ratio:.3f} ({args.timing}, {args.profile})")
    print(f"wrote {args.png}")
    return 0
