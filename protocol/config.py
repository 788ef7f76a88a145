"""Parameters of the two state machines: :class:`LinkConfig` (both sides: timing, window,
sequence width) and :class:`McuConfig` (what the modelled MCU has room for)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import Callable

from protocol.definitions import CONSTANTS

RESUME = 0x01   # hello.flags bit 0
_MS = 1000.0


@dataclass(frozen=True, slots=True)
class LinkConfig:
    """Timing and window parameters (seconds); ``seq_bits`` is a parameter so tests reach wrap."""

    seq_bits: int = CONSTANTS["seq_bits"]
    max_window: int = CONSTANTS["max_window"]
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

    @property
    def seq_mod(self) -> int:
        return 1 << self.seq_bits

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
    duration: Callable[[bytes], float] = field(default=lambda raw: 0.0)
    # How fast the main loop takes bytes out of the RX ring (bytes/s of ``now``). None: as fast
    # as they arrive (no ring is modelled). A number: ``feed`` puts bytes into a ring of
    # ``rx_capacity`` bytes (the rest are dropped and counted as an overflow), and the MCU
    # parses ``rx_rate * elapsed`` bytes of it at every ``feed`` and ``poll``.
    rx_rate: float | None = None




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
