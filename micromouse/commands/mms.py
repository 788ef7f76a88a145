"""``micromouse mms``: a mouse algorithm for the mackorone/mms simulator.

Set it as the algorithm's run command in mms (e.g. ``micromouse mms --strategy fastest``).
It talks mms's line protocol on stdin/stdout: searches with the strategy, drawing the walls
it knows and its cell distances as it goes, keeps exploring until the fast run is provably
optimal, returns to the start and makes the fast run with mms's moves (45 degree turns and
half steps give the diagonals). Progress goes to stderr, which mms shows in its log.

The goal is mms's, not a maze file's: the client never sees the file mms loaded, only its
size, so it heads for the centre cells (the 2x2 centre; the middle row, column or cell of an
odd size), where mms scores runs. A 32x32 half-size file whose G cells lie elsewhere
is searched and run to the centre all the same; to search for another goal area use
micromouse explore FILE, which reads the G cells.

mms scores runs from the start cell to the centre: it records the search's first arrival
at the centre as one and the fast run as another, and its best-run statistics keep the
better of them. Exits 0 once the fast run reached the goal (mms marks the
run complete only then), 1 when the search fails (no route to the centre, or --max-steps
steps without finishing), 2 on bad options or a simulator that stops answering.
"""

from __future__ import annotations

import argparse
import sys

from micromouse.commands.explore import add_search_arguments, search_setup
from micromouse.options import plain


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("mms", help="run as a mackorone/mms mouse algorithm (stdin/stdout)",
                            description=plain(__doc__))
    add_search_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from planner.explore.mms import MmsClient

    strategy, config = search_setup(args)

    def send(line: str) -> None:
        sys.stdout.write(line + "\n")
        sys.stdout.flush()

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    client = MmsClient(send, sys.stdin.readline, strategy, config, log=log)
    return client.run()
