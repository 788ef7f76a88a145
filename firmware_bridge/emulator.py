"""The mock MCU: the protocol's MCU machine driving an emulated mouse through a maze.

:class:`Emulator` wraps ``protocol``'s :class:`McuLink` (handshake, the program store with its
verified atomic commit kept across warm resets, the stream buffer it advertises, stop, telemetry
for every command, error codes) and adds what a real board has around it:

* a **hidden true motion model** (:class:`Truth`): a planner ``TimingModel`` with its own
  parameters plus effects the planner's model lacks: a per-command overhead, smooth turns that
  take longer when entered at another speed than their own, pivots that cost more when entered
  moving, a battery sag that stretches every duration with driving time, and seeded noise.
  Loaded from a TOML (``--truth FILE``): a timing model file plus an ``[effects]`` table; the
  default (``firmware_bridge/truth/default.toml``) differs from every planner preset;
* the **maze**: every motion is walked through the planner's lattice (``planner.maze.lattice``);
  a motion that would cross a wall stops the mouse where it hits: the protocol's crash
  (``error(crash)``, detail = the command's index, then the session ends like a stop; SPEC.md
  section 5). Every command's telemetry carries the pose after it and the walls the mouse's
  sensors saw there (``EmulatorConfig.sensors``: front, left and right by default, as a real
  mouse's), so a host re-plans from telemetry alone, over any link. A stream that starts at
  index 0, or a program run, starts from the maze's start pose (the operator puts the mouse back);
* the **UART**: two :class:`Wire` directions paced at the baud rate (10 bits a byte), with a
  latency and wire faults (bit flips, dropped, duplicated and inserted garbage bytes) drawn
  from the seed; a **finite RX ring** (``McuConfig.rx_rate``: the main loop's drain rate)
  that drops bytes on overflow; a **wrong host baud** turns every byte into garbage;
* **resets** on request (:meth:`reset`) or at random (``resets``: mean seconds between).

Time is injected: :meth:`advance` runs the board up to ``now`` (virtual or real seconds),
:meth:`next_event` says when something next happens, so an in-process link can run it in
virtual time as fast as the CPU allows.
"""

from __future__ import annotations

import math
import os
import random
import tomllib
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from export.program import motion_to_command
from firmware_bridge.errors import TruthError
from planner.commands import Command, turn_kind
from planner.errors import PlannerError
from planner.maze.lattice import command_steps, lattice_open, start_pose
from planner.maze import Heading, Maze
from planner.timing import MotionContext, TimingModel, from_dict, try_duration
from protocol.definitions import ERROR_CODES, VERSION
from protocol.errors import OpcodeError
from protocol.opcodes import decode_command

from protocol.config import POSE_UNKNOWN, LinkConfig, McuConfig, McuState, MotionOutcome, walls_byte
from protocol.mcu import McuLink

TRUTH_DIR = Path(__file__).with_name("truth")
DEFAULT_TRUTH = TRUTH_DIR / "default.toml"
CRASH_CODE: int = ERROR_CODES["crash"]
"""The protocol's ``error`` code of a crash into a wall (SPEC.md section 5, crash)."""
SENSOR_SIDES = {"front": 0, "right": 2, "back": 4, "left": 6}   # eighths clockwise from the heading

_EFFECT_KEYS = ("command_overhead_s", "turn_entry_gain", "pivot_entry_s_per_mps",
                "sag_per_minute", "noise")


# --------------------------------------------------------------------------- the truth

@dataclass(frozen=True)
class Effects:
    """What the true mouse does that the planner's TimingModel does not model."""

    command_overhead_s: float = 0.0
    turn_entry_gain: float = 0.0
    pivot_entry_s_per_mps: float = 0.0
    sag_per_minute: float = 0.0
    noise: float = 0.0


@dataclass(frozen=True)
class Truth:
    """The hidden true motion model: a TimingModel plus effects."""

    model: TimingModel
    effects: Effects = Effects()
    path: str = ""

    def duration(self, command: Command, context: MotionContext, *, driving_s: float,
                 rng: random.Random) -> float:
        """True seconds of ``command`` after ``driving_s`` seconds of driving."""
        model, fx = self.model, self.effects
        t = try_duration(command, context, model)
        if math.isinf(t):  # too short to change speed that much: ramp as far as it can
            t = try_duration(command, replace(context, exit_speed=context.entry_speed), model)
        kind = turn_kind(command.op)
        if kind is not None and model.has_turn(kind):
            v = model.turn(kind).speed
            t *= 1.0 + fx.turn_entry_gain * abs(context.entry_speed - v) / v
        elif command.op.is_pivot:
            t += fx.pivot_entry_s_per_mps * context.entry_speed
        t += fx.command_overhead_s
        t *= 1.0 + fx.sag_per_minute * driving_s / 60.0
        if fx.noise:
            t *= max(0.5, 1.0 + rng.gauss(0.0, fx.noise))
        return max(t, 0.0)


def load_truth(path: str | os.PathLike[str] | None = None) -> Truth:
    """A truth TOML: a timing model (planner/timing/presets layout) and ``[effects]``.
    ``None`` or ``"default"``: the shipped default; ``"fast"``: the quick test truth."""
    if path is None or str(path) in ("default", "fast"):
        path = TRUTH_DIR / f"{path or 'default'}.toml"
    name = str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as error:
        raise TruthError(f"{name}: cannot read truth file: {error.strerror or error}"
                         + ("" if Path(path).suffix else " (the shipped truths: default, fast)"), path=name) from None
    except UnicodeDecodeError:
        raise TruthError(f"{name}: not a truth file: not UTF-8 text (a TOML timing model with [effects])",
                         path=name) from None
    except tomllib.TOMLDecodeError as error:
        raise TruthError(f"{name}: bad TOML: {error}", path=name) from None
    effects_table: Mapping[str, Any] = data.pop("effects", {})
    unknown = sorted(set(effects_table) - set(_EFFECT_KEYS))
    if unknown:
        raise TruthError(f"{name}: unknown key effects.{unknown[0]} (known: {', '.join(_EFFECT_KEYS)})", path=name)
    try:
        effects = Effects(**{k: float(v) for k, v in effects_table.items()})
        model = from_dict(data, name=Path(path).stem)
    except (TypeError, ValueError, PlannerError) as error:
        raise TruthError(f"{name}: {error}", path=name) from None
    if any(not (getattr(effects, k) >= 0) for k in _EFFECT_KEYS):
        raise TruthError(f"{name}: effects must be numbers >= 0", path=name)
    return Truth(model, effects, name)


# --------------------------------------------------------------------------- the wire

@dataclass(frozen=True)
class FaultMix:
    """How a byte error shows: shares of bit flips, dropped, duplicated and inserted bytes."""

    flip: float = 0.6
    drop: float = 0.2
    duplicate: float = 0.1
    garbage: float = 0.1


class Wire:
    """One direction of a UART: paced at ``baud`` (10 bits a byte), delayed by ``latency``,
    each byte hit by a fault with probability ``error_rate`` (seeded)."""

    def __init__(self, baud: int, *, latency: float = 0.0, error_rate: float = 0.0,
                 mix: FaultMix = FaultMix(), rng: random.Random | None = None, garble: bool = False) -> None:
        self.byte_time = 10.0 / baud
        self.latency = latency
        self.error_rate = error_rate
        self.mix = mix
        self.rng = rng or random.Random(0)
        self.garble = garble
        self._busy_until = 0.0
        self._queue: deque[tuple[float, bytes]] = deque()
        self.bytes_sent = 0
        self.faults = 0

    def send(self, data: bytes, now: float) -> None:
        if not data:
            return
        if self.garble:   # the receiver samples at another baud: every byte comes out wrong
            data = bytes(self.rng.randrange(256) for _ in data)
        elif self.error_rate:
            data = self._corrupt(data)
        start = max(now, self._busy_until)
        self._busy_until = start + len(data) * self.byte_time
        self.bytes_sent += len(data)
        self._queue.append((self._busy_until + self.latency, data))

    def _corrupt(self, data: bytes) -> bytes:
        rng, p, mix = self.rng, self.error_rate, self.mix
        out = bytearray()
        i = int(rng.expovariate(p)) if p < 1 else 0
        last = 0
        while i < len(data):
            out += data[last:i]
            byte = data[i]
            self.faults += 1
            roll = rng.random() * (mix.flip + mix.drop + mix.duplicate + mix.garbage)
            if roll < mix.flip:
                out.append(byte ^ (1 << rng.randrange(8)))
            elif roll < mix.flip + mix.drop:
                pass
            elif roll < mix.flip + mix.drop + mix.duplicate:
                out += bytes((byte, byte))
            else:
                out += bytes((byte, rng.randrange(256)))
            last = i + 1
            i += 1 + (int(rng.expovariate(p)) if p < 1 else 0)
        out += data[last:]
        return bytes(out)

    def next_arrival(self) -> float | None:
        return self._queue[0][0] if self._queue else None

    def receive(self, now: float) -> list[tuple[float, bytes]]:
        """Chunks that have arrived by ``now``, with their arrival times."""
        out = []
        while self._queue and self._queue[0][0] <= now:
            out.append(self._queue.popleft())
        return out

    @property
    def idle_at(self) -> float:
        return self._busy_until


