"""The MCU's half of the link: :class:`McuLink`, the reference model a C99 firmware follows.

A pure state machine like the host's: ``feed(data, now)`` and ``poll(now)`` return the bytes the
MCU puts on the wire. It owns a finite stream buffer it advertises, a program store, a retained
block that survives a warm reset (validated by a magic and a CRC), and a log of what the
actuator really started (``log``, for tests). The UART receive ring is modelled at an explicit
drain rate (``McuConfig.rx_rate``; None = the main loop keeps up) and the transmit side as a
bounded priority queue (``McuConfig.tx_rate``, ``tx_capacity``; None = unpaced).
"""

from __future__ import annotations

import struct
from collections import deque
from dataclasses import dataclass

from protocol import messages as M
from protocol.config import (RESUME, RUN_UNATTENDED, TELEMETRY_CRASHED, LinkConfig, McuConfig, McuState,
                             MotionOutcome, seq_distance)
from protocol.definitions import CONSTANTS, ERROR_CODES, VERSION
from protocol.errors import FrameError, MessageError, OpcodeError
from protocol.frames import Frame, FrameDecoder, crc32, encode_frame
from protocol.opcodes import first_invalid_command, split_commands

_ERR = ERROR_CODES
_MS = 1000.0
#: The retained block (SPEC.md section 3): magic, boot_count, executed, retained_session, then
#: the CRC-32 of those 13 bytes. Little-endian, 17 bytes.
RETAINED = struct.Struct("<IIIB")
RETAINED_MAGIC = CONSTANTS["retained_magic"]
_UPLOADS = (M.UploadBegin, M.UploadChunk, M.UploadCommit)


@dataclass(frozen=True, slots=True)
class ActuatorRecord:
    """One command the actuator started: an entry of ``McuLink.log``, the physical world's
    record for tests (it survives resets, unlike anything the MCU reports)."""

    source: str
    index: int
    raw: bytes


def retained_image(boot_count: int, executed: int, session: int) -> bytes:
    """The retained block's bytes: the fields and their CRC-32."""
    body = RETAINED.pack(RETAINED_MAGIC, boot_count & 0xFFFFFFFF, executed & 0xFFFFFFFF, session)
    return body + struct.pack("<I", crc32(body))


def read_retained(image: bytes) -> tuple[int, int, int] | None:
    """``(boot_count, executed, session)`` from a retained block, or None when its magic or CRC
    is wrong (power loss, or RAM the reset did not keep)."""
    if len(image) != RETAINED.size + 4:
        return None
    body = image[:RETAINED.size]
    magic, boot_count, executed, session = RETAINED.unpack(body)
    if magic != RETAINED_MAGIC or struct.unpack_from("<I", image, RETAINED.size)[0] != crc32(body):
        return None
    return boot_count, executed, session


