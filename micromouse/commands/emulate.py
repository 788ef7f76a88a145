"""``micromouse emulate MAZE --pty`` (or ``--tcp PORT``): serve the mock MCU in real time.

``--pty`` opens a raw pseudo-terminal and prints its path: ``micromouse stream``, ``flash``,
``run``, ``monitor``, ``screen`` or ``minicom`` open it as a serial port. ``--tcp PORT`` serves
the same on 127.0.0.1:PORT (``--port socket://127.0.0.1:PORT`` or ``tcp://127.0.0.1:PORT``).
The emulated mouse drives through MAZE under a hidden true motion model (``--truth FILE``;
default ``firmware_bridge/truth/default.toml``), crashes into walls, and can inject wire
faults and resets. Runs until Ctrl-C or ``--seconds``.
"""

from __future__ import annotations

import argparse

from micromouse.options import BAUD, add_json_argument, add_number_argument, integer, number, plain


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("emulate", help="serve the mock MCU on a pty or a TCP port",
                            description=plain(__doc__))
    parser.add_argument("maze", metavar="MAZE", help="maze file the emulated mouse drives in")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal (prints its path)")
    add_number_argument(where, "--tcp", kind=integer(0, 65535), metavar="PORT",
                        help="serve on 127.0.0.1:PORT (0: any free port)")
    parser.add_argument("--link", metavar="PATH", help="with --pty: also make PATH a symlink to the pty")
    parser.add_argument("--truth", metavar="FILE", help="hidden motion model TOML (default, fast, or a file)")
    add_number_argument(parser, "--baud", kind=BAUD, default=115200, metavar="RATE", help="UART rate")
    add_number_argument(parser, "--seed", kind=integer(0), default=1,
                        help="seeds faults, resets and motion noise")
    add_number_argument(parser, "--faults", kind=number(0, 1), default=0.0, metavar="RATE",
                        help="byte error rate on both wires, below 1")
    add_number_argument(parser, "--resets", kind=number(0), default=0.0, metavar="S",
                        help="mean seconds between random warm resets (0: none)")
    add_number_argument(parser, "--rx-rate", kind=number(1), default=None, metavar="BYTES_PER_S",
                        help="how fast the board drains its RX ring (default: twice the line rate)")
    add_number_argument(parser, "--program-capacity", kind=integer(16, 1 << 20), default=4096,
                        metavar="BYTES", help="bytes the program store holds")
    parser.add_argument("--no-telemetry", action="store_true",
                        help="send no telemetry (the downlink then carries only acks and status)")
    add_number_argument(parser, "--seconds", kind=number(0, 1e6), default=None, metavar="S",
                        help="stop after S seconds (0: start, print the port and stop: a check that "
                             "it can serve; default: until Ctrl-C)")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json
    import signal
    import sys
    import time

    from firmware_bridge.emulator import Emulator, EmulatorConfig, load_truth
    from firmware_bridge.errors import BadLinkURL, PortBusy
    from firmware_bridge.links.serve import EmulatorServer, PtyEndpoint, TcpEndpoint
    from micromouse.exit_codes import EXIT_OK
    from micromouse.inputs import load_maze

    if not 0 <= args.faults < 1:
        raise BadLinkURL(f"--faults {args.faults:g} is outside 0..1: it must be below 1 (at 1 every byte is corrupted)")
    if args.link and not args.pty:
        raise BadLinkURL(f"--link {args.link}: makes a link to the pty, so it needs --pty")
    maze = load_maze(args.maze)
    config = EmulatorConfig(seed=args.seed, baud=args.baud, faults=args.faults, resets=args.resets,
                            rx_rate=args.rx_rate, program_capacity=args.program_capacity,
                            telemetry=not args.no_telemetry)
    emulator = Emulator(maze, load_truth(args.truth), config)
    endpoint: PtyEndpoint | TcpEndpoint
    if args.pty:
        endpoint = PtyEndpoint(args.link)
        port = endpoint.path
    else:
        try:
            endpoint = TcpEndpoint(args.tcp)
        except OSError as error:
            raise PortBusy(f"cannot serve on 127.0.0.1:{args.tcp}: {error.strerror}") from None
        port = endpoint.path
    server = EmulatorServer(emulator, endpoint)
    info = {"port": port, "maze": args.maze, "baud": args.baud, "truth": emulator.truth.path,
            "faults": args.faults, "seed": args.seed}
    if args.json:
        print(json.dumps(info))
    else:
        print(f"emulating {args.maze} on {port} at {args.baud} baud (Ctrl-C to end)")
    sys.stdout.flush()
    def interrupted(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupted)   # a service manager's stop ends it like Ctrl-C
    server.start()
    try:
        end = None if args.seconds is None else time.monotonic() + args.seconds
        while end is None or time.monotonic() < end:
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    done = len(emulator.executed_log)
    print(f"emulator: {done} commands executed, {len(emulator.crashes)} crashes, "
          f"{emulator.resets} resets, mouse at cell {emulator.cell()}", file=sys.stderr)
    return EXIT_OK
