"""The MCU's half of the link: :class:`McuLink`, the reference model a C99 firmware follows.

A pure state machine like the host's: ``feed(data, now)`` and ``poll(now)`` return the bytes the
MCU puts on the wire. It owns a finite stream buffer it advertises, a program store, the
retained counters that survive a warm reset, and a log of what the actuator really ran
(``log``, for tests). The UART receive ring is modelled at an explicit drain rate
(``McuConfig.rx_rate``; None = the main loop keeps up).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from protocol import messages as M
from protocol.config import RESUME, LinkConfig, McuConfig, McuState, seq_distance as _seq_distance
from protocol.definitions import CONSTANTS, ERROR_CODES, VERSION
from protocol.errors import FrameError, MessageError, OpcodeError
from protocol.frames import Frame, FrameDecoder, crc32, encode_frame
from protocol.opcodes import split_commands

_ERR = ERROR_CODES


_MS = 1000.0


@dataclass(frozen=True, slots=True)
class ActuatorRecord:
    """One command the actuator started: an entry of ``McuLink.log``, the physical world's
    record for tests (it survives resets, unlike anything the MCU reports)."""

    source: str
    index: int
    raw: bytes


class McuLink:
    """The MCU's half: a finite stream buffer it advertises, a program store, retained counters."""

    def __init__(self, link: LinkConfig = LinkConfig(), mcu: McuConfig = McuConfig(), *,
                 version: int = VERSION) -> None:
        self.link = link
        self.mcu = mcu
        self.version = version
        # retained across warm resets (noinit RAM / flash)
        self.boot_count = 0
        self.retained_session = 0
        self.executed = 0
        self.program = b""
        self.program_crc = 0
        # the actuator's log (the physical world, for tests)
        self.log: list[ActuatorRecord] = []
        # RX ring diagnostics, kept across resets for tests: overflow bursts and bytes dropped
        self.rx_overflows = 0
        self.rx_dropped = 0
        self.rx_peak = 0
        self._boot(0.0, cause=0)

    def _boot(self, now: float, cause: int) -> None:
        self.boot_count += 1
        self.cause = cause
        self.session = 0
        self.state = McuState.NO_SESSION
        self.expected = 0
        self.buffer: deque[bytes] = deque()
        self.received = self.executed
        self.staging: tuple[int, int, bytearray] | None = None
        self.last_stop_id = 0
        self.stamp = 0
        self.busy_until = now
        self.program_pc: int | None = None
        self.last_host = now
        self.last_status = -1e18
        self.last_nak = -1e18
        self.reported_executed = self.executed
        self.boot_time = now
        self.decoder = FrameDecoder()
        self.errors: list[int] = []
        self.rx = bytearray()                  # the RX ring's contents, oldest first
        self._rx_gaps: list[int] = []          # offsets in rx where overflowed bytes are missing
        self._rx_clock = now
        self._rx_budget = 0.0

    def reset(self, now: float, *, cold: bool = False) -> bytes:
        """A reset: RAM lost, retained counters kept (cold: those lost too). Returns the notice."""
        if cold:
            self.retained_session = 0
            self.executed = 0
        self._boot(now, cause=0 if cold else 1)
        return self._send(M.ResetNotice(self.boot_count, self.cause, self.executed, self.retained_session))

    # ---- helpers --------------------------------------------------------------------------

    def _send(self, message: M.Message, seq: int = 0) -> bytes:
        return encode_frame(M.to_frame(message, seq=seq, session=self.session))

    def _status(self, now: float) -> bytes:
        self.last_status = now
        self.reported_executed = self.executed
        tick = int((now - self.boot_time) * _MS) & 0xFFFFFFFF
        return self._send(M.Status(self.state, self.expected, self.last_stop_id, self.boot_count,
                                   self.received, self.executed, tick, self.stamp, self.program_crc))

    def _error(self, code: str, ref: int, detail: int = 0) -> bytes:
        self.errors.append(_ERR[code])
        return self._send(M.Error(_ERR[code], ref, detail & 0xFFFFFFFF))

    def _end_session(self, now: float) -> None:
        self.buffer.clear()
        self.received = self.executed
        self.session = 0
        self.state = McuState.STOPPED
        self.program_pc = None
        self.staging = None

    @property
    def free(self) -> int:
        return self.mcu.stream_capacity - len(self.buffer)

    # ---- input ----------------------------------------------------------------------------

    def feed(self, data: bytes, now: float) -> bytes:
        """Bytes arriving from the line at ``now``; returns the MCU's answer bytes."""
        if self.mcu.rx_rate is None:
            return self._parse(data, now) + self.poll(now)
        out = bytearray(self._drain(now))      # what the main loop parsed before these arrived
        room = self.mcu.rx_capacity - len(self.rx)
        self.rx += data[:max(0, room)]
        self.rx_peak = max(self.rx_peak, len(self.rx))
        lost = len(data) - max(0, room)
        if lost > 0:
            # the UART ISR finds the ring full: drop, count, resynchronise at the next delimiter
            self.rx_overflows += 1
            self.rx_dropped += lost
            if not self._rx_gaps or self._rx_gaps[-1] != len(self.rx):
                self._rx_gaps.append(len(self.rx))
            out += self._error("rx_overflow", 0, lost)
        return bytes(out + self.poll(now))

    def _drain(self, now: float) -> bytes:
        """The main loop parses what its rate allows since the last call (gaps end a frame)."""
        assert self.mcu.rx_rate is not None
        budget = self._rx_budget + max(0.0, now - self._rx_clock) * self.mcu.rx_rate
        self._rx_clock = now
        take = min(len(self.rx), int(budget))
        self._rx_budget = budget - take if take < len(self.rx) else 0.0
        if take == 0:
            return b""
        chunk = bytes(self.rx[:take])
        del self.rx[:take]
        pieces, at = [], 0
        while self._rx_gaps and self._rx_gaps[0] <= take:
            gap = self._rx_gaps.pop(0)
            pieces += [chunk[at:gap], b"\x00"]
            at = gap
        pieces.append(chunk[at:])
        self._rx_gaps = [g - take for g in self._rx_gaps]
        return self._parse(b"".join(pieces), now)

    def _parse(self, data: bytes, now: float) -> bytes:
        out = bytearray()
        for item in self.decoder.feed(data):
            if isinstance(item, FrameError):
                if self.session and now - self.last_nak >= self.link.nak_holdoff:
                    self.last_nak = now
                    out += self._send(M.Nak(self.expected, _ERR["bad_frame"]))
                continue
            try:
                message = M.from_frame(item)
            except MessageError as error:
                code = "unknown_message" if isinstance(error, LookupError) else "bad_payload"
                out += self._error(code, item.msg)
                continue
            if message.DIRECTION != "host":
                continue
            out += self._handle(item, message, now)
        return bytes(out)

    def _handle(self, frame: Frame, message: object, now: float) -> bytes:
        if isinstance(message, M.Stop):
            self.last_stop_id = message.stop_id
            self._end_session(now)
            return self._status(now)
        if isinstance(message, M.Hello):
            return self._hello(message, now)
        if isinstance(message, M.Ping):
            if frame.session and frame.session == self.session:
                self.last_host = now
                self.stamp = message.stamp
            return self._status(now)
        if not self.session or frame.session != self.session:
            return self._send(M.Nak(self.expected, _ERR["no_session"]))
        self.last_host = now
        mod = self.link.seq_mod
        if frame.seq != self.expected:
            behind = _seq_distance(frame.seq, self.expected, mod)
            if 0 < behind <= mod // 2:   # a duplicate: the ack must have been lost
                return self._ack()
            if now - self.last_nak < self.link.nak_holdoff:
                return b""
            self.last_nak = now
            return self._send(M.Nak(self.expected, _ERR["out_of_order"]))
        self.expected = (self.expected + 1) % mod
        self.last_nak = -1e18
        reply = self._act(message, now)
        return reply + self._ack()

    def _ack(self) -> bytes:
        self.reported_executed = self.executed
        return self._send(M.Ack(self.expected, self.received, self.executed))

    def _hello(self, hello: object, now: float) -> bytes:
        if hello.version != self.version:  # type: ignore[attr-defined]
            saved, self.session = self.session, 0
            reply = self._identify()
            self.session = saved
            self.errors.append(_ERR["version_mismatch"])
            return reply
        if hello.session != self.session:  # type: ignore[attr-defined]
            if not hello.flags & RESUME:  # type: ignore[attr-defined]
                self.executed = 0
            self.buffer.clear()
            self.received = self.executed   # a running program keeps running
            self.session = hello.session  # type: ignore[attr-defined]
            self.retained_session = self.session
            self.expected = 0
            self.last_nak = -1e18
            self.state = McuState.IDLE
        self.last_host = now
        return self._identify()

    def _identify(self) -> bytes:
        return self._send(M.Identify(self.version, CONSTANTS["protocol_major"], self.session,
                                     self.mcu.firmware_version, self.boot_count, self.mcu.stream_capacity,
                                     self.mcu.rx_capacity, self.mcu.program_capacity,
                                     int(self.link.host_timeout * _MS), self.executed, self.retained_session))

    def _act(self, message: object, now: float) -> bytes:
        ref = message.ID  # type: ignore[attr-defined]
        if isinstance(message, M.Stream):
            try:
                commands = split_commands(message.commands)
            except OpcodeError:
                return self._error("bad_opcode", ref)
            if message.first_index > self.received:
                return self._error("index_gap", ref, message.first_index)
            skip = self.received - message.first_index
            fresh = commands[skip:]
            if len(fresh) > self.free:
                self.errors.append(_ERR["stream_overflow"])
                fresh = fresh[:self.free]
            self.buffer.extend(fresh)
            self.received += len(fresh)
            if self.program_pc is None:
                self.state = McuState.STREAMING
            return b""
        if isinstance(message, M.UploadBegin):
            if message.total_length > self.mcu.program_capacity:
                return self._error("upload_too_large", ref, message.total_length)
            self.staging = (message.total_length, message.crc, bytearray())
            return b""
        if isinstance(message, M.UploadChunk):
            if self.staging is None:
                return self._error("upload_not_begun", ref)
            total, _, data = self.staging
            if message.offset != len(data):
                return self._error("upload_bad_offset", ref, message.offset)
            if len(data) + len(message.data) > total:
                self.staging = None
                return self._error("upload_too_large", ref, len(data) + len(message.data))
            data += message.data
            return b""
        if isinstance(message, M.UploadCommit):
            if self.staging is None:
                if self.program and self.program_crc == message.crc:
                    return self._send(M.ProgramStored(len(self.program), self.program_crc))
                return self._error("upload_not_begun", ref)
            total, crc, data = self.staging
            if len(data) != total:
                return self._error("upload_incomplete", ref, len(data))
            self.staging = None
            if crc32(bytes(data)) != crc or message.crc != crc:
                return self._error("upload_crc_mismatch", ref, crc32(bytes(data)))
            self.program, self.program_crc = bytes(data), crc  # atomic: one assignment
            return self._send(M.ProgramStored(len(self.program), self.program_crc))
        if isinstance(message, M.Run):
            if not self.program or message.program_crc != self.program_crc:
                return self._error("no_program", ref, message.program_crc)
            if self.buffer or self.program_pc is not None:
                return self._error("busy", ref)
            self.program_pc = 0
            self._program_commands = split_commands(self.program)
            self.state = McuState.RUNNING
            return b""
        return b""

    # ---- time -----------------------------------------------------------------------------

    def poll(self, now: float) -> bytes:
        out = bytearray(self._drain(now) if self.mcu.rx_rate is not None else b"")
        if self.state == McuState.STREAMING and now - self.last_host > self.link.host_timeout:
            self._end_session(now)
            out += self._error("host_silent", 0)
            out += self._status(now)
        while now >= self.busy_until:
            if self.program_pc is not None:
                if self.program_pc >= len(self._program_commands):
                    self.program_pc = None
                    self.state = McuState.IDLE
                    continue
                raw = self._program_commands[self.program_pc]
                out += self._run(raw, "program", self.program_pc, now)
                self.program_pc += 1
            elif self.buffer:
                raw = self.buffer.popleft()
                out += self._run(raw, "stream", self.executed, now)
                self.executed += 1
            else:
                break
        if self.session and self.executed - self.reported_executed >= max(1, self.mcu.stream_capacity // 4):
            out += self._ack()   # a window update: credit freed by execution, sent at once
        if now - self.last_status >= self.link.status_interval:
            if self.session == 0 and self.state == McuState.NO_SESSION:
                out += self._send(M.ResetNotice(self.boot_count, self.cause, self.executed, self.retained_session))
            out += self._status(now)
        return bytes(out)

    def _run(self, raw: bytes, source: str, index: int, now: float) -> bytes:
        duration = self.mcu.duration(raw)
        self.log.append(ActuatorRecord(source, index, raw))
        self.busy_until = now + duration
        if not self.mcu.telemetry:
            return b""
        tick = int((now - self.boot_time) * _MS) & 0xFFFFFFFF
        return self._send(M.Telemetry(index & 0xFFFFFFFF, raw[0], 0 if source == "stream" else 1, tick,
                                      int(duration * _MS), 0, 0))
