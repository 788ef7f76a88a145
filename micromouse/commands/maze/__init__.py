"""``micromouse maze check|convert|generate|show``: each module here is one subcommand."""

from __future__ import annotations

import argparse
import sys

from micromouse.commands import register_all


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("maze", help="check, convert, generate and draw maze files",
                            description="Check, convert, generate and draw maze files.")
    maze_sub = parser.add_subparsers(dest="maze_command", metavar="SUBCOMMAND", required=True)
    register_all(sys.modules[__name__], maze_sub)
