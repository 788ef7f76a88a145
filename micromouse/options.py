"""Options shared by several commands, defined once (python-can's ``add_bus_arguments`` shape).

Each helper adds one option with the same name, metavar, help and default everywhere, so a
user learns ``--timing``, ``--profile``, ``--json`` and ``--port`` once.
"""

from __future__ import annotations

import argparse

from planner.profiles import PROFILES as _PLANNER_PROFILES

PROFILES = tuple(_PLANNER_PROFILES)  # the names; planner.profiles is import-light
TIMING_PRESETS = "stuart, kerikun-halfsize, classic"


def plain(doc: str | None) -> str | None:
    """A docstring as help text: reST literals (``x``) shown as plain x."""
    return None if doc is None else doc.replace("``", "")


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object on stdout (errors too, as {\"error\": ...})")


def add_timing_argument(parser: argparse.ArgumentParser, *, default: str | None = None,
                        purpose: str = "") -> None:
    """``--timing PRESET|FILE``: a preset name or a TOML timing model file."""
    text = f"timing model: a preset ({TIMING_PRESETS}) or a TOML file (format: docs/timing.md)"
    if purpose:
        text += f"; {purpose}"
    if default is not None:
        text += f" (default: {default})"
    parser.add_argument("--timing", metavar="PRESET|FILE", default=default, help=text)


def add_profile_argument(parser: argparse.ArgumentParser, *, default: str | None = None,
                         purpose: str = "") -> None:
    """``--profile``: the command set a route is run with."""
    text = ("command set: pivot (in-place turns), smooth (slalom turns), diagonal "
            "(45/135/V90 turns and diagonal runs)")
    if purpose:
        text += f"; {purpose}"
    if default is not None:
        text += f" (default: {default})"
    parser.add_argument("--profile", choices=PROFILES, default=default, help=text)


def add_port_arguments(parser: argparse.ArgumentParser, *, required: bool = True) -> None:
    """``--port`` (a device path, a pyserial URL or ``emu://...``) and ``--baud``."""
    parser.add_argument("--port", metavar="PORT", required=required,
                        help="serial device (/dev/ttyUSB0, COM3), a pyserial URL "
                             "(socket://host:port) or emu://?maze=FILE for the emulator")
    parser.add_argument("--baud", type=int, default=None, metavar="RATE",
                        help="line rate in baud (default: 115200; for emu:// the emulator's own)")
