"""``micromouse stream PROGRAM --port P``: send a program live, with flow control.

PROGRAM is a program file (``micromouse plan MAZE -o FILE``) or a maze file planned on the fly.
Every executed command's telemetry is appended to ``timing_data/<robot>/<run-id>.csv`` as it
arrives. Ctrl-C stops the mouse first, then exits. A port lost mid-stream is reopened for
``--reconnect-timeout`` seconds and the stream resumes where the board says it is: nothing is
lost or run twice. A stream that did not finish (the port never came back, Ctrl-C, the host
died) leaves ``timing_data/<robot>/stream-resume.json``; the same command with ``--resume``
continues it from the board's own count of executed commands, exactly once, appending to the
same telemetry log.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from micromouse.options import add_number_argument, integer, plain
from micromouse.commands._board import add_board_arguments, add_program_arguments


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("stream", help="send a program live to a mouse (or the emulator)",
                            description=plain(__doc__))
    add_program_arguments(parser)
    add_board_arguments(parser)
    add_number_argument(parser, "--from", dest="first", kind=integer(0), default=0, metavar="N",
                        help="start a new stream at command N (the board counts from 0 again)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the unfinished stream to this robot where the board says it is "
                             "(from timing_data/ROBOT/stream-resume.json): nothing runs twice")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from firmware_bridge.errors import BadLinkURL, Crashed
    from firmware_bridge.session import RESUME_FILE, ResumeState, Session
    from micromouse.commands._board import (ProgressBar, fail_line, interrupted, load_program, make_recorder,
                                            measured_text, open_board, report, resume_hint, robot_name,
                                            summary)
    from micromouse.exit_codes import EXIT_OK, EXIT_PROBLEMS

    loaded = load_program(args)
    if not 0 <= args.first <= len(loaded.program):
        raise BadLinkURL(f"--from {args.first}: the program has {len(loaded.program)} commands")
    if args.resume and args.first:
        raise BadLinkURL("--resume goes on where the board is: it takes no --from")
    resume_path = None if args.no_log else Path(args.telemetry_dir) / robot_name(args) / RESUME_FILE
    resume = None
    if args.resume:
        if resume_path is None:
            raise BadLinkURL("--resume needs the resume file that --no-log does not keep")
        resume = ResumeState.load(resume_path)
        if args.run_id is None and resume.run_id:
            args.run_id = resume.run_id       # the rows go on in the same telemetry log
    link = open_board(args)
    bar = ProgressBar("stream", len(loaded.program))
    session = Session(link, recorder=make_recorder(args, loaded), reconnect_timeout=args.reconnect_timeout,
                      on_progress=lambda done, total: bar.update(done + session.stream_offset, len(loaded.program)),
                      resume_path=resume_path)
    try:
        try:
            session.stream(loaded.program, first=args.first, resume=resume)
        finally:
            bar.close()
        emulator = getattr(link, "emulator", None)
        extra = {"at_goal": emulator.at_goal()} if emulator is not None else {}
        result = summary(args, session, loaded, **extra)
        report(args, result, f"streamed {result['commands_executed']} of {len(loaded.program) - session.stream_first} "
                             f"commands to {args.port} in {result['elapsed_s']:.2f} s "
                             f"({measured_text(result)}"
                             + (f", predicted {result['predicted_s']:.2f} s" if result["predicted_s"] else "")
                             + f"; {result['retransmits']} retransmits, {result['resets_seen']} resets)"
                             + (f"; telemetry: {result['telemetry']}" if result["telemetry"] else ""))
        return EXIT_OK
    except Crashed as error:
        fail_line(args, summary(args, session, loaded), error)
        return EXIT_PROBLEMS
    except KeyboardInterrupt as error:
        kept = resume_path is not None and resume_path.exists()
        return interrupted(args, session, loaded, error, hint=resume_hint(args, error, kept))
    finally:
        session.close()
