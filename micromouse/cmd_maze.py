"""``micromouse maze check|generate|show``: one module per subcommand, registered here."""

from __future__ import annotations

import argparse
import importlib

MAZE_SUBCOMMANDS = ("maze_check", "maze_generate", "maze_show")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("maze", help="check, generate and draw maze files")
    maze_sub = parser.add_subparsers(dest="maze_command", metavar="SUBCOMMAND", required=True)
    for name in MAZE_SUBCOMMANDS:
        importlib.import_module(f"micromouse.{name}").register(maze_sub)
