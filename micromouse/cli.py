"""``micromouse``: the command-line entry point.

Each subcommand lives in its own ``micromouse/cmd_*.py`` module exposing ``register(sub)``;
heavy imports happen inside the command that needs them. Every error the project raises
for bad input reaches the user as one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

COMMAND_MODULES = ("demo", "maze", "plan", "compare")

EXIT_OK = 0
EXIT_PROBLEMS = 1      # the command ran and found problems (e.g. `maze check`)
EXIT_USER_ERROR = 2    # bad input: file, arguments, device


def _user_error_types() -> tuple[type[BaseException], ...]:
    """The root error class of every layer that is installed."""
    roots: list[type[BaseException]] = []
    for module, name in (("planner.errors", "PlannerError"), ("protocol.errors", "ProtocolError"),
                         ("export.errors", "ExportError"), ("firmware_bridge.errors", "BridgeError")):
        try:
            roots.append(getattr(importlib.import_module(module), name))
        except (ImportError, AttributeError):
            pass
    return tuple(roots)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="micromouse",
        description="From a known maze to a fast run: check mazes, plan routes, time them.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(f"micromouse.cmd_{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except _user_error_types() as error:
        print(f"micromouse: {error}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("micromouse: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK
