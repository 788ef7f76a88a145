"""The in-process emulator backend: ``emu://?maze=FILE&seed=1&faults=0.01&baud=115200&speed=0``.

Query options (all optional but ``maze``):

=================  ====================================================================
``maze``           the maze file the emulated mouse drives in (required)
``seed``           seeds wire faults, resets and motion noise (default 1)
``faults``         byte error rate on both wires, 0 to below 1 (default 0): flips, drops, dups, garbage
``baud``           the emulated UART's line rate (default: the host's ``--baud``, else 115200);
                   a host ``--baud`` that differs garbles every byte, as a real UART does
``speed``          time factor: 0 = virtual time, as fast as the CPU allows (default);
                   1 = real time; 2 = twice as fast (host timers scale with it)
``truth``          the hidden motion model: ``default``, ``fast`` or a TOML file
``resets``         mean seconds between random warm resets (default 0: none)
``latency``        seconds each wire adds (default 0.0005)
``stream_capacity``, ``rx_capacity``, ``program_capacity``, ``rx_rate``: the board's sizes
``telemetry``      1/0 (default 1)
``sensors``        the wall sensors, relative to the heading: ``front,left,right`` (default),
                   any of front, left, right, back, comma-separated (reported in telemetry)
``version``        the protocol version the board claims (to test a mismatch)
``unplug``         ``T:S``: the board's cable is out from T to T+S seconds of link time
``flash``          a file that keeps the board's program store between processes (created
                   when missing: an erased store; format in ``firmware_bridge/flash_file.py``),
                   so ``micromouse flash`` then ``micromouse run`` work as on a real board
=================  ====================================================================
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any
from urllib.parse import parse_qs, urlsplit

from firmware_bridge.emulator import Emulator, EmulatorConfig, load_truth
from firmware_bridge.errors import BadLinkURL, PortLost
from firmware_bridge.links.base import Link
from protocol.frames import MAX_WIRE

_INT = ("seed", "baud", "stream_capacity", "rx_capacity", "program_capacity", "telemetry")
_FLOAT = ("faults", "speed", "resets", "latency", "rx_rate")
_STR = ("maze", "truth", "unplug", "version", "sensors", "flash")
KNOWN = _INT + _FLOAT + _STR
#: the range of each numeric option (None: open); NaN and infinities are refused too. A board
#: at 0 baud, with no stream buffer or an RX ring smaller than one frame cannot run at all.
RANGES: dict[str, tuple[float | None, float | None]] = {
    "seed": (0, None), "baud": (50, 12_000_000), "stream_capacity": (1, 65535),
    "rx_capacity": (MAX_WIRE, 65535), "program_capacity": (1, 1 << 20), "telemetry": (0, 1),
    "faults": (0, 1), "speed": (0, 1e6), "resets": (0, None), "latency": (0, 10),
    "rx_rate": (1, None)}


def parse_emu_url(channel: str) -> dict[str, Any]:
    """The options of an ``emu://`` string, typed (raises BadLinkURL naming the bad one)."""
    parts = urlsplit(channel)
    if parts.scheme != "emu":
        raise BadLinkURL(f"{channel}: not an emu:// URL")
    query = parse_qs(parts.query, keep_blank_values=True)
    if parts.path not in ("", "/") and "maze" not in query:
        query["maze"] = [parts.netloc + parts.path]   # emu://path/to/maze.txt shorthand
    options: dict[str, Any] = {}
    for key, values in query.items():
        if key not in KNOWN:
            raise BadLinkURL(f"{channel}: unknown emu:// option {key!r} (known: {', '.join(KNOWN)})")
        if len(values) > 1:   # which one wins is a guess a user should not have to make
            raise BadLinkURL(f"{channel}: emu:// option {key} is given {len(values)} times")
        value = values[-1]
        try:
            if key in _INT:
                options[key] = int(value)
            elif key in _FLOAT:
                options[key] = float(value)
            else:
                options[key] = value
        except ValueError:
            raise BadLinkURL(f"{channel}: emu:// option {key}={value!r} is not a number") from None
        if key in RANGES:
            low, high = RANGES[key]
            number = options[key]
            if not math.isfinite(number) or (low is not None and number < low) or (high is not None and number > high):
                show = (lambda v: str(int(v))) if key in _INT else (lambda v: f"{v:g}")
                span = f"{show(low)}..{show(high)}" if high is not None else f">= {show(low)}"
                raise BadLinkURL(f"{channel}: emu:// option {key}={value} is outside {span}")
    if "maze" not in options or not options["maze"]:
        raise BadLinkURL(f"{channel}: emu:// needs maze=FILE")
    if not 0 <= options.get("faults", 0.0) < 1:   # at 1 every byte is hit: nothing could ever arrive
        raise BadLinkURL(f"{channel}: emu:// option faults={query['faults'][-1]} is outside 0..1: "
                         "it must be below 1 (at 1 every byte is corrupted)")
    if options.get("speed", 0.0) < 0:
        raise BadLinkURL(f"{channel}: speed must be >= 0")
    if "unplug" in options:
        try:
            start, length = (float(v) for v in options["unplug"].split(":"))
        except ValueError:
            raise BadLinkURL(f"{channel}: unplug must be T:S (seconds)") from None
        if not (math.isfinite(start) and math.isfinite(length) and start >= 0 and length >= 0):
            raise BadLinkURL(f"{channel}: unplug={options['unplug']}: T and S must be seconds >= 0")
        options["unplug"] = (start, length)
    if "sensors" in options:
        from firmware_bridge.emulator import SENSOR_SIDES
        sides = tuple(side for side in options["sensors"].split(",") if side)
        unknown = [side for side in sides if side not in SENSOR_SIDES]
        if unknown:
            names = ", ".join(repr(side) for side in unknown)
            raise BadLinkURL(f"{channel}: unknown sensor{'s' if len(unknown) > 1 else ''} {names} "
                             f"(known: {', '.join(SENSOR_SIDES)})")
        options["sensors"] = sides
    if "version" in options:
        try:
            options["version"] = int(options["version"], 0)
        except ValueError:
            raise BadLinkURL(f"{channel}: version must be a number") from None
        if not 0 <= options["version"] <= 0xFFFFFFFF:   # identify.version is a u32 (SPEC.md)
            raise BadLinkURL(f"{channel}: emu:// option version={query['version'][-1]} is outside 0..0xffffffff")
    return options