# --------------------------------------------------------------------------- the board

@dataclass(frozen=True)
class EmulatorConfig:
    """Everything about the emulated board that is not the maze or the truth."""

    seed: int = 1
    baud: int = 115200
    host_baud: int | None = None         # the host's line rate; another value garbles every byte
    faults: float = 0.0                  # byte error rate, both directions
    fault_mix: FaultMix = FaultMix()
    resets: float = 0.0                  # mean seconds between random warm resets (0: none)
    latency: float = 0.0005
    stream_capacity: int = 64
    rx_capacity: int = 512
    program_capacity: int = 4096
    rx_rate: float | None = None         # RX ring drain, bytes/s (None: 2x the line rate)
    tx_capacity: int = 512               # bytes of the MCU's transmit queue (SPEC.md section 5)
    telemetry: bool = True
    # the directions the mouse's wall sensors look, relative to its heading (at a cell centre)
    sensors: tuple[str, ...] = ("front", "left", "right")
    version: int = VERSION
    link: LinkConfig = LinkConfig()


@dataclass(frozen=True)
class CrashReport:
    """Where the mouse hit a wall."""

    source: str
    index: int
    command: Command
    pose: tuple[int, int, int]           # lattice pose at the wall
    wall: tuple[int, int]                # the closed wall midpoint it hit
    time: float


@dataclass
class MouseState:
    pose: tuple[int, int, int]
    speed: float = 0.0
    previous: Command | None = None
    driving_s: float = 0.0
    crashed: bool = False
    trail: list[tuple[int, int, int]] = field(default_factory=list)


