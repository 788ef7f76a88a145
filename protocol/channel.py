"""A channel model for tests and benchmarks: two UART lines in virtual time, with faults.

Each :class:`Line` is one direction at a baud rate (8N1: 10 bits a byte), with a latency
(e.g. a USB adapter's 16 ms timer) and a byte error rate (each byte independently gets one
random bit flipped). :class:`Simulation` drives a HostLink and an McuLink over two lines with a
seeded RNG and a poll period, all in virtual time, so a run is exact and repeatable.
"""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass, field
from typing import Any


@dataclass(slots=True)
class Line:
    """One direction of a UART: bytes leave no faster than the baud rate allows."""

    baud: int = 115200
    latency: float = 0.0
    byte_error_rate: float = 0.0
    rng: random.Random = field(default_factory=lambda: random.Random(0))
    _busy_until: float = 0.0
    _queue: list[tuple[float, int, bytes]] = field(default_factory=list)
    _count: int = 0
    bytes_sent: int = 0
    bytes_corrupted: int = 0

    @property
    def byte_time(self) -> float:
        return 10.0 / self.baud

    def send(self, data: bytes, now: float) -> None:
        if not data:
            return
        start = max(now, self._busy_until)
        self._busy_until = start + len(data) * self.byte_time
        self.bytes_sent += len(data)
        if self.byte_error_rate:
            data = self._corrupt(data)
        self._count += 1
        heapq.heappush(self._queue, (self._busy_until + self.latency, self._count, data))

    def _corrupt(self, data: bytes) -> bytes:
        rng, p = self.rng, self.byte_error_rate
        out = bytearray(data)
        # geometric skipping: as fast as drawing once per corrupted byte
        i = int(rng.expovariate(p)) if p < 1 else 0
        while i < len(out):
            out[i] ^= 1 << rng.randrange(8)
            self.bytes_corrupted += 1
            i += 1 + (int(rng.expovariate(p)) if p < 1 else 0)
        return bytes(out)

    def next_arrival(self) -> float | None:
        return self._queue[0][0] if self._queue else None

    def receive(self, now: float) -> bytes:
        out = bytearray()
        while self._queue and self._queue[0][0] <= now:
            out += heapq.heappop(self._queue)[2]
        return bytes(out)

    @property
    def idle_at(self) -> float:
        return self._busy_until


@dataclass(slots=True)
class Simulation:
    """A host and an MCU joined by two lines; ``run_until`` advances virtual time."""

    host: Any
    mcu: Any
    up: Line          # host -> MCU
    down: Line        # MCU -> host
    poll_period: float = 0.001
    now: float = 0.0
    events: list[object] = field(default_factory=list)
    keep_events: bool = True

    def run_until(self, t_end: float, *, stop_when: Any = None) -> None:
        next_poll = self.now
        while self.now < t_end:
            candidates = [next_poll, t_end]
            for line in (self.up, self.down):
                arrival = line.next_arrival()
                if arrival is not None:
                    candidates.append(arrival)
            self.now = max(self.now, min(candidates))
            data = self.up.receive(self.now)
            if data:
                self.down.send(self.mcu.feed(data, self.now), self.now)
            data = self.down.receive(self.now)
            if data:
                out, events = self.host.feed(data, self.now)
                self._note(events)
                self.up.send(out, self.now)
            if self.now >= next_poll:
                out, events = self.host.poll(self.now)
                self._note(events)
                self.up.send(out, self.now)
                self.down.send(self.mcu.poll(self.now), self.now)
                next_poll = self.now + self.poll_period
            if stop_when is not None and stop_when(self):
                return

    def _note(self, events: list[object]) -> None:
        if self.keep_events and events:
            self.events.extend(events)
