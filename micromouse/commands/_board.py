"""What ``flash``, ``stream``, ``run`` and ``monitor`` share: the PROGRAM argument (a program
file, or a maze planned on the fly), the port, the telemetry log, the progress bar and the
``--json`` summary. Not a command (the leading underscore keeps it off the command list)."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from micromouse.options import (add_json_argument, add_number_argument, add_port_arguments,
                                add_profile_argument, add_timing_argument, number)


def add_program_arguments(parser: argparse.ArgumentParser, *, required: bool = True) -> None:
    """PROGRAM (a program file, or a maze file to plan on the fly) and the planner options."""
    parser.add_argument("program", metavar="PROGRAM", nargs=None if required else "?",
                        help="a program file (micromouse plan MAZE -o FILE), or a maze file: "
                             "planned on the fly with --planner/--timing/--profile")
    parser.add_argument("--planner", choices=("bfs", "dijkstra", "fastest"), default="fastest",
                        help="planning a maze on the fly: the planner (default: fastest)")
    add_timing_argument(parser, default="stuart",
                        purpose="plans a maze on the fly and predicts each command's time")
    add_profile_argument(parser, default=None,
                         purpose="planning a maze on the fly (default: the program file's, else pivot)")
    parser.add_argument("--maze", metavar="FILE",
                        help="the maze the mouse is in: a program file made for another maze is "
                             "refused (default: the maze an emu:// port names)")


def add_board_arguments(parser: argparse.ArgumentParser) -> None:
    """--port/--baud, the telemetry log and --json."""
    add_port_arguments(parser)
    parser.add_argument("--robot", metavar="NAME",
                        help="telemetry goes to timing_data/NAME/ (default: emulator for emu://, else mouse)")
    parser.add_argument("--telemetry-dir", metavar="DIR", default="timing_data",
                        help="root folder of the telemetry logs (default: timing_data)")
    parser.add_argument("--run-id", metavar="ID", help="telemetry file name (default: UTC time + random)")
    parser.add_argument("--no-log", action="store_true", help="do not write a telemetry log")
    add_number_argument(parser, "--reconnect-timeout", kind=number(0, 3600), default=5.0, metavar="S",
                        help="how long to wait for a lost port to come back")
    add_json_argument(parser)


@dataclass
class Loaded:
    """The program to send and what is known about it."""

    program: Any                 # export.program.Program
    file: Any                    # export.program.ProgramFile
    maze: Any | None             # planner.maze.Maze
    maze_path: str | None
    timing: Any | None           # planner.timing.TimingModel


def _emu_maze(port: str) -> str | None:
    if not port.startswith("emu://"):
        return None
    from firmware_bridge.links.emu import parse_emu_url

    return str(parse_emu_url(port)["maze"])


def load_program(args: argparse.Namespace) -> Loaded:
    """The program of PROGRAM: read a program file (checked against the maze when one is known)
    or plan a maze file now."""
    from export.program import is_program_file, load_program_file, program_file_from_plan
    from micromouse.inputs import about_maze, load_maze
    from planner.errors import PlannerError
    from planner.timing import load_timing

    maze_path = args.maze or _emu_maze(getattr(args, "port", "") or "")
    maze = load_maze(maze_path) if maze_path else None
    if is_program_file(args.program):
        file = load_program_file(args.program)
        if maze is not None:
            file.check_maze(maze, maze_path)
        elif file.maze:
            try:
                maze, maze_path = load_maze(file.maze), file.maze
                file.check_maze(maze, maze_path)
            except (PlannerError, OSError):   # the named maze only fills the pose columns
                maze, maze_path = None, None
        timing_name = file.timing or args.timing
    else:
        from planner.plan import plan

        maze_path = args.program
        maze = load_maze(maze_path)
        with about_maze(maze_path):
            outcome = plan(maze, args.planner, timing=args.timing, profile=args.profile or "pivot")
        file = program_file_from_plan(outcome, maze, maze_path)
        timing_name = outcome.timing or args.timing
        mouse_maze = args.maze or _emu_maze(getattr(args, "port", "") or "")
        if mouse_maze:   # a route planned on one maze crashes in another: refuse it before it runs
            from export.errors import MazeMismatchError
            from export.program import maze_digest

            if maze_digest(load_maze(mouse_maze)) != maze_digest(maze):
                where = "--maze" if args.maze else "the emu:// port's maze"
                mismatch = MazeMismatchError(f"{maze_path}: planned on the fly, but the mouse is in {mouse_maze} "
                                             f"({where}), another maze: plan that maze, or name it as PROGRAM")
                mismatch.path = maze_path   # type: ignore[attr-defined]  # the --json error's file
                raise mismatch
    timing = load_timing(timing_name) if timing_name else None
    if file.predicted_s is None and timing is not None:
        from planner.timing.program import time_program

        try:
            from dataclasses import replace

            file = replace(file, predicted_s=time_program(file.program.commands, timing).time_s,
                           timing=timing_name)
        except PlannerError:   # a program this model cannot time: no prediction
            pass
    return Loaded(file.program, file, maze, maze_path, timing)


def open_board(args: argparse.Namespace) -> Any:
    from firmware_bridge.links import open_link

    return open_link(args.port, baud=args.baud)


def robot_name(args: argparse.Namespace) -> str:
    """``--robot``, else ``emulator`` for an emu:// port, else ``mouse``."""
    return str(args.robot or ("emulator" if args.port.startswith("emu://") else "mouse"))