class Emulator:
    """The mock MCU (see the module docstring). Feed host bytes with :meth:`from_host`,
    run it with :meth:`advance`, take the bytes that reached the host with :meth:`to_host`."""

    def __init__(self, maze: Maze, truth: Truth | None = None, config: EmulatorConfig = EmulatorConfig()) -> None:
        self.maze = maze
        self.truth = truth or load_truth()
        self.config = config
        self.rng = random.Random(config.seed)
        self._motion_rng = random.Random(config.seed * 7919 + 1)
        line_rate = config.baud / 10.0
        mcu = McuConfig(stream_capacity=config.stream_capacity, rx_capacity=config.rx_capacity,
                        program_capacity=config.program_capacity, telemetry=config.telemetry,
                        duration=self._duration,
                        rx_rate=config.rx_rate if config.rx_rate is not None else 2.0 * line_rate,
                        # the bounded priority transmit queue of SPEC.md section 5: acks and
                        # status go before telemetry, telemetry is dropped (counted) when full;
                        # unbounded, a telemetry backlog delays acks into spurious timeouts;
                        # 8 ms handed to the UART ahead, so a real-time server ticking every
                        # 2 ms (and late when the machine is busy) keeps the line busy
                        tx_rate=line_rate, tx_capacity=config.tx_capacity, tx_lead=0.008)
        self.mcu = McuLink(config.link, mcu, version=config.version)
        garble = config.host_baud is not None and config.host_baud != config.baud
        self.up = Wire(config.baud, latency=config.latency, error_rate=config.faults,
                       mix=config.fault_mix, rng=random.Random(config.seed * 31 + 2), garble=garble)
        self.down = Wire(config.baud, latency=config.latency, error_rate=config.faults,
                         mix=config.fault_mix, rng=random.Random(config.seed * 31 + 3), garble=garble)
        self._grid = lattice_open(maze)
        self.mouse = MouseState(start_pose(maze))
        self.crashes: list[CrashReport] = []
        unknown = sorted(set(config.sensors) - set(SENSOR_SIDES))
        if unknown:
            raise ValueError(f"unknown sensor direction {unknown[0]!r} (known: {', '.join(SENSOR_SIDES)})")
        self.now = 0.0
        self.resets = 0
        self._next_reset = self._draw_reset(0.0)
        self._polled_at = -1.0

    # ---- the motion model -----------------------------------------------------------------

    def _draw_reset(self, now: float) -> float:
        return now + self.rng.expovariate(1.0 / self.config.resets) if self.config.resets > 0 else math.inf

    def _context(self) -> tuple[str, int, Command | None]:
        """(source, index, next command) of the command McuLink is about to run."""
        mcu = self.mcu
        if mcu.program_pc is not None:
            program = mcu._program_commands
            pc = mcu.program_pc
            nxt = program[pc + 1] if pc + 1 < len(program) else None
            return "program", pc, self._decode(nxt) if nxt else None
        nxt_raw = mcu.buffer[0] if mcu.buffer else None
        # at most once: McuLink advances (and retains) executed before the motion starts
        return "stream", mcu.executed - 1, self._decode(nxt_raw) if nxt_raw else None

    @staticmethod
    def _decode(raw: bytes) -> Command | None:
        try:
            return motion_to_command(decode_command(raw))
        except (OpcodeError, ValueError):
            return None

    def _duration(self, raw: bytes) -> MotionOutcome:
        """McuLink's hook: run one command on the emulated mouse; returns its true seconds, the
        pose it ended in, what its sensors saw there, and whether it hit a wall."""
        source, index, following = self._context()
        if index == 0:       # a fresh stream or a program run starts at the start pose
            self.mouse = MouseState(start_pose(self.maze))
        command = self._decode(raw)
        if command is None:  # BEGIN / EXPLORE: no motion
            return self._outcome(0.0)
        mouse = self.mouse
        model = self.truth.model
        if mouse.crashed:
            return self._crash(source, index, command, mouse.pose, (mouse.pose[0], mouse.pose[1]), 0.0)
        entry = mouse.speed
        exit_ = model.entry_speed(following) if command.op.is_straight else 0.0
        if command.op.is_straight and following is None:
            exit_ = 0.0       # nothing queued after it: the mouse brakes to rest
        diagonal = mouse.pose[2] % 2 == 1
        context = MotionContext(entry, exit_, mouse.previous, diagonal)
        t = self.truth.duration(command, context, driving_s=mouse.driving_s, rng=self._motion_rng)
        walk = command_steps(command, mouse.pose)
        x, y, heading = mouse.pose
        if walk is None:
            return self._crash(source, index, command, mouse.pose, (x, y), 0.0)
        steps, end_heading = walk
        for done, (dx, dy) in enumerate(steps):
            nx, ny = x + dx, y + dy
            inside = 0 <= nx < self._grid.shape[0] and 0 <= ny < self._grid.shape[1]
            if not inside or not self._grid[nx, ny]:
                fraction = done / max(len(steps), 1)
                mouse.pose = (x, y, heading)
                mouse.driving_s += t * fraction
                return self._crash(source, index, command, mouse.pose, (nx, ny), t * fraction)
            x, y = nx, ny
        mouse.pose = (x, y, end_heading)
        mouse.trail.append(mouse.pose)
        mouse.speed = model.exit_speed(command, entry, exit_)
        mouse.previous = command
        mouse.driving_s += t
        return self._outcome(t)

    def _outcome(self, seconds: float, *, crashed: bool = False) -> MotionOutcome:
        """The telemetry fields of the command just run: pose, sensed walls, crash."""
        x, y, heading = self.mouse.pose
        fits = all(0 <= v < POSE_UNKNOWN for v in (x, y))
        present, sensed = self.sensed_walls()
        return MotionOutcome(seconds, x if fits else POSE_UNKNOWN, y if fits else POSE_UNKNOWN,
                             heading % 8 if fits else POSE_UNKNOWN, walls_byte(present, sensed), crashed)

    def _crash(self, source: str, index: int, command: Command, pose: tuple[int, int, int],
               wall: tuple[int, int], seconds: float) -> MotionOutcome:
        """The mouse is against a wall: McuLink sends error(crash) and ends the session."""
        self.mouse.crashed = True
        self.mouse.speed = 0.0
        self.crashes.append(CrashReport(source, index, command, pose, wall, self.now))
        return self._outcome(seconds, crashed=True)

    # ---- the UART and the clock -----------------------------------------------------------

    def from_host(self, data: bytes, now: float) -> None:
        """Bytes the host wrote at ``now``: they cross the up wire."""
        self.up.send(data, now)

    def to_host(self, now: float) -> list[tuple[float, bytes]]:
        """Chunks that reached the host by ``now`` (arrival time, bytes)."""
        self.advance(now)
        return self.down.receive(now)

    def reset(self, now: float, *, cold: bool = False) -> None:
        """A reset now (warm: retained counters and the stored program survive)."""
        self.advance(now)
        self.resets += 1
        self.mouse.speed = 0.0
        self.down.send(self.mcu.reset(now, cold=cold), now)

    def advance(self, now: float) -> None:
        """Run the board up to ``now``: deliver host bytes as they arrive, run commands."""
        while True:
            t = self._next_internal(now)
            if t is None:
                break
            self._step(t)
        self._step(now)

    def _next_internal(self, now: float) -> float | None:
        candidates = [t for t in (self.up.next_arrival(), self._busy_event(), self._rx_event(), self._next_reset,
                                  self.mcu.tx_ready_at)
                      if t is not None and self.now <= t < now]
        return min(candidates) if candidates else None

    def _busy_event(self) -> float | None:
        mcu = self.mcu
        if mcu.program_pc is not None or mcu.buffer:
            return max(mcu.busy_until, self.now)
        return None

    def _rx_event(self) -> float | None:
        """When the RX ring's main loop has parsed what sits in the ring."""
        ring = getattr(self.mcu, "rx", None)
        rate = self.mcu.mcu.rx_rate
        if not ring or not rate:
            return None
        return self.now + max(len(ring) / rate, 1e-6) + 1e-7

    def _step(self, now: float) -> None:
        self.now = max(self.now, now)
        now = self.now
        if now >= self._next_reset:
            self._next_reset = self._draw_reset(now)
            self.resets += 1
            self.mouse.speed = 0.0
            self.down.send(self.mcu.reset(now), now)
        for at, data in self.up.receive(now):
            self.down.send(self.mcu.feed(data, at), at)
        self.down.send(self.mcu.poll(now), now)

    def next_event(self) -> float:
        """When something next happens on the board or the wire (for virtual time)."""
        mcu = self.mcu
        candidates = [self.now + self.config.link.status_interval if mcu.last_status < -1e17
                      else mcu.last_status + self.config.link.status_interval + 1e-7, self._next_reset]
        for t in (self.up.next_arrival(), self.down.next_arrival(), self._busy_event(), self._rx_event(),
                  self.mcu.tx_ready_at):
            if t is not None:
                candidates.append(t)
        if mcu.state == McuState.STREAMING:  # the host-silence timer
            candidates.append(mcu.last_host + self.config.link.host_timeout + 1e-6)
        return max(self.now, min(candidates))

    # ---- what tests and the CLI read ------------------------------------------------------

    @property
    def executed_log(self) -> list[Any]:
        """Every command the mouse ran, in order (survives resets): McuLink's actuator log."""
        return self.mcu.log

    def cell(self) -> tuple[int, int]:
        x, y, _ = self.mouse.pose
        return ((x - 1) // 2, (y - 1) // 2)

    def at_goal(self) -> bool:
        x, y, _ = self.mouse.pose
        return x % 2 == 1 and y % 2 == 1 and self.cell() in self.maze.goals

    def sensed_walls(self) -> tuple[str, str]:
        """(walls seen, directions sensed), ``NESW`` letters: what the mouse's sensors see
        (``EmulatorConfig.sensors``, relative to its heading). Sensors read only at a cell
        centre on an orthogonal heading; elsewhere nothing is sensed."""
        x, y, heading = self.mouse.pose
        if x % 2 == 0 or y % 2 == 0 or heading % 2:
            return "", ""
        cell = self.cell()
        looks = {Heading((heading + SENSOR_SIDES[side]) % 8 // 2) for side in self.config.sensors}
        sensed = [h for h in Heading if h in looks]
        known = self.maze.known()
        return ("".join(h.letter for h in sensed if not known.is_open(cell, h)),
                "".join(h.letter for h in sensed))


def heading_name(eighths: int) -> str:
    return ("N", "NE", "E", "SE", "S", "SW", "W", "NW")[eighths % 8]


def describe_crash(report: CrashReport) -> str:
    x, y, d = report.pose
    where = f"cell ({(x - 1) // 2}, {(y - 1) // 2})" if x % 2 and y % 2 else f"half-cell point ({x}, {y})"
    return (f"crashed into a wall at {where} heading {heading_name(d)} during {report.source} "
            f"command {report.index} ({report.command.text})")