class McuLink:
    """The MCU's half: a finite stream buffer it advertises, a program store, retained counters."""

    def __init__(self, link: LinkConfig = LinkConfig(), mcu: McuConfig = McuConfig(), *,
                 version: int = VERSION) -> None:
        self.link = link
        self.mcu = mcu
        self.version = version
        # retained across warm resets (noinit RAM): mirrored in retained_image after each change
        self.boot_count = 0
        self.retained_session = 0
        self.executed = 0
        self.retained = bytearray()            # the noinit RAM itself; tests may corrupt it
        self.program = b""                     # the program store (flash): kept across resets
        self.program_crc = 0
        # the actuator's log (the physical world, for tests)
        self.log: list[ActuatorRecord] = []
        # RX ring diagnostics, kept across resets for tests: overflow bursts and bytes dropped
        self.rx_overflows = 0
        self.crashes = 0                       # motions that ended against a wall
        self.rx_dropped = 0
        self.rx_peak = 0
        self.tx_peak = 0
        self.control_dropped = 0               # control frames the full TX queue could not take
        self._boot(0.0, cause=0)

    def _boot(self, now: float, cause: int) -> None:
        retained = read_retained(bytes(self.retained))
        if retained is None:                   # first power-on, or the block did not survive
            retained = (0, 0, 0)
        self.boot_count, self.executed, self.retained_session = retained
        self.boot_count += 1
        self._retain()
        self.counted_for = self.retained_session   # identify.retained_session (see _hello)
        self.cause = cause
        self.session = 0
        self.state = McuState.NO_SESSION
        self.expected = 0
        self.held: dict[int, M.Message] = {}   # seq -> frame that arrived ahead of a gap
        self.buffer: deque[bytes] = deque()
        self.received = self.executed
        self.staging: tuple[int, int, bytearray] | None = None
        self.last_stop_id = 0
        self.stamp = 0
        self.busy_until = now
        self.program_pc: int | None = None
        self._program_commands: list[bytes] = []
        self.run_attended = False              # the running program stops on host silence
        self.last_host = now
        self.last_status = -1e18
        self.last_nak = -1e18
        self.reported_executed = self.executed
        self.boot_time = now
        self.decoder = FrameDecoder()
        self.errors: list[int] = []
        self.telemetry_dropped = 0
        self.rx = bytearray()                  # the RX ring's contents, oldest first
        self._rx_gaps: list[int] = []          # offsets in rx where overflowed bytes are missing
        self._rx_clock = now
        self._rx_budget = 0.0
        self._tx_control: deque[tuple[int, bytes]] = deque()   # (message id, wire bytes)
        self._tx_telemetry: deque[bytes] = deque()
        self._tx_free_at = now

    def _retain(self) -> None:
        self.retained[:] = retained_image(self.boot_count, self.executed, self.retained_session)

    def reset(self, now: float, *, cold: bool = False) -> bytes:
        """A reset: RAM lost, the retained block kept (cold: that lost too) and validated.
        Returns the reset notice (sent at once, ahead of anything queued before the reset)."""
        if cold:
            self.retained.clear()
        self._boot(now, cause=0 if cold else 1)
        self._queue(M.ResetNotice(self.boot_count, self.cause, self.executed, self.retained_session))
        return self._flush(now)

    # ---- output: a bounded transmit queue, control frames before telemetry ------------------

    def _queue(self, message: M.Message) -> None:
        wire = encode_frame(M.to_frame(message, session=self.session))
        if isinstance(message, M.Telemetry):
            if self._tx_bytes() + len(wire) > self.mcu.tx_capacity:
                self.telemetry_dropped += 1
                return
            self._tx_telemetry.append(wire)
            return
        if isinstance(message, (M.Ack, M.Status)):   # the newest one says everything
            self._tx_control = deque(item for item in self._tx_control if item[0] != message.ID)
        while self._tx_telemetry and self._tx_bytes() + len(wire) > self.mcu.tx_capacity:
            self._tx_telemetry.pop()
            self.telemetry_dropped += 1
        if self._tx_bytes() + len(wire) > self.mcu.tx_capacity:
            self.control_dropped += 1
            return
        self._tx_control.append((message.ID, wire))

    def _tx_bytes(self) -> int:
        return sum(len(w) for _, w in self._tx_control) + sum(len(w) for w in self._tx_telemetry)

    def _flush(self, now: float) -> bytes:
        """What the UART takes now: everything when unpaced, else frames while at most
        ``tx_lead`` seconds of bytes wait for the line (the UART's DMA or FIFO)."""
        self.tx_peak = max(self.tx_peak, self._tx_bytes())
        out = bytearray()
        rate = self.mcu.tx_rate
        while self._tx_control or self._tx_telemetry:
            if rate is not None and self._tx_free_at - now > self.mcu.tx_lead:
                break
            wire = self._tx_control.popleft()[1] if self._tx_control else self._tx_telemetry.popleft()
            out += wire
            if rate is not None:
                self._tx_free_at = max(self._tx_free_at, now) + len(wire) / rate
        return bytes(out)

    @property
    def tx_queued(self) -> int:
        """Bytes waiting in the transmit queue."""
        return self._tx_bytes()

    @property
    def tx_ready_at(self) -> float | None:
        """When the UART next takes a queued frame (None: nothing queued, or unpaced): a
        caller that runs the MCU on events polls it then."""
        if self.mcu.tx_rate is None or not (self._tx_control or self._tx_telemetry):
            return None
        return self._tx_free_at - self.mcu.tx_lead + 1e-9

    def _status(self, now: float) -> None:
        self.last_status = now
        self.reported_executed = self.executed
        tick = int((now - self.boot_time) * _MS) & 0xFFFFFFFF
        self._queue(M.Status(int(self.state), self.expected, self.last_stop_id, self.boot_count,
                             self.received, self.executed, tick, self.stamp, self.program_crc,
                             self.telemetry_dropped & 0xFFFFFFFF))

    def _error(self, code: str, ref: int, detail: int = 0) -> None:
        self.errors.append(_ERR[code])
        self._queue(M.Error(_ERR[code], ref, detail & 0xFFFFFFFF))

    def _held_mask(self) -> int:
        mod = self.link.seq_mod
        return sum(1 << (seq_distance(self.expected, seq, mod) - 1) for seq in self.held) & 0xFFFF

    def _ack(self) -> None:
        self.reported_executed = self.executed
        self._queue(M.Ack(self.expected, self.received, self.executed, self._held_mask()))

    def _nak(self, code: str) -> None:
        self._queue(M.Nak(self.expected, _ERR[code], self._held_mask()))

    def _end_session(self) -> None:
        self.held.clear()
        self.buffer.clear()
        self.received = self.executed
        self.session = 0
        self.state = McuState.STOPPED
        self.program_pc = None
        self.staging = None

    @property
    def free(self) -> int:
        """Free slots in the stream buffer."""
        return self.mcu.stream_capacity - len(self.buffer)

    def executing(self, now: float) -> bool:
        """A motion is in progress, or a program runs, or stream commands wait."""
        return now < self.busy_until or self.program_pc is not None or bool(self.buffer)

    # ---- input ----------------------------------------------------------------------------

    def feed(self, data: bytes, now: float) -> bytes:
        """Bytes arriving from the line at ``now``; returns the bytes the MCU sends now."""
        if self.mcu.rx_rate is None:
            self._parse(data, now)
            return self.poll(now)
        self._drain(now)                       # what the main loop parsed before these arrived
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
            self._error("rx_overflow", 0, lost)
        return self.poll(now)

    def _drain(self, now: float) -> None:
        """The main loop parses what its rate allows since the last call (gaps end a frame)."""
        assert self.mcu.rx_rate is not None
        budget = self._rx_budget + max(0.0, now - self._rx_clock) * self.mcu.rx_rate
        self._rx_clock = now
        take = min(len(self.rx), int(budget))
        self._rx_budget = budget - take if take < len(self.rx) else 0.0
        if take == 0:
            return
        chunk = bytes(self.rx[:take])
        del self.rx[:take]
        pieces, at = [], 0
        while self._rx_gaps and self._rx_gaps[0] <= take:
            gap = self._rx_gaps.pop(0)
            pieces += [chunk[at:gap], b"\x00"]
            at = gap
        pieces.append(chunk[at:])
        self._rx_gaps = [g - take for g in self._rx_gaps]
        self._parse(b"".join(pieces), now)

    def _parse(self, data: bytes, now: float) -> None:
        for item in self.decoder.feed(data):
            if isinstance(item, FrameError):
                if self.session and now - self.last_nak >= self.link.nak_holdoff:
                    self.last_nak = now
                    self._nak("bad_frame")
                continue
            try:
                message = M.from_frame(item)
            except MessageError as error:
                self._error("unknown_message" if isinstance(error, LookupError) else "bad_payload", item.msg)
                continue
            if message.DIRECTION == "host":   # an MCU -> host message here is ignored
                self._handle(item, message, now)

    def _handle(self, frame: Frame, message: M.Message, now: float) -> None:
        if isinstance(message, M.Stop):       # any session, even none: stopping is always safe
            self.last_stop_id = message.stop_id
            self._end_session()
            self._status(now)
            return
        if isinstance(message, M.Hello):
            self._hello(message, now)
            return
        if isinstance(message, M.Ping):
            self.stamp = message.stamp         # recorded from any session: it proves bytes read
            if frame.session and frame.session == self.session:
                self.last_host = now
            self._status(now)
            return
        if not self.session or frame.session != self.session:
            self._nak("no_session")
            return
        self.last_host = now
        mod = self.link.seq_mod
        if frame.seq != self.expected:
            behind = seq_distance(frame.seq, self.expected, mod)
            if 0 < behind <= mod // 2:   # a duplicate: the ack must have been lost
                self._ack()
                return
            ahead = mod - behind          # 1 .. : frames before it were lost
            newly_held = ahead <= self.link.reorder_reach and frame.seq not in self.held
            if newly_held:
                self.held[frame.seq] = message       # kept until the gap is filled
            if now - self.last_nak < self.link.nak_holdoff:
                if newly_held:
                    self._ack()           # no new nak yet, but tell the host what it need not resend
                return
            self.last_nak = now
            self._nak("out_of_order")
            return
        self.last_nak = -1e18                  # an in-order frame ends the error burst
        while True:                            # this frame, then any held ones it releases
            self.expected = (self.expected + 1) % mod
            self._act(message, now)
            if self.expected not in self.held:
                break
            message = self.held.pop(self.expected)
        self._rebase_held()
        self._ack()

    def _rebase_held(self) -> None:
        """Drop held frames no longer ahead of ``expected`` within reach (none should be)."""
        mod, reach = self.link.seq_mod, self.link.reorder_reach
        for seq in [s for s in self.held if not 1 <= seq_distance(self.expected, s, mod) <= reach]:
            del self.held[seq]

    def _hello(self, hello: M.Hello, now: float) -> None:
        if hello.version != self.version or hello.protocol_major != CONSTANTS["protocol_major"]:
            saved, self.session = self.session, 0
            self._identify()
            self.session = saved
            self.errors.append(_ERR["version_mismatch"])
            return
        if hello.session == 0:                 # not a session id: refused like a mismatch
            saved, self.session = self.session, 0
            self._identify()
            self.session = saved
            return
        if hello.session != self.session:
            # identify names the session the executed count belongs to: with RESUME the one
            # retained before this hello (0 after a cold boot: the host must not guess), else
            # the new session, whose stream starts at 0
            if hello.flags & RESUME:
                self.counted_for = self.retained_session
            else:
                self.executed = 0
                self.counted_for = hello.session
            self.buffer.clear()
            self.held.clear()
            self.received = self.executed   # a running program keeps running
            self.session = hello.session
            self.retained_session = self.session
            self._retain()
            self.expected = 0
            self.last_nak = -1e18
            self.state = McuState.RUNNING if self.program_pc is not None else McuState.IDLE
        self.last_host = now
        self._identify()

    def _identify(self) -> None:
        self.reported_executed = self.executed   # identify reports executed: window acks count from it
        self._queue(M.Identify(self.version, CONSTANTS["protocol_major"], self.session,
                               self.mcu.firmware_version, self.boot_count, self.mcu.stream_capacity,
                               self.mcu.rx_capacity, self.mcu.program_capacity,
                               int(self.link.host_timeout * _MS), self.executed, self.counted_for))

    def _act(self, message: M.Message, now: float) -> None:
        ref = message.ID
        if isinstance(message, M.Stream):
            self._stream(message, ref)
            return
        if isinstance(message, _UPLOADS) and self.executing(now):
            # single-bank flash: an erase or write stalls code fetch, stop handling with it
            self._error("busy", ref)
            return
        if isinstance(message, M.UploadBegin):
            if message.total_length > self.mcu.program_capacity:
                self._error("upload_too_large", ref, message.total_length)
                return
            self.staging = (message.total_length, message.crc, bytearray())
        elif isinstance(message, M.UploadChunk):
            if self.staging is None:
                self._error("upload_not_begun", ref)
                return
            total, _, data = self.staging
            if message.offset != len(data):
                self._error("upload_bad_offset", ref, message.offset)
            elif len(data) + len(message.data) > total:
                self.staging = None
                self._error("upload_too_large", ref, len(data) + len(message.data))
            else:
                data += message.data
        elif isinstance(message, M.UploadCommit):
            self._commit(message, ref)
        elif isinstance(message, M.Run):
            if not self.program or message.program_crc != self.program_crc:
                self._error("no_program", ref, message.program_crc)
            elif self.executing(now):
                self._error("busy", ref)
            else:
                self.program_pc = 0
                self._program_commands = split_commands(self.program)
                self.run_attended = not message.flags & RUN_UNATTENDED
                self.state = McuState.RUNNING

    def _stream(self, message: M.Stream, ref: int) -> None:
        try:
            commands = split_commands(message.commands)
        except OpcodeError:
            self._error("bad_opcode", ref)
            return
        if len(commands) > self.link.stream_batch_max:
            self._error("bad_payload", ref, len(commands))
            return
        if message.first_index > self.received:
            self._error("index_gap", ref, message.first_index)
            return
        fresh = commands[self.received - message.first_index:]
        if len(fresh) > self.free:
            self._error("stream_overflow", ref, len(fresh) - self.free)
            fresh = fresh[:self.free]
        self.buffer.extend(fresh)
        self.received += len(fresh)
        if self.program_pc is None:
            self.state = McuState.STREAMING

    def _commit(self, message: M.UploadCommit, ref: int) -> None:
        if self.staging is None:
            if self.program and self.program_crc == message.crc:
                self._queue(M.ProgramStored(len(self.program), self.program_crc))
            else:
                self._error("upload_not_begun", ref)
            return
        total, crc, data = self.staging
        if len(data) != total:
            self._error("upload_incomplete", ref, len(data))
            return
        self.staging = None
        if crc32(bytes(data)) != crc or message.crc != crc:
            self._error("upload_crc_mismatch", ref, crc32(bytes(data)))
            return
        invalid = first_invalid_command(bytes(data))
        if invalid is not None:   # a stored program is always runnable (SPEC.md section 5)
            self._error("bad_opcode", ref, invalid)
            return
        self.program, self.program_crc = bytes(data), crc  # atomic: one assignment
        self._queue(M.ProgramStored(len(self.program), self.program_crc))

    # ---- time -----------------------------------------------------------------------------

    def poll(self, now: float) -> bytes:
        """Advance to ``now``: parse the RX ring, run commands, send what is due."""
        if self.mcu.rx_rate is not None:
            self._drain(now)
        silent = now - self.last_host > self.link.host_timeout
        if silent and (self.state is McuState.STREAMING
                       or (self.state is McuState.RUNNING and self.run_attended)):
            self._end_session()
            self._error("host_silent", 0)
            self._status(now)
        while now >= self.busy_until:
            if self.program_pc is not None:
                if self.program_pc >= len(self._program_commands):
                    self.program_pc = None
                    self.state = McuState.IDLE if self.session else McuState.STOPPED
                    continue
                raw = self._program_commands[self.program_pc]
                self._start(raw, "program", self.program_pc, now)
                if self.program_pc is not None:        # None: it crashed, the run ended
                    self.program_pc += 1
            elif self.buffer:
                raw = self.buffer.popleft()
                # at most once: executed advances (and is retained) before the motion starts
                self.executed += 1
                self._retain()
                self._start(raw, "stream", self.executed - 1, now)
            else:
                break
        freed = self.executed - self.reported_executed
        if self.session and (freed >= max(1, self.mcu.stream_capacity // 4) or (freed and not self.buffer)):
            self._ack()   # a window update: a quarter of the buffer freed, or all of it
        if now - self.last_status >= self.link.status_interval:
            if self.session == 0 and self.state is McuState.NO_SESSION:
                self._queue(M.ResetNotice(self.boot_count, self.cause, self.executed, self.retained_session))
            self._status(now)
        return self._flush(now)

    def _start(self, raw: bytes, source: str, index: int, now: float) -> None:
        result = self.mcu.duration(raw)
        outcome = result if isinstance(result, MotionOutcome) else MotionOutcome(float(result))
        self.log.append(ActuatorRecord(source, index, raw))
        self.busy_until = now + outcome.duration
        if self.mcu.telemetry:
            tick = int((now - self.boot_time) * _MS) & 0xFFFFFFFF
            self._queue(M.Telemetry(index & 0xFFFFFFFF, raw[0], 0 if source == "stream" else 1, tick,
                                    int(outcome.duration * _MS), 0, 0, outcome.x, outcome.y,
                                    outcome.heading, outcome.walls,
                                    TELEMETRY_CRASHED if outcome.crashed else 0))
        if outcome.crashed:
            self._crash(source, index, now)

    def _crash(self, source: str, index: int, now: float) -> None:
        """SPEC.md section 5, crash: the mouse is against a wall. error(crash) goes out in the
        session it happened in, then the session ends as for a stop (stream buffer flushed,
        program ended, state stopped, last_stop_id unchanged) and a status says so."""
        self.crashes += 1
        self._error("crash", M.Stream.ID if source == "stream" else M.Run.ID, index)
        self._end_session()
        self._status(now)
