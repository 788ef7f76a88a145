"""``micromouse maze check FILE...``: size, format, start, goals and every problem of each file.

Exit status: 0 when every file is clean, 1 when any has problems, 2 when any cannot be read
(each such file gets one line on stderr; the others are still checked and reported).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from micromouse.exit_codes import EXIT_OK, EXIT_PROBLEMS, EXIT_USER_ERROR

if TYPE_CHECKING:
    from planner.check import CheckReport


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("check", help="check maze files against the contest rules",
                            description=__doc__)
    parser.add_argument("files", metavar="FILE", nargs="+",
                        help="maze file: ASCII grid, binary .maz or mms .num (sniffed)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON list, one object per file")
    parser.set_defaults(func=run)


def _cell(cell: tuple[int, int]) -> str:
    return f"({cell[0]}, {cell[1]})"


def describe(report: CheckReport) -> list[str]:
    """The human lines for one readable file."""
    assert report.parsed is not None
    maze = report.parsed.maze
    goals = sorted(maze.goals)
    lines = [f"{report.path}: {maze.width}x{maze.height} {report.parsed.format}, "
             f"start {_cell(maze.start)} facing {maze.start_heading.name.lower()}, "
             f"goal{'s' if len(goals) > 1 else ''} {' '.join(_cell(g) for g in goals)}"]
    if report.ok:
        lines.append("  ok")
    for problem in report.problems:
        lines.append(f"  {problem.code}: {problem.message}")
    return lines


def run(args: argparse.Namespace) -> int:
    from micromouse.output import print_json, progress
    from planner.check import CheckReport, check_file
    from planner.errors import PlannerError

    reports: list[CheckReport] = []
    for path in progress(args.files, label="check"):
        try:
            reports.append(check_file(path))
        except PlannerError as error:
            print(f"micromouse: {error}", file=sys.stderr)
            reports.append(CheckReport(path, error=str(error)))
    if args.json:
        print_json([report.to_json() for report in reports])
    else:
        for report in reports:
            if report.parsed is not None:
                print("\n".join(describe(report)))
    if any(report.error is not None for report in reports):
        return EXIT_USER_ERROR
    return EXIT_OK if all(report.ok for report in reports) else EXIT_PROBLEMS