def check_run_id(run_id: str | None, telemetry_dir: str, robot: str) -> None:
    """Refuse a ``--run-id`` that is not a plain file name: ``a/b`` or ``../x`` would put the
    log in another folder than ``TELEMETRY_DIR/ROBOT/`` (where calibrate and --resume look)."""
    if run_id is not None and (not run_id or run_id in (".", "..") or "/" in run_id or "\\" in run_id):
        from firmware_bridge.errors import BadLinkURL

        raise BadLinkURL(f"--run-id {run_id!r}: give a file name without folders (the log is "
                         f"{telemetry_dir}/{robot}/ID.csv)")


def make_recorder(args: argparse.Namespace, loaded: Loaded | None) -> Any:
    if args.no_log:
        return None
    from firmware_bridge.recorder import TelemetryRecorder

    robot = robot_name(args)
    check_run_id(args.run_id, args.telemetry_dir, robot)
    from micromouse.output import output_folder

    output_folder(Path(args.telemetry_dir) / robot)   # refuse a folder that cannot be made before the mouse moves
    return TelemetryRecorder(args.telemetry_dir, robot, run_id=args.run_id,
                             timing=loaded.timing if loaded else None,
                             timing_name=(loaded.file.timing or "") if loaded else "",
                             profile=(loaded.file.profile or "") if loaded else "",
                             maze=loaded.maze if loaded else None)


class ProgressBar:
    """``label [#####.....] done/total`` on stderr, only when stderr is a terminal."""

    def __init__(self, label: str, total: int) -> None:
        self.label = label
        self.total = total
        self.enabled = sys.stderr.isatty()
        self._last = 0.0

    def update(self, done: int, total: int | None = None) -> None:
        if not self.enabled:
            return
        total = total or self.total
        now = time.monotonic()
        if now - self._last < 0.05 and done < total:
            return
        self._last = now
        width = 30
        filled = width * min(done, total) // max(total, 1)
        sys.stderr.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


def summary(args: argparse.Namespace, session: Any, loaded: Loaded | None, **extra: Any) -> dict[str, Any]:
    """The --json object: one vocabulary across commands."""
    result: dict[str, Any] = {"port": args.port}
    if loaded is not None:
        result.update(maze=loaded.maze_path, program=loaded.program.text, commands=len(loaded.program),
                      bytes=loaded.program.size, timing=loaded.file.timing, profile=loaded.file.profile)
    stats = session.stats
    if loaded is not None and loaded.file.predicted_s is not None:
        stats.predicted_s = loaded.file.predicted_s
    result.update(stats.as_json())
    # telemetry is best effort (SPEC.md section 5): say how many executed commands measured_s lacks
    result["telemetry_missing"] = max(0, stats.commands_executed - session.reported(0) - session.reported(1))
    recorder = session.recorder
    result["run_id"] = recorder.run_id if recorder is not None else None
    result["telemetry"] = str(recorder.path) if recorder is not None and recorder.rows else None
    result.update(extra)
    return result


