"""Parameters of the two state machines: :class:`LinkConfig` (both sides: timing, window,
sequence width) and :class:`McuConfig` (what the modelled MCU has room for)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import Callable

from protocol.definitions import CONSTANTS

RESUME = 0x01          # hello.flags bit 0
RUN_UNATTENDED = 0x01  # run.flags bit 0: no host-silence stop for this run
TELEMETRY_CRASHED = 0x01  # telemetry.flags bit 0: the command ended against a wall
POSE_UNKNOWN = 0xFF    # telemetry.x / y / heading when the MCU does not know its pose
WALL_BITS = {"N": 0x01, "E": 0x02, "S": 0x04, "W": 0x08}   # telemetry.walls: a wall there
SENSED_SHIFT = 4       # telemetry.walls bits 4..7: that direction was sensed (N, E, S, W)
_MS = 1000.0


@dataclass(frozen=True, slots=True)
class LinkConfig:
    """Timing and window parameters (seconds); ``seq_bits`` is a parameter so tests reach wrap."""

    seq_bits: int = CONSTANTS["seq_bits"]
    max_window: int = CONSTANTS["max_window"]
    # frames after a gap the MCU holds until the gap is filled (selective repeat; 0: go-back-N)
    reorder_frames: int = CONSTANTS["reorder_frames"]
    stream_batch_max: int = CONSTANTS["stream_batch_max"]
    rto_initial: float = CONSTANTS["rto_initial_ms"] / _MS
    rto_min: float = CONSTANTS["rto_min_ms"] / _MS
    rto_max: float = CONSTANTS["rto_max_ms"] / _MS
    heartbeat_interval: float = CONSTANTS["heartbeat_interval_ms"] / _MS
    status_interval: float = CONSTANTS["status_interval_ms"] / _MS
    host_timeout: float = CONSTANTS["host_timeout_ms"] / _MS
    nak_holdoff: float = CONSTANTS["nak_holdoff_ms"] / _MS
    handshake_attempts: int | None = 20
    # LinkLost after this many heartbeat intervals with no valid frame from the MCU (Klipper: 4)
    link_lost_misses: int = 4
    chunk_size: int = 200
    # an unconfirmed stop is repeated this often, with no backoff (its own timer, not the RTO)
    stop_retry: float = CONSTANTS["stop_retry_ms"] / _MS
    # data timeouts double the RTO at most this many times over (1: no backoff): on a
    # point-to-point line a loss is noise, not congestion, so waiting longer buys nothing
    rto_backoff_max: int = 2
    # host UART pacing: bytes/s the line carries (baud / 10), or None to write frames as soon as
    # the windows allow. With a rate, sequenced frames are written only while at most
    # ``tx_lead`` seconds of bytes wait in the UART, so a stop overtakes all but that.
    tx_rate: float | None = None
    tx_lead: float = 0.003
    # stream frames shrink when the measured loss is high (SPEC.md section 5, frame size)
    adaptive_frames: bool = True
    min_stream_tail: int = 8
    loss_waste: float = 1.0         # frames a loss costs beyond itself (resent or waiting), for sizing
    error_window: int = 20_000     # bytes received over which the byte error rate is measured

    @property
    def seq_mod(self) -> int:
        return 1 << self.seq_bits

    @property
    def reorder_reach(self) -> int:
        """How far ahead of a gap the MCU holds frames: ``reorder_frames``, but never into the
        part of the seq space where a duplicate could hide (at most half the space less the
        window; with 8-bit seqs always ``reorder_frames``, with the tests' 3 and 4 bits 0)."""
        return max(0, min(self.reorder_frames, 16, self.seq_mod // 2 - self.window))

    @property
    def window(self) -> int:
        """Frames in flight: at most half the seq space, so the MCU can tell a duplicate
        (behind) from a frame after a gap (ahead)."""
        return max(1, min(self.max_window, self.seq_mod // 2))




@dataclass(frozen=True, slots=True)
class McuConfig:
    """What the MCU has room for, and how long it takes to run one command."""

    stream_capacity: int = 64
    rx_capacity: int = 512
    program_capacity: int = 4096
    firmware_version: int = 1
    telemetry: bool = True
    # Runs one command on the actuators: its duration in seconds, or a MotionOutcome that also
    # says where the mouse ended, what its sensors saw there, and whether it hit a wall.
    duration: Callable[[bytes], "float | MotionOutcome"] = field(default=lambda raw: 0.0)
    # How fast the main loop takes bytes out of the RX ring (bytes/s of ``now``). None: as fast
    # as they arrive (no ring is modelled). A number: ``feed`` puts bytes into a ring of
    # ``rx_capacity`` bytes (the rest are dropped and counted as an overflow), and the MCU
    # parses ``rx_rate * elapsed`` bytes of it at every ``feed`` and ``poll``.
    rx_rate: float | None = None
    # The UART transmit side. ``tx_rate`` (bytes/s): frames leave no faster than the line
    # carries them, highest priority first (everything else before telemetry); None: all at
    # once (no queue is modelled). ``tx_capacity``: bytes the transmit queue holds; telemetry
    # that does not fit is dropped and counted (status.telemetry_dropped), and a control frame
    # that does not fit evicts queued telemetry. A newer ack or status replaces a queued one.
    tx_rate: float | None = None
    tx_capacity: int = 512
    tx_lead: float = 0.002


@dataclass(frozen=True, slots=True)
class MotionOutcome:
    """What one motion did (``McuConfig.duration`` may return it instead of a float): the
    fields of its telemetry record (SPEC.md section 4, ``telemetry``). ``crashed``: the motion
    hit a wall after ``duration`` seconds, so the MCU stops as SPEC.md section 5 says (crash)."""

    duration: float
    x: int = POSE_UNKNOWN
    y: int = POSE_UNKNOWN
    heading: int = POSE_UNKNOWN
    walls: int = 0
    crashed: bool = False


def walls_byte(present: str, sensed: str) -> int:
    """``telemetry.walls`` from ``NESW`` letters: walls seen, and directions sensed."""
    byte = 0
    for letter in sensed:
        byte |= WALL_BITS[letter] << SENSED_SHIFT
    for letter in present:
        byte |= WALL_BITS[letter] | WALL_BITS[letter] << SENSED_SHIFT
    return byte


def walls_letters(byte: int) -> tuple[str, str]:
    """(walls present, directions sensed) as ``NESW`` letters, from ``telemetry.walls``."""
    present = "".join(k for k, bit in WALL_BITS.items() if byte & bit and byte & bit << SENSED_SHIFT)
    sensed = "".join(k for k, bit in WALL_BITS.items() if byte & bit << SENSED_SHIFT)
    return present, sensed


class McuState(IntEnum):
    """``status.state`` on the wire (messages.toml lists the same values; a test checks)."""

    NO_SESSION = 0   # after a reset, until a hello
    IDLE = 1         # in a session, nothing executing
    STREAMING = 2    # executing (or waiting for) stream commands: host silence stops it
    RUNNING = 3      # running the stored program
    STOPPED = 4      # a stop or host silence ended the session


def seq_distance(a: int, b: int, mod: int) -> int:
    """How far ``b`` is ahead of ``a`` in the sequence space."""
    return (b - a) % mod
