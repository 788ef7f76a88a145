"""Test doubles for the link, shared by the tests and the benchmark: channels in virtual time.

* :class:`Line` is one direction of a UART at a baud rate (8N1: 10 bits a byte), with a latency
  (e.g. a USB adapter's 16 ms timer) and a byte error rate: each byte independently is hit
  with that probability, and a hit is a flipped bit, a dropped byte or an inserted random byte
  in the proportions of ``fault_mix``. :class:`Simulation` drives a HostLink and an McuLink
  over two lines with seeded RNGs and a poll period, so a run is exact and repeatable.
* :class:`Wire` is a frame-level channel for directed and stateful tests: two FIFO queues of
  whole frames that a test delivers, drops, duplicates, reorders or corrupts one by one.

Nothing here is used by the link itself.
"""

from __future__ import annotations

import heapq
import random
from dataclasses import dataclass, field
from typing import Any, Callable

from protocol.events import Event
from protocol.host import HostLink
from protocol.mcu import McuLink


@dataclass(slots=True)
class Line:
    """One direction of a UART: bytes leave no faster than the baud rate allows."""

    baud: int = 115200
    latency: float = 0.0
    byte_error_rate: float = 0.0
    rng: random.Random = field(default_factory=lambda: random.Random(0))
    # shares of bit flips, dropped bytes and inserted bytes among the faulty bytes
    fault_mix: tuple[float, float, float] = (1.0, 0.0, 0.0)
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
        flip, drop, _ = self.fault_mix
        total = sum(self.fault_mix)
        out = bytearray()
        at = 0
        # geometric skipping: as fast as drawing once per corrupted byte
        i = int(rng.expovariate(p)) if p < 1 else 0
        while i < len(data):
            out += data[at:i]
            self.bytes_corrupted += 1
            kind = rng.random() * total
            if kind < flip:
                out.append(data[i] ^ (1 << rng.randrange(8)))
            elif kind >= flip + drop:
                out += bytes((rng.randrange(256), data[i]))
            at = i + 1
            i += 1 + (int(rng.expovariate(p)) if p < 1 else 0)
        out += data[at:]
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

    host: HostLink
    mcu: McuLink
    up: Line          # host -> MCU
    down: Line        # MCU -> host
    poll_period: float = 0.001
    now: float = 0.0
    events: list[Event] = field(default_factory=list)
    keep_events: bool = True
    on_events: Callable[[list[Event], float], None] | None = None

    def run_until(self, t_end: float, *, stop_when: Callable[["Simulation"], bool] | None = None) -> None:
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

    def _note(self, events: list[Event]) -> None:
        if events and self.on_events is not None:
            self.on_events(events, self.now)
        if self.keep_events and events:
            self.events.extend(events)



def split_frames(data: bytes) -> list[bytes]:
    """Wire bytes cut into ``00 body 00`` frames (garbage pieces become pseudo-frames too)."""
    return [b"\x00" + piece + b"\x00" for piece in data.split(b"\x00") if piece]


@dataclass
class Wire:
    """Two FIFO queues of whole frames between a host and an MCU; the test moves them."""

    host: HostLink
    mcu: McuLink
    now: float = 0.0
    up: list[list[Any]] = field(default_factory=list)     # [bytes, displaced?]
    down: list[list[Any]] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)

    def queue(self, direction: str) -> list[list[Any]]:
        return self.up if direction == "up" else self.down

    def _push(self, direction: str, data: bytes) -> None:
        self.queue(direction).extend([f, False] for f in split_frames(data))

    def tick(self, dt: float = 0.0) -> None:
        self.now += dt
        out, events = self.host.poll(self.now)
        self.events += events
        self._push("up", out)
        self._push("down", self.mcu.poll(self.now))

    def deliver(self, direction: str, count: int = 1) -> None:
        q = self.queue(direction)
        for _ in range(min(count, len(q))):
            data = q.pop(0)[0]
            if direction == "up":
                self._push("down", self.mcu.feed(data, self.now))
            else:
                out, events = self.host.feed(data, self.now)
                self.events += events
                self._push("up", out)

    def drop(self, direction: str) -> bytes | None:
        q = self.queue(direction)
        return q.pop(0)[0] if q else None

    def settle(self, limit: float = 30.0, dt: float = 0.005, until: Callable[[], bool] | None = None) -> None:
        """Run a perfect channel until both queues are empty and ``until()`` holds."""
        end = self.now + limit
        while self.now < end:
            self.tick(dt)
            while self.up or self.down:
                self.deliver("up", len(self.up))
                self.deliver("down", len(self.down))
            if until is None or until():
                if until is not None:
                    return
        if until is not None:
            raise AssertionError(f"did not settle within {limit} s of virtual time")

    def stream_log(self) -> list[tuple[int, bytes]]:
        return [(e.index, e.raw) for e in self.mcu.log if e.source == "stream"]
