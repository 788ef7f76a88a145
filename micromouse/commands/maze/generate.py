"""``micromouse maze generate``: a perfect, braid, partial-braid or labyrinth maze from a seed.

The same kind, size, seed and options always give the same maze. Without ``-o`` the maze is
printed to stdout (text grid unless ``--format`` says otherwise); with ``-o`` the format
comes from the suffix (``.txt``/``.maze``/``.map`` text, ``.maz`` binary, ``.num``) unless
``--format`` names it.
"""

from __future__ import annotations

import argparse

import re
import sys

from micromouse.options import add_number_argument, integer, number, plain

KINDS = ("perfect", "braid", "partial-braid", "labyrinth")   # planner.maze.generate.MAZE_KINDS
FORMATS = ("text", "maz", "num")


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` (e.g. ``16x16``), each side 1..64."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise argparse.ArgumentTypeError(f"size {text!r} is not WxH, e.g. 16x16")
    width, height = int(match.group(1)), int(match.group(2))
    if not (1 <= width <= 64 and 1 <= height <= 64):
        raise argparse.ArgumentTypeError(f"size {width}x{height}: each side must be 1..64")
    return width, height


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("generate", help="generate a maze from a seed", description=plain(__doc__))
    parser.add_argument("--kind", choices=KINDS, default="perfect",
                        help="perfect: a spanning tree; braid: no dead ends; partial-braid: "
                             "a fraction of dead ends removed; labyrinth: one path, no branches "
                             "(default: perfect)")
    parser.add_argument("--size", type=parse_size, default=(16, 16), metavar="WxH",
                        help="maze size, each side 1..64 (default: 16x16)")
    add_number_argument(parser, "--seed", kind=integer(0), default=0, metavar="SEED",
                        help="random seed")
    parser.add_argument("--contest", action="store_true",
                        help="classic rules: start walled on three sides, centre 2x2 goal with "
                             "one entrance, every post but the centre's touched by a wall")
    add_number_argument(parser, "--braid-fraction", kind=number(0.0, 1.0), default=None,
                        metavar="F", help="partial-braid only: the fraction of dead ends "
                                          "removed, rounded half up (default: 0.5)")
    parser.add_argument("-o", "--output", metavar="FILE",
                        help="write the maze here (default: print it to stdout)")
    parser.add_argument("--format", choices=FORMATS,
                        help="file format (default: from the output suffix; text on stdout)")
    parser.add_argument("--json", action="store_true",
                        help="print a JSON summary (kind, size, seed, dead ends, output) instead "
                             "of the maze")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from micromouse.output import output_path
    from planner.maze.formats import dump_maze, save_maze
    from planner.maze.generate import dead_ends, generate

    if args.output is not None:
        from pathlib import Path

        from planner.maze.formats import SUFFIX_FORMATS, MazeWriteError

        suffix = Path(args.output).suffix.lower()
        if args.format is None and suffix not in SUFFIX_FORMATS:
            raise MazeWriteError(f"{args.output}: cannot tell the format from the suffix "
                                 f"{suffix or '(none)'}: end the name in "
                                 f"{', '.join(SUFFIX_FORMATS)} or give --format", path=args.output)
        output_path(args.output)  # a folder that cannot be made is refused before any work
    if args.braid_fraction is not None and args.kind != "partial-braid":
        from planner.errors import PlanOptionError

        raise PlanOptionError(f"--braid-fraction applies to --kind partial-braid only, not {args.kind}")
    if args.braid_fraction is None:
        args.braid_fraction = 0.5
    width, height = args.size
    maze = generate(args.kind, width, height, seed=args.seed, contest=args.contest,
                    braid_fraction=args.braid_fraction)
    if args.output is not None:
        save_maze(maze, args.output, args.format)
        if not args.json:
            print(f"wrote {args.output}")
    elif not args.json:
        data = dump_maze(maze, args.format or "text")
        if (args.format or "text") == "text":
            sys.stdout.write(data.decode("utf-8"))
        else:
            sys.stdout.flush()
            sys.stdout.buffer.write(data)
        return 0
    if args.json:
        from micromouse.output import print_json

        summary = {"kind": args.kind, "size": [width, height], "seed": args.seed,
                   "contest": args.contest,
                   "dead_ends": dead_ends(maze, contest=args.contest),
                   "output": args.output}
        if args.kind == "partial-braid":
            summary["braid_fraction"] = args.braid_fraction
        print_json(summary)
    return 0
