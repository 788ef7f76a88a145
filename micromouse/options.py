"""Options shared by several commands, defined once (python-can's ``add_bus_arguments`` shape).

Each helper adds one option with the same name, metavar, help and default everywhere, so a
user learns ``--timing``, ``--profile``, ``--json`` and ``--port`` once.
"""

from __future__ import annotations

import argparse
import math

from planner.timing.profiles import PROFILES as _PLANNER_PROFILES

PROFILES = tuple(_PLANNER_PROFILES)  # the names; planner.timing.profiles is import-light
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
                             "(socket://host:port) or emu://?maze=FILE for the emulator "
                             "(&flash=FILE keeps its stored program between commands)")
    parser.add_argument("--baud", type=BAUD, default=None, metavar="RATE",
                        help=f"line rate in baud, {BAUD.range_text} (default: 115200; for "
                             "emu:// the emulator's own)")


class Number:
    """An argparse ``type`` for a number in a closed range: refuses NaN, infinities and
    anything outside ``[low, high]`` in one line, and says its range for the help text.

    Every numeric option of the CLI uses one (a test walks the parser), so ``--seconds nan``
    or ``--baud -5`` never reaches a command.
    """

    def __init__(self, kind: type[int] | type[float], low: float | None = None,
                 high: float | None = None) -> None:
        self.kind = kind
        self.low = low
        self.high = high
        self.__name__ = "integer" if kind is int else "number"  # argparse's "invalid X value"

    @property
    def range_text(self) -> str:
        """The range in words: ``1..65535``, ``>= 0``, ``any``."""
        show = (lambda v: f"{v:g}") if self.kind is float else (lambda v: str(int(v)))
        if self.low is not None and self.high is not None:
            return f"{show(self.low)}..{show(self.high)}"
        if self.low is not None:
            return f">= {show(self.low)}"
        if self.high is not None:
            return f"<= {show(self.high)}"
        return "any"

    def __call__(self, text: str) -> int | float:
        what = "an integer" if self.kind is int else "a number"
        try:
            value = self.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        if (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
            raise argparse.ArgumentTypeError(f"{text} is outside {self.range_text}")
        return value

    def __repr__(self) -> str:  # argparse shows repr(type) in some errors
        return f"{self.__name__} in {self.range_text}"


def integer(low: int | None = None, high: int | None = None) -> Number:
    """An integer in ``[low, high]`` (either end open when None)."""
    return Number(int, low, high)


def number(low: float | None = None, high: float | None = None) -> Number:
    """A finite float in ``[low, high]`` (either end open when None)."""
    return Number(float, low, high)


def add_number_argument(parser: argparse.ArgumentParser, *flags: str, kind: Number,
                        help: str, **kwargs: object) -> argparse.Action:
    """An option whose value is ``kind``; the help ends with its range and default."""
    default = kwargs.get("default")
    tail = [f"range {kind.range_text}"] if kind.range_text != "any" else []
    if default is not None:
        tail.append(f"default: {default}")
    text = f"{help} ({'; '.join(tail)})" if tail else help
    return parser.add_argument(*flags, type=kind, help=text, **kwargs)  # type: ignore[arg-type]


#: a UART line rate: what pyserial and the emulator accept (50 baud to 12 Mbaud)
BAUD = integer(50, 12_000_000)