def emulator_from_options(options: dict[str, Any], *, host_baud: int | None = None) -> Emulator:
    """An Emulator configured from parsed ``emu://`` options."""
    from planner.maze.formats import load_maze

    maze = load_maze(options["maze"])
    truth = load_truth(options.get("truth"))
    config = EmulatorConfig()
    baud = options.get("baud", host_baud or config.baud)
    changes: dict[str, Any] = {"baud": baud, "host_baud": host_baud}
    for key in ("seed", "faults", "resets", "latency", "stream_capacity", "rx_capacity",
                "program_capacity", "rx_rate", "version", "sensors"):
        if key in options:
            changes[key] = options[key]
    if "telemetry" in options:
        changes["telemetry"] = bool(options["telemetry"])
    return Emulator(maze, truth, replace(config, **changes))


class EmuLink(Link):
    """The mock MCU in this process, joined by two emulated UART wires."""

    backend = "emu"

    def __init__(self, channel: str, *, baud: int | None = None, emulator: Emulator | None = None) -> None:
        self.options = parse_emu_url(channel)
        # the host's line rate is what it asked for; the board's is the URL's (they may differ)
        super().__init__(channel, baud=baud if baud is not None else self.options.get("baud"))
        self.emulator = emulator or emulator_from_options(self.options, host_baud=baud)
        self.speed = float(self.options.get("speed", 0.0))
        self._virtual_now = 0.0
        self._t0 = time.monotonic()
        self._unplug = self.options.get("unplug")
        self._plugged = True
        self.closed = False
        self.flash_path: str | None = self.options.get("flash") or None
        self._flashed: bytes | None = None     # the program store as the flash file has it
        if self.flash_path is not None:
            from firmware_bridge.flash_file import load_flash

            image = load_flash(self.flash_path, capacity=self.emulator.config.program_capacity)
            self.emulator.mcu.program, self.emulator.mcu.program_crc = image.program, image.crc
            self._flashed = self.emulator.mcu.program

    def _keep_flash(self) -> None:
        """Write the program store to the flash file when a commit changed it."""
        mcu = self.emulator.mcu
        if self.flash_path is None or mcu.program is self._flashed:
            return
        from firmware_bridge.flash_file import FlashImage, save_flash

        save_flash(self.flash_path, FlashImage(mcu.program, mcu.program_crc))
        self._flashed = mcu.program

    @property
    def virtual(self) -> bool:
        return self.speed == 0

    def time(self) -> float:
        if self.speed == 0:
            return self._virtual_now
        return (time.monotonic() - self._t0) * self.speed

    def _unplugged(self, now: float) -> bool:
        if self._unplug is None:
            return False
        start, length = self._unplug
        return start <= now < start + length

    def _check(self, now: float) -> None:
        if self.closed:
            raise PortLost(f"port {self.channel} is closed")
        if self._unplugged(now):
            self._plugged = False
        if not self._plugged:
            raise PortLost(f"port {self.channel} lost (emulated unplug at {self._unplug[0]:g} s)")  # type: ignore[index]

    def write(self, data: bytes) -> None:
        now = self.time()
        self._check(now)
        self.emulator.from_host(bytes(data), now)
        self.bytes_written += len(data)

    def read(self, timeout: float) -> bytes:
        now = self.time()
        self._check(now)
        deadline = now + max(0.0, timeout)
        while True:
            chunks = self.emulator.to_host(now)
            self._keep_flash()
            if chunks:
                data = b"".join(c for _, c in chunks)
                self.bytes_read += len(data)
                return data
            if now >= deadline:
                return b""
            target = min(max(self.emulator.next_event(), now + 1e-6), deadline)
            if self._unplug is not None and now < self._unplug[0] <= target:
                target = self._unplug[0]
            if self.speed == 0:
                self._virtual_now = now = max(now, target)
            else:
                time.sleep(max(0.0, (target - self.time()) / self.speed))
                now = self.time()
            if self._unplugged(now):
                self._check(now)

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` of link time pass with the board running (the board keeps going
        while unplugged; nothing reaches this host)."""
        end = self.time() + seconds
        while self.time() < end:
            target = min(self.emulator.next_event(), end)
            if self.speed == 0:
                self._virtual_now = max(self._virtual_now, target)
            else:
                time.sleep(max(0.0, (target - self.time()) / self.speed))
            self.emulator.to_host(self.time())  # what arrives while unplugged is lost

    def reopen(self) -> None:
        now = self.time()
        if self.closed:
            raise PortLost(f"port {self.channel} is closed")
        if self._unplugged(now):
            raise PortLost(f"port {self.channel} still unplugged")
        self._plugged = True
        self.emulator.to_host(now)  # bytes sent while the cable was out are gone

    def close(self) -> None:
        if not self.closed:
            self._keep_flash()
        self.closed = True
