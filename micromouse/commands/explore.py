"""``micromouse explore MAZE``: search a maze the mouse does not know.

The maze file is the hidden truth. The mouse starts knowing only the outer boundary and the
start cell, senses walls as it enters cells (front, left and right by default), searches to
the goal, keeps exploring until the fastest run on the walls it knows is provably optimal
(the map with every unknown wall open gives no faster route), and returns to the start.
Every command is timed by the timing model. Strategies: floodfill (the classic cell-distance
flood, unknown walls open, re-planned every cell), fastest (the exact fastest planner on
the same optimistic map, re-planned when a sensed wall breaks its plan) and rl (a learned
search policy, trained with masked PPO on generated mazes: --policy, default the shipped
"search" policy).

With --port the search runs over the link against the emulator (emu://?maze=FILE) or a
board: the mouse reports the walls it senses in its telemetry, the host re-plans and streams
the next commands, each batch ending where the mouse has walls still to sense, so it stops
before any wall the plan only assumed open. MAZE then gives only the size, start, goals and
the start cell's walls (default: the maze an emu:// port names). Telemetry is logged as for
micromouse stream.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from micromouse.exit_codes import EXIT_INTERRUPTED, EXIT_OK, EXIT_PROBLEMS
from micromouse.options import (PROFILES, add_json_argument, add_number_argument,
                                add_port_arguments, add_timing_argument, integer, plain)

if TYPE_CHECKING:
    from planner.explore import ExploreConfig, ExploreResult, ExploreState, Strategy
    from planner.maze import Maze

STRATEGIES = ("floodfill", "fastest", "rl")
SEARCH_PROFILES = ("pivot", "smooth")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("explore", help="search an unknown maze, then prove the fast run",
                            description=plain(__doc__))
    parser.add_argument("maze", metavar="MAZE", nargs="?",
                        help="maze file taken as the hidden truth (with --port: its size, start, "
                             "goals and start cell only; default the emu:// port's maze)")
    add_search_arguments(parser)
    parser.add_argument("--png", metavar="FILE.png",
                        help="draw the known map, the path searched and the fast run to FILE.png")
    add_port_arguments(parser, required=False)
    parser.add_argument("--robot", metavar="NAME",
                        help="with --port: telemetry goes to timing_data/NAME/ (default: emulator "
                             "for emu://, else mouse)")
    parser.add_argument("--telemetry-dir", metavar="DIR", default="timing_data",
                        help="with --port: root folder of the telemetry logs (default: timing_data)")
    parser.add_argument("--no-log", action="store_true", help="with --port: write no telemetry log")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def add_search_arguments(parser: argparse.ArgumentParser) -> None:
    """The options every search command shares (explore, mms)."""
    parser.add_argument("--strategy", choices=STRATEGIES, default="floodfill",
                        help="search strategy (default: floodfill)")
    add_timing_argument(parser, default="classic",
                        purpose="classic, not stuart as for known-maze routes: a search runs "
                                "FS90 search turns and a diagonal fast run, which stuart (a "
                                "pivot-only robot) never measured, and the learned search "
                                "policy was trained under classic")
    parser.add_argument("--profile", choices=SEARCH_PROFILES, default="smooth",
                        help="commands the mouse searches with: pivot (in-place turns) or smooth "
                             "(the FS90 search turn, in-place U-turns at dead ends) (default: smooth)")
    parser.add_argument("--fast-profile", choices=PROFILES, default="diagonal",
                        help="command set of the fast run the search proves (default: diagonal)")
    parser.add_argument("--sensors", default="front,left,right", metavar="SIDES",
                        help="walls sensed on entering a cell, relative to the heading: any of "
                             "front, left, right, back (default: front,left,right)")
    add_number_argument(parser, "--max-steps", kind=integer(1, 10_000_000), default=None, metavar="N",
                        help="give up after N cell steps (default: 10 per cell of the maze)")
    parser.add_argument("--policy", metavar="NAME|FILE", default=None,
                        help="rl only: a shipped search policy name or a checkpoint (default: search)")


def search_setup(args: argparse.Namespace, size: "tuple[int, int] | None" = None
                 ) -> "tuple[Strategy, ExploreConfig]":
    """The strategy and explorer config the search options describe; ``size``: the maze's
    width and height when known, to refuse a policy that cannot run it before loading it."""
    from planner.explore import ExploreConfig, FastestSearch, FloodFill, Sensors, Strategy
    from planner.errors import PlanOptionError
    from planner.timing import load_timing

    if args.policy is not None and args.strategy != "rl":  # as plan refuses --policy without rl
        raise PlanOptionError(f"--policy applies to --strategy rl only, not {args.strategy}")
    model = load_timing(args.timing)
    config = ExploreConfig(model, search_profile=args.profile, fast_profile=args.fast_profile,
                           sensors=Sensors.parse(args.sensors), max_steps=args.max_steps)
    strategy: Strategy
    if args.strategy == "floodfill":
        strategy = FloodFill()
    elif args.strategy == "fastest":
        strategy = FastestSearch(model, args.profile)
    else:
        from planner.explore.learned import LearnedSearch, check_policy_size, search_policy_file

        policy = args.policy or "search"
        found = search_policy_file(policy)
        if size is not None:
            check_policy_size(found, *size)
        strategy = LearnedSearch.load(policy)
    return strategy, config


def run(args: argparse.Namespace) -> int:
    from micromouse.inputs import load_maze
    from micromouse.output import StatusLine, output_path, print_json
    from planner.explore.explorer import finish, run_steps

    if args.png:
        output_path(args.png, suffixes=(".png",))  # refuse a bad path before the run
    if args.port:
        return run_over_link(args)
    if not args.maze:
        from planner.errors import MazeFileError

        raise MazeFileError("explore needs MAZE (or --port)")
    truth = load_maze(args.maze)
    strategy, config = search_setup(args, (truth.width, truth.height))
    status = StatusLine(f"explore {args.strategy}")
    records = []
    cells = truth.width * truth.height
    state: "ExploreState | None" = None
    interrupted = False
    try:
        for state, record in run_steps(truth, strategy, config):
            if record is not None:
                records.append(record)
            status.update(f"{state.phase.value:8s} {len(set(state.path))}/{cells} cells, "
                          f"{state.steps} steps")
    except KeyboardInterrupt:
        if state is None:   # nothing searched yet: nothing to report
            raise
        interrupted = True  # report the run so far, then exit 130 as every command does
    finally:
        status.close()
    assert state is not None   # run_steps yields the first state before any step
    result = finish(truth, strategy.name, state, tuple(records), config)
    if args.png:
        _draw(result, args.png, args.maze)
    if args.json:
        print_json({"maze": args.maze, **result.as_json(), **({"png": args.png} if args.png else {}),
                    **({"interrupted": True} if interrupted else {})})
    else:
        _print(result, args, truth, interrupted=interrupted)
    if interrupted:
        print(f"micromouse: interrupted after {state.steps} steps, in the {state.phase.value} phase "
              f"(the result above is the run so far)", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK if result.success else EXIT_PROBLEMS


def _seconds(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f} s"


def _print(result: "ExploreResult", args: argparse.Namespace, truth: "Maze", *,
           interrupted: bool = False) -> None:
    state = result.state
    cells = truth.width * truth.height
    print(f"{args.maze}: {truth.width}x{truth.height}, strategy {result.strategy}, timing "
          f"{args.timing}, search {args.profile}, fast run {args.fast_profile}")
    outcome = ("done" if result.success else f"interrupted in the {state.phase.value} phase"
               if interrupted else f"failed: {state.failure}")
    print(f"  {outcome}; {result.cells_visited} of {cells} cells visited "
          f"({100 * result.cells_visited / cells:.0f}%), {state.steps} steps, "
          f"{state.replans} re-plans")
    print(f"  search (start to goal)      {_seconds(result.search_time_s)}")
    print(f"  explore (until proven)      {_seconds(result.explore_time_s)}")
    print(f"  return (to start)           {_seconds(result.return_time_s)}")
    print(f"  fast run on the known map   {_seconds(result.fast_run_time_s)}")
    print(f"  fast run, whole maze known  {_seconds(result.optimal_fast_run_time_s)}")
    if args.png:
        print(f"wrote {args.png}")


def _draw(result: "ExploreResult", path: str, title: str) -> None:
    from micromouse.render import write_explore_png

    write_explore_png(result, path, title=title)


def run_over_link(args: argparse.Namespace) -> int:
    """``explore --port P``: the search over the link (firmware_bridge.explore)."""
    from firmware_bridge.errors import BadLinkURL
    from firmware_bridge.explore import search_over_link
    from firmware_bridge.links import open_link
    from firmware_bridge.session import Session
    from micromouse.commands._board import ProgressBar
    from micromouse.inputs import load_maze
    from micromouse.output import print_json
    from planner.explore.explorer import ExploreResult

    emu_maze = None
    if args.port.startswith("emu://"):
        from firmware_bridge.links.emu import parse_emu_url

        emu_maze = str(parse_emu_url(args.port)["maze"])
    maze_path = args.maze or emu_maze
    if not maze_path:
        raise BadLinkURL(f"{args.port}: name the maze (MAZE: its size, start and goals)")
    args.maze = maze_path
    maze = load_maze(maze_path)
    truth = load_maze(emu_maze) if emu_maze else None
    strategy, config = search_setup(args, (maze.width, maze.height))
    recorder = None
    if not args.no_log:
        from firmware_bridge.recorder import TelemetryRecorder

        from pathlib import Path

        from micromouse.output import output_folder

        robot = args.robot or ("emulator" if emu_maze else "mouse")
        output_folder(Path(args.telemetry_dir) / robot)  # name a folder that cannot be made first
        recorder = TelemetryRecorder(args.telemetry_dir, robot, timing=config.model, timing_name=args.timing,
                                     profile=args.profile, maze=truth)
    link = open_link(args.port, baud=args.baud)
    cells = maze.width * maze.height
    bar = ProgressBar(f"explore {args.strategy}", cells)
    session = Session(link, recorder=recorder)
    try:
        try:
            outcome = search_over_link(session, maze, strategy, config, truth=truth,
                                       on_step=lambda state: bar.update(len(set(state.path)), cells))
        finally:
            bar.close()
    finally:
        session.close()
    telemetry = str(recorder.path) if recorder is not None and recorder.rows else None
    result: ExploreResult = outcome.result
    if args.png:
        _draw(result, args.png, maze_path)
    if args.json:
        print_json({"maze": maze_path, "port": args.port, **outcome.as_json(), "telemetry": telemetry,
                    **({"png": args.png} if args.png else {})})
    else:
        _print(result, args, maze)
        print(f"  over {args.port}: {outcome.batches} batches, {outcome.commands} commands"
              + (", crashed" if outcome.crashed else "")
              + f"; measured {outcome.stats['measured_s']:.3f} s on the board"
              + (f"; telemetry: {telemetry}" if telemetry else ""))
    return EXIT_OK if result.success else EXIT_PROBLEMS
