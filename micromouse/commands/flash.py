"""``micromouse flash PROGRAM --port P``: store a program on the mouse (upload, verify, commit).

The board keeps its old program until the new one's length and CRC are verified, so an
interrupted flash leaves the old program valid and can simply be run again.
"""

from __future__ import annotations

import argparse

from micromouse.options import plain
from micromouse.commands._board import add_board_arguments, add_program_arguments


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("flash", help="store a program on the mouse", description=plain(__doc__))
    add_program_arguments(parser)
    add_board_arguments(parser)
    parser.set_defaults(func=run, no_log=True)


def run(args: argparse.Namespace) -> int:
    from firmware_bridge.session import Session
    from micromouse.commands._board import ProgressBar, interrupted, load_program, open_board, report, summary
    from micromouse.exit_codes import EXIT_OK

    loaded = load_program(args)
    link = open_board(args)
    bar = ProgressBar("flash", loaded.program.size)
    session = Session(link, reconnect_timeout=args.reconnect_timeout)
    try:
        session.flash(loaded.program)
        bar.update(loaded.program.size)
        bar.close()
        result = summary(args, session, loaded, program_crc=f"0x{loaded.program.crc32:08x}", stored=True)
        report(args, result, f"stored {len(loaded.program)} commands ({loaded.program.size} bytes, "
                             f"crc 0x{loaded.program.crc32:08x}) on {args.port}")
        return EXIT_OK
    except KeyboardInterrupt as error:
        bar.close()
        return interrupted(args, session, loaded, error, stored=getattr(error, "stored", False))
    finally:
        session.close()
