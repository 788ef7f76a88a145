"""A frame-level channel for the link tests: two FIFO queues of whole frames with fault rules."""

from __future__ import annotations

from dataclasses import dataclass, field

from protocol.link import HostLink, McuLink


def split_frames(data: bytes) -> list[bytes]:
    """Wire bytes cut into ``00 body 00`` frames (garbage pieces become pseudo-frames too)."""
    return [b"\x00" + piece + b"\x00" for piece in data.split(b"\x00") if piece]


@dataclass
class Wire:
    host: HostLink
    mcu: McuLink
    now: float = 0.0
    up: list[list] = field(default_factory=list)     # [bytes, displaced?]
    down: list[list] = field(default_factory=list)
    events: list[object] = field(default_factory=list)

    def queue(self, direction: str) -> list[list]:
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

    def settle(self, limit: float = 30.0, dt: float = 0.005, until=None) -> None:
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