def measured_text(result: dict[str, Any]) -> str:
    """``measured 21.06 s``, and when telemetry of executed commands was lost on the way (it is
    best effort), of how many commands: a partial sum must not read as the whole run's time."""
    text = f"measured {result['measured_s']:.2f} s"
    missing = result.get("telemetry_missing") or 0
    if missing:
        executed = result["commands_executed"]
        text += f" over the {executed - missing} of {executed} commands whose telemetry arrived"
    return text


def report(args: argparse.Namespace, result: dict[str, Any], text: str) -> None:
    if args.json:
        from micromouse.output import print_json

        print_json(result)
    else:
        print(text)


def fail_line(args: argparse.Namespace, result: dict[str, Any], error: BaseException) -> None:
    """A problem found while running (a crash): one line, and the summary under --json."""
    if args.json:
        from micromouse.output import print_json

        print_json({**result, "error": str(error), "file": getattr(error, "path", None)})
    print(f"micromouse: {error}", file=sys.stderr)


def interrupted(args: argparse.Namespace, session: Any, loaded: Loaded | None, error: KeyboardInterrupt,
                *, hint: str = "", json_lines: bool = False, **extra: Any) -> int:
    """Ctrl-C: one line saying what had run and whether the mouse's stop was confirmed (from
    the session's :class:`~firmware_bridge.errors.Interrupted`), then ``hint`` (how to finish
    the rest); under --json the partial summary first, with ``interrupted: true`` (on one line
    with ``json_lines``, as monitor's JSON Lines end). Exit 130."""
    from firmware_bridge.errors import Interrupted
    from micromouse.exit_codes import EXIT_INTERRUPTED
    from protocol.host import HostState

    if isinstance(error, Interrupted):
        line, stop = error.line(), error.stop_confirmed
    elif session.host.state is not HostState.CONNECTED:
        line, stop = "interrupted before the board answered (nothing was sent to run)", None
    else:
        line, stop = "interrupted", None
    if hint:
        line += f"; {hint}"
    if args.json:
        import json

        from micromouse.output import print_json

        result = {**summary(args, session, loaded, **extra), "interrupted": True, "stop_confirmed": stop}
        if json_lines:
            print(json.dumps(result))
        else:
            print_json(result)
    print(f"micromouse: {line}", file=sys.stderr)
    return EXIT_INTERRUPTED


def resume_hint(args: argparse.Namespace, error: KeyboardInterrupt, resume_kept: bool) -> str:
    """How to finish an interrupted stream: the same command with ``--resume`` when the resume
    file is kept, else ``--from N`` (a new stream from the first command not run)."""
    import shlex

    from firmware_bridge.errors import Interrupted

    if not isinstance(error, Interrupted) or error.total is None or error.executed >= error.total:
        return ""
    if args.port.startswith("emu://"):   # its board, mouse and counters end with this process
        return "an emu:// board ends with the command, so stream again to run it all"
    words = ["micromouse", "stream", args.program, "--port", args.port]
    from export.program import is_program_file

    if not is_program_file(args.program):   # planned again on the fly: the same plan
        words += ["--planner", args.planner, "--timing", args.timing, "--profile", args.profile or "pivot"]
    for flag, value, default in (("--maze", args.maze, None), ("--baud", args.baud, None),
                                 ("--robot", args.robot, None), ("--telemetry-dir", args.telemetry_dir, "timing_data")):
        if value is not None and value != default:
            words += [flag, str(value)]
    if resume_kept:
        return f"`{shlex.join(words + ['--resume'])}` finishes the rest"
    return f"`{shlex.join(words + ['--no-log', '--from', str(error.executed)])}` runs the rest as a new stream"
