"""``micromouse maze convert IN -o OUT``: a maze file in another format (text, .maz, .num).

The input's format is sniffed from its content; the output's comes from OUT's suffix
(``.txt``/``.maze``/``.map`` text, ``.maz`` binary, ``.num``) unless --format names it.
The ``.maz`` and ``.num`` formats store walls only: a start other than (0,0) or a goal other
than the centre is lost there (a note on stderr says which), and they cannot hold unknown
walls (--unknown-as-walls takes them as walls); ``.maz`` holds 16x16 and 32x32 mazes only.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from micromouse.options import add_json_argument, plain

if TYPE_CHECKING:
    from planner.maze import Maze

FORMATS = ("text", "maz", "num")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("convert", help="convert a maze file between text, .maz and .num",
                            description=plain(__doc__))
    parser.add_argument("maze", metavar="IN", help="maze file: text grid, binary .maz or .num (sniffed)")
    parser.add_argument("-o", "--output", metavar="OUT", required=True,
                        help="the file to write; its suffix gives the format unless --format does")
    parser.add_argument("--format", choices=FORMATS,
                        help="output format (default: from OUT's suffix)")
    parser.add_argument("--unknown-as-walls", action="store_true",
                        help="take unknown walls as walls (.maz and .num cannot hold them)")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def lost_marks(maze: Maze, fmt: str) -> list[str]:
    """What ``fmt`` cannot store of ``maze`` and a reader will assume instead, one line each."""
    from planner.words import cell_text, cells_text
    from planner.maze import classic_goals

    if fmt == "text":
        return []
    lost = []
    if maze.start != (0, 0):
        lost.append(f"the {fmt} format stores no start: start {cell_text(maze.start)} is read back "
                    "as (0,0)")
    centre = classic_goals(maze.width, maze.height)
    if maze.goals != centre:
        lost.append(f"the {fmt} format stores no goal: goal {cells_text(maze.goals)} is read back "
                    f"as the centre {cells_text(centre)}")
    return lost


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from micromouse.inputs import read_maze
    from micromouse.output import output_path, print_json
    from planner.maze.formats import SUFFIX_FORMATS, MazeWriteError, save_maze

    out = args.output
    fmt = args.format or SUFFIX_FORMATS.get(Path(out).suffix.lower())
    if fmt is None:
        raise MazeWriteError(f"{out}: cannot tell the format from the suffix "
                             f"{Path(out).suffix or '(none)'}: end the name in "
                             f"{', '.join(SUFFIX_FORMATS)} or give --format", path=out)
    output_path(out)
    maze = read_maze(args.maze).maze
    if maze.has_unknown_walls() and fmt != "text":
        if not args.unknown_as_walls:
            raise MazeWriteError(f"{out}: the {fmt} format cannot hold unknown walls, and "
                                 f"{args.maze} has some: --unknown-as-walls takes them as walls",
                                 path=out)
        maze = maze.known()
    notes = lost_marks(maze, fmt)
    save_maze(maze, out, fmt)  # its errors name OUT
    for note in notes:
        print(f"micromouse: note: {out}: {note}", file=sys.stderr)
    if args.json:
        print_json({"maze": args.maze, "output": out, "format": fmt,
                    "size": [maze.width, maze.height], "notes": notes})
    else:
        print(f"wrote {out}")
    return 0
