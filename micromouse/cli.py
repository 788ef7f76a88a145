"""``micromouse``: the command-line entry point.

Each command is a module of ``micromouse.commands`` (see its docstring); heavy imports happen
inside the command that needs them. Every error the project raises for bad input reaches the
user as one line on stderr (or, under ``--json``, one JSON object on stdout) and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, NoReturn, Sequence

from export.errors import ExportError
from firmware_bridge.errors import BridgeError
from micromouse import commands
from micromouse.exit_codes import EXIT_INTERRUPTED, EXIT_OK, EXIT_USER_ERROR
from micromouse.output import OutputPathError
from planner.errors import PlannerError
from protocol.errors import ProtocolError

# The root error of every layer: what a user can cause with bad input or a bad device.
USER_ERRORS: tuple[type[Exception], ...] = (PlannerError, ProtocolError, ExportError, BridgeError,
                                            OutputPathError)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("micromouse")
    except PackageNotFoundError:
        return "unknown"


class _Parser(argparse.ArgumentParser):
    """argparse, whose usage errors (a bad option value) are also the JSON error object on
    stdout when ``--json`` was asked for: docs/json.md promises one for every failure.
    Subparsers are made of the same class."""

    json_errors = False

    def error(self, message: str) -> NoReturn:
        if _Parser.json_errors:
            from micromouse.output import print_json

            print_json({"error": message, "file": None})
        super().error(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="micromouse",
        description="From a known maze to a fast run: check mazes, plan routes, time them, "
                    "and run them on a mouse or its emulator.")
    parser.add_argument("--version", action="version", version=f"micromouse {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    commands.register_all(commands, sub)
    return parser


def error_json(error: BaseException) -> dict[str, Any]:
    """The JSON form of an error: the one-line message and, when known, the file it is about."""
    return {"error": str(error), "file": getattr(error, "path", None)}


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    _Parser.json_errors = "--json" in argv
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except USER_ERRORS as error:
        if getattr(args, "json", False):
            from micromouse.output import print_json

            print_json(error_json(error))
        print(f"micromouse: {error}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt as interrupt:   # firmware_bridge's Interrupted says what had run
        print(f"micromouse: {str(interrupt) or 'interrupted'}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK
