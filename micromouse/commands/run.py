"""``micromouse run --port P [PROGRAM]``: run the program stored on the mouse, follow it to
its end and log its telemetry. With PROGRAM (the file that was flashed), the run is refused
unless the board holds exactly that program, and telemetry rows name each command."""

from __future__ import annotations

import argparse

from micromouse.options import add_number_argument, number, plain
from micromouse.commands._board import add_board_arguments, add_program_arguments


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("run", help="run the program stored on the mouse", description=plain(__doc__))
    add_program_arguments(parser, required=False)
    add_board_arguments(parser)
    add_number_argument(parser, "--timeout", kind=number(0, 1e6), default=None, metavar="S",
                        help="give up after S seconds of link time (default: wait for the end)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from firmware_bridge.errors import Crashed
    from firmware_bridge.session import Session
    from micromouse.commands._board import (ProgressBar, fail_line, interrupted, load_program, make_recorder,
                                            measured_text, open_board, report, summary)
    from micromouse.exit_codes import EXIT_OK, EXIT_PROBLEMS

    loaded = load_program(args) if args.program else None
    link = open_board(args)
    bar = ProgressBar("run", len(loaded.program) if loaded else 0)
    session = Session(link, recorder=make_recorder(args, loaded), reconnect_timeout=args.reconnect_timeout,
                      on_telemetry=lambda t: bar.update(t.index + 1))
    try:
        try:
            session.run_stored(loaded.program if loaded else None, timeout=args.timeout)
        finally:
            bar.close()
        result = summary(args, session, loaded)
        result["commands_executed"] = max(result["commands_executed"], result["telemetry_rows"],
                                          session.reported(1))
        if loaded is not None:   # the run went to its end: every command of the program ran
            result["commands_executed"] = max(result["commands_executed"], len(loaded.program))
        result["telemetry_missing"] = max(0, result["commands_executed"] - session.reported(1))
        report(args, result, f"ran the stored program on {args.port}: {result['commands_executed']} commands, "
                             f"{measured_text(result)}"
                             + (f"; telemetry: {result['telemetry']}" if result["telemetry"] else ""))
        return EXIT_OK
    except Crashed as error:
        fail_line(args, summary(args, session, loaded), error)
        return EXIT_PROBLEMS
    except KeyboardInterrupt as error:
        return interrupted(args, session, loaded, error)
    finally:
        session.close()
