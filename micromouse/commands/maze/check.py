"""``micromouse maze check FILE...``: size, format, start, goals and every problem of each file.

Exit status: 0 when every file is clean, 1 when any has problems, 2 when any cannot be read
(each such file gets one line on stderr; the others are still checked and reported, except
under --json, where an unreadable file is bad input like in every command: the one error
object {"error", "file"} naming the first such file).
--allow CODE relaxes a rule: problems with that code are still reported, marked allowed,
but do not make the exit status 1 (e.g. --allow post-without-wall for an older corpus).
--rules picks the contest rules: classic checks that every post touches a wall, half-size
(whose mazes have open rooms) does not; by default a maze larger than 16x16 is half-size.
"""

from __future__ import annotations

import argparse

from micromouse.options import plain
import sys
from typing import TYPE_CHECKING

from micromouse.exit_codes import EXIT_OK, EXIT_PROBLEMS, EXIT_USER_ERROR
from planner.words import cell_text, cells_text, plural
from planner.maze.problems import CODES

if TYPE_CHECKING:
    from planner.maze.check import CheckReport


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("check", help="check maze files against the contest rules",
                            description=plain(__doc__))
    parser.add_argument("files", metavar="FILE", nargs="+",
                        help="maze file: ASCII grid, binary .maz or mms .num (sniffed)")
    parser.add_argument("--allow", metavar="CODE", action="append", default=[],
                        choices=CODES, help="report problems with this code but do not fail "
                                            f"on them (repeatable; codes: {', '.join(CODES)})")
    parser.add_argument("--rules", choices=("classic", "half-size"), default=None,
                        help="contest rules: classic (every post touches a wall) or half-size "
                             "(no post rule) (default: half-size above 16x16, else classic)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object: the files and a summary")
    parser.set_defaults(func=run)


def failing(report: CheckReport, allowed: frozenset[str]) -> bool:
    """Whether ``report`` has a problem that is not allowed."""
    return any(problem.code not in allowed for problem in report.problems)


def describe(report: CheckReport, allowed: frozenset[str] = frozenset()) -> list[str]:
    """The human lines for one readable file."""
    assert report.parsed is not None
    maze = report.parsed.maze
    rules = "" if report.rules in (None, "classic") else f" ({report.rules} rules)"
    lines = [f"{report.path}: {maze.width}x{maze.height} {report.parsed.format}{rules}, "
             f"start {cell_text(maze.start)} facing {maze.start_heading.name.lower()}, "
             f"goal{'s' if len(maze.goals) > 1 else ''} {cells_text(maze.goals)}"]
    if report.ok:
        lines.append("  ok")
    for note in report.parsed.notes:
        lines.append(f"  note: {note}")
    for problem in report.problems:
        mark = " (allowed)" if problem.code in allowed else ""
        lines.append(f"  {problem.code}{mark}: {problem.message}")
    return lines


def run(args: argparse.Namespace) -> int:
    from micromouse.output import print_json, progress
    from planner.maze.check import CheckReport, check_file
    from planner.errors import PlannerError

    reports: list[CheckReport] = []
    first_error: PlannerError | None = None
    for path in progress(args.files, label="check"):
        try:
            reports.append(check_file(path, rules=args.rules))
        except PlannerError as error:
            print(f"micromouse: {error}", file=sys.stderr)
            reports.append(CheckReport(path, error=str(error)))
            first_error = first_error or error
    if args.json and first_error is not None:
        from micromouse.cli import error_json

        print_json(error_json(first_error))
        return EXIT_USER_ERROR
    allowed = frozenset(args.allow)
    unreadable = sum(report.error is not None for report in reports)
    with_problems = sum(report.error is None and failing(report, allowed) for report in reports)
    summary = {"checked": len(reports), "clean": len(reports) - unreadable - with_problems,
               "with_problems": with_problems, "unreadable": unreadable,
               "allowed": sorted(allowed)}
    if args.json:
        print_json({"files": [report.to_json(allowed) for report in reports], "summary": summary})
    else:
        for report in reports:
            if report.parsed is not None:
                print("\n".join(describe(report, allowed)))
        print(f"{plural(len(reports), 'file')}: {summary['clean']} clean, {with_problems} with "
              f"problems, {unreadable} unreadable")
    if unreadable:
        return EXIT_USER_ERROR
    return EXIT_PROBLEMS if with_problems else EXIT_OK
