"""``micromouse monitor --port P``: print the mouse's telemetry as it arrives (and log it).

Runs until Ctrl-C (exit 130, after the summary), or for ``--seconds S``. One line per executed command: index, command,
measured duration. ``--json`` prints JSON Lines: one object per record as it arrives
(``source``, ``index``, ``command``, ``measured_s``), then the summary object on the last line.
"""

from __future__ import annotations

import argparse

from micromouse.options import add_number_argument, number, plain
from micromouse.commands._board import add_board_arguments


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("monitor", help="print telemetry from the mouse as it arrives",
                            description=plain(__doc__))
    add_board_arguments(parser)
    add_number_argument(parser, "--seconds", kind=number(0, 1e6), default=None, metavar="S",
                        help="stop after S seconds of link time (0: connect and stop: a check that "
                             "the board answers; default: until Ctrl-C)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from firmware_bridge.session import Session
    from micromouse.commands._board import interrupted, make_recorder, open_board, summary
    from micromouse.exit_codes import EXIT_OK

    link = open_board(args)
    recorder = make_recorder(args, None)

    def show(telemetry: object) -> None:
        row = recorder.last if recorder is not None else None
        command = row.command if row is not None else f"0x{telemetry.opcode:02x}"  # type: ignore[attr-defined]
        source = "program" if telemetry.source else "stream"  # type: ignore[attr-defined]
        seconds = telemetry.duration_ticks / 1000.0  # type: ignore[attr-defined]
        if args.json:
            print(json.dumps({"source": source, "index": telemetry.index,  # type: ignore[attr-defined]
                              "command": command, "measured_s": seconds}))
        else:
            print(f"{source} {telemetry.index:6d}  {command:8s} {seconds:8.3f} s")  # type: ignore[attr-defined]
        sys.stdout.flush()

    session = Session(link, recorder=recorder, reconnect_timeout=args.reconnect_timeout, on_telemetry=show)
    try:
        session.monitor(args.seconds)
        result = summary(args, session, None)
        if args.json:
            print(json.dumps(result))
        else:
            print(f"{result['telemetry_rows']} telemetry records in {result['elapsed_s']:.1f} s", file=sys.stderr)
        return EXIT_OK
    except KeyboardInterrupt as error:   # what arrived is logged (each row is flushed): exit 130
        return interrupted(args, session, None, error, json_lines=True)
    finally:
        session.close()
