"""Reliable delivery as two pure state machines: :class:`HostLink` and :class:`McuLink`.

No threads, sockets or clocks: every call takes ``now`` (seconds, any monotonic origin) and
returns the bytes to put on the wire and the events that happened. The emulator wraps
``McuLink``; a C99 firmware implements the same rules from SPEC.md.

The rules, in short (SPEC.md has them in full):

* Sequenced messages (stream, upload, run) carry ``seq`` mod 2**seq_bits and the session; the
  MCU takes only the next expected seq (go-back-N), re-acks duplicates without acting on them,
  and naks once per error burst. Acks are cumulative (``ack_seq`` = next expected).
* The host retransmits everything in flight after ``srtt + 4*rttvar`` (bounded, doubled on
  each timeout) or from the seq a nak names. The window is bounded by the seq space, by the
  MCU's receive buffer in bytes and by its stream buffer in commands: the host never has more
  commands outstanding than ``stream_capacity - (sent - executed)`` allows, counted from the
  MCU's *executed* index, so the stream buffer cannot overflow even when acks are lost.
* A command is done when the MCU reports it executed (ack, status, identify), not when acked.
  The MCU repeats ack_seq and executed in a status frame every ``status_interval``.
* Stream commands have absolute indices; the MCU skips indices it already holds, so a stale
  or repeated batch never runs anything twice. The executed index survives a warm reset
  (retained RAM), so after a reset the host reconnects with RESUME and resends from there.
* Stop is unsequenced and handled at once; it flushes the stream buffer and ends the session.
  In stream mode the MCU stops the same way when the host is silent for ``host_timeout``.
* The MCU's UART receive buffer is a ring of ``rx_capacity`` bytes. The model drains it at an
  explicit rate against the injected clock (``McuConfig.rx_rate`` bytes/s, parsed at every
  ``feed``/``poll``; None = the main loop keeps up, no ring); bytes beyond it are dropped and
  counted (``rx_overflows``, ``rx_dropped``). The host counts every byte it sends until a reply
  proves it consumed (``HostLink.rx_outstanding``), so a well-behaved host cannot overflow it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Iterable

from protocol import messages as M
from protocol.definitions import CONSTANTS, ERROR_CODES, STATES, VERSION
from protocol.errors import (FrameError, MessageError, OpcodeError, ProtocolTimeoutError,
                             ResumeError, VersionMismatchError)
from protocol.frames import MAX_PAYLOAD, Frame, FrameDecoder, crc32, encode_frame
from protocol.opcodes import Motion, encode_motion, split_commands

RESUME = 0x01
_UPLOAD_PARTS = (M.UploadBegin, M.UploadChunk, M.UploadCommit)
_ERR = ERROR_CODES
_ERR_NAME = {v: k for k, v in ERROR_CODES.items()}
_STATE = STATES
_MS = 1000.0
# room kept free in the MCU's RX ring for unsequenced frames: a stop, a hello and two pings
_FRAME_OVERHEAD = 11   # header 4, CRC 4, one COBS code byte (bodies under 254 bytes), two delimiters
_CONTROL_RESERVE = sum(len(encode_frame(M.to_frame(m, session=255))) for m in (
    M.Stop(255), M.Hello(VERSION, 255, 255, 255), M.Ping(0xFFFFFFFF), M.Ping(0xFFFFFFFF)))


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


# ---- events the host reports --------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Connected:
    identify: object
    resumed: bool


@dataclass(frozen=True, slots=True)
class Executed:
    """Stream commands ``first .. end - 1`` ran (the MCU said so)."""

    first: int
    end: int


@dataclass(frozen=True, slots=True)
class TelemetryReceived:
    telemetry: object


@dataclass(frozen=True, slots=True)
class McuReset:
    boot_count: int


@dataclass(frozen=True, slots=True)
class SessionLost:
    """The MCU ended the session without a reset (e.g. it stopped because the host was silent)."""

    reason: str


@dataclass(frozen=True, slots=True)
class Stopped:
    stop_id: int
    executed: int
    discarded: int


@dataclass(frozen=True, slots=True)
class ProgramStored:
    length: int
    crc: int


@dataclass(frozen=True, slots=True)
class LinkLost:
    """Nothing valid has come from the MCU for ``silent_for`` seconds (``link_lost_misses``
    heartbeat intervals). The host keeps trying; LinkRestored follows when frames come back."""

    silent_for: float


@dataclass(frozen=True, slots=True)
class LinkRestored:
    """Valid frames arrive again after LinkLost; reset or resume handling carries on from here."""

    silent_for: float


@dataclass(frozen=True, slots=True)
class RunStarted:
    """The MCU reported the program of run request ``request`` running."""

    request: int
    program_crc: int


@dataclass(frozen=True, slots=True)
class RunFinished:
    request: int
    program_crc: int


@dataclass(frozen=True, slots=True)
class RunLost:
    """Run request ``request`` will not complete and the host will not send it again: the MCU
    reset (``stage`` "acked": accepted but not seen running; "running": stopped part way), or
    the session changed before its ack ("unacked": it may or may not have started). Whether to
    run again is the application's call: a mouse that rebooted mid-run never restarts by itself."""

    request: int
    program_crc: int
    stage: str
    reason: str


@dataclass(frozen=True, slots=True)
class RunFailed:
    """The MCU refused run request ``request`` (``error``: no_program, busy ...)."""

    request: int
    program_crc: int
    error: str


@dataclass(slots=True)
class _Run:
    request: int
    program_crc: int
    started: bool = False


@dataclass(frozen=True, slots=True)
class UploadRestarted:
    """An unfinished upload died with the session (reset, lost session): the host is sending it
    again from ``upload_begin``. The MCU's stored program is unchanged until the new commit."""

    length: int
    crc: int
    reason: str


@dataclass(frozen=True, slots=True)
class McuError:
    code: int
    name: str
    ref_msg: int
    detail: int


@dataclass(slots=True)
class _InFlight:
    seq: int
    message: object
    wire: bytes
    sent_at: float
    commands: int
    first_end: int                 # host byte position after the first transmission
    retransmitted: bool = False
    run: _Run | None = None        # the run request this frame carries


@dataclass(frozen=True, slots=True)
class _StreamTo:
    end: int


@dataclass(frozen=True, slots=True)
class _Upload:
    program: bytes


def _seq_distance(a: int, b: int, mod: int) -> int:
    """How far ``b`` is ahead of ``a`` in the sequence space."""
    return (b - a) % mod


class HostLink:
    """The host's half: queue commands, uploads and stops; feed it bytes; poll it on a timer."""

    def __init__(self, config: LinkConfig = LinkConfig(), *, first_session: int = 1) -> None:
        self.config = config
        self.state = "idle"                    # idle, handshaking, connected, stopping
        self.session = 0
        self._next_session = (first_session - 1) % 255 + 1
        self._my_sessions: set[int] = set()
        self._resume = False
        self.identify: object | None = None
        self._decoder = FrameDecoder()
        self._commands: deque[bytes] = deque()  # commands from index self._base on
        self._base = 0
        self.executed = 0                      # stream index of the next command to execute
        self.sent_index = 0                    # next command index to put into a frame
        self.queued_index = 0                  # index after the last queued command
        self._outbox: deque[object] = deque()
        self._inflight: deque[_InFlight] = deque()
        self._next_seq = 0
        self._srtt: float | None = None
        self._rttvar = 0.0
        self._rto = config.rto_initial
        self._backoff = 1
        self._last_nak: tuple[int, float] | None = None
        self._timer_at = 0.0
        self._hello_at = -1e18
        self._hello_tries = 0
        self._last_ping = -1e18
        self._stop_id = 0
        self._stop_pending = False
        self._stop_sent_at = -1e18
        self._boot_count: int | None = None
        self._uploading: _Upload | None = None
        # RX byte window: every byte sent counts until a reply proves the MCU consumed it (or
        # that it was lost before the MCU's ring): see _prove and SPEC.md section 5.
        self._tx_pos = 0                       # bytes this host has put on the wire
        self._floor = 0                        # bytes proven consumed (or lost) by the MCU
        self._ping_marks: dict[int, int] = {}  # ping stamp -> byte position after it
        self._hello_marks: dict[int, int] = {}  # session -> position after its first hello
        self._stop_marks: dict[int, int] = {}  # stop id -> position after its first stop
        self._stamp = 0
        self._resend = 0                       # in-flight frames from this index on await resend
        self._probe_at = -1e18
        self._run_requests = 0
        self._last_rx: float | None = None     # when the last valid MCU frame arrived
        self.link_up = True
        self._reset_seen = False               # a reset was detected since the last identify
        self._runs: list[_Run] = []            # runs acknowledged and not yet finished or lost
        self.stats = {"sent_frames": 0, "retransmits": 0, "timeouts": 0, "naks": 0, "bad_frames": 0,
                      "probes": 0}

    # ---- requests -------------------------------------------------------------------------

    def connect(self) -> None:
        """Start the handshake at the next poll."""
        if self.state == "idle":
            self._begin_handshake(resume=False)

    def stream(self, commands: Iterable[Motion | bytes]) -> range:
        """Queue motion commands; returns their stream indices."""
        first = self.queued_index
        for command in commands:
            raw = command if isinstance(command, bytes) else encode_motion(command)
            split_commands(raw)  # validates: exactly whole commands
            self._commands.append(raw)
            self.queued_index += 1
        if self.queued_index > first:
            if self._outbox and isinstance(self._outbox[-1], _StreamTo):
                self._outbox[-1] = _StreamTo(self.queued_index)
            else:
                self._outbox.append(_StreamTo(self.queued_index))
        if self.state == "idle" and self.session == 0 and self.identify is not None:
            self._begin_handshake(resume=True)
        return range(first, self.queued_index)

    def upload(self, program: bytes) -> None:
        """Queue a program upload (begin, chunks, commit); ProgramStored reports success."""
        self._outbox.append(_Upload(bytes(program)))

    def run(self, program_crc: int) -> int:
        """Queue a run of the stored program; returns the request id that RunStarted,
        RunFinished, RunFailed and RunLost name."""
        self._run_requests += 1
        self._outbox.append(_Run(self._run_requests, program_crc))
        return self._run_requests

    def stop(self) -> int:
        """Stop now: overtakes everything queued; discards the commands not yet executed."""
        self._stop_id = self._stop_id % 255 + 1
        self._stop_pending = True
        self._stop_sent_at = -1e18
        return self._stop_id

    @property
    def pending(self) -> int:
        """Commands queued but not yet reported executed."""
        return self.queued_index - self.executed

    @property
    def rto(self) -> float:
        return min(self._rto * self._backoff, self.config.rto_max)

    @property
    def rx_outstanding(self) -> int:
        """Bytes sent that no reply has yet proven consumed: an upper bound on what this host
        can have in the MCU's RX ring (and on the line towards it)."""
        return self._tx_pos - self._floor

    def _emit(self, out: bytearray, wire: bytes) -> int:
        """Put ``wire`` on the wire after ``out``; returns the byte position after it."""
        out += wire
        self._tx_pos += len(wire)
        return self._tx_pos

    def _prove(self, position: int) -> None:
        """A reply shows the MCU consumed every byte before ``position`` (its ring is FIFO)."""
        if position > self._floor:
            self._floor = position
            for marks in (self._ping_marks, self._hello_marks, self._stop_marks):
                for key in [k for k, v in marks.items() if v <= position]:
                    del marks[key]

    def _data_limit(self) -> int:
        """Bytes sequenced frames may occupy: the advertised ring less room for control frames."""
        rx = self.identify.rx_capacity  # type: ignore[union-attr]
        return max(rx - _CONTROL_RESERVE, rx // 2)

    def _fits(self, size: int) -> bool:
        outstanding = self.rx_outstanding
        return outstanding + size <= self._data_limit() or (outstanding == 0 and size <= self.identify.rx_capacity)  # type: ignore[union-attr]

    # ---- the machine ----------------------------------------------------------------------

    def feed(self, data: bytes, now: float) -> tuple[bytes, list[object]]:
        events: list[object] = []
        out = bytearray()
        for item in self._decoder.feed(data):
            if isinstance(item, FrameError):
                self.stats["bad_frames"] += 1
                continue
            try:
                message = M.from_frame(item)
            except MessageError:
                self.stats["bad_frames"] += 1
                continue
            if self._last_rx is not None:
                if not self.link_up:
                    self.link_up = True
                    events.append(LinkRestored(now - self._last_rx))
                self._last_rx = now
            self._handle(item, message, now, events, out)
        out += self._pump(now, events)
        return bytes(out), events

    def poll(self, now: float) -> tuple[bytes, list[object]]:
        events: list[object] = []
        return self._pump(now, events), events

    def _handle(self, frame: Frame, message: object, now: float, events: list[object], out: bytearray) -> None:
        if isinstance(message, M.Identify):
            self._on_identify(message, now, events)
            return
        if isinstance(message, M.ResetNotice):
            self._on_boot(message.boot_count, events)
            self._note_executed(message.executed, events, retained_session=message.retained_session)
            return
        if isinstance(message, M.Status):
            if message.stamp in self._ping_marks:
                self._prove(self._ping_marks[message.stamp])
            if message.last_stop_id in self._stop_marks:
                self._prove(self._stop_marks[message.last_stop_id])
            if self._boot_count is not None and message.boot_count > self._boot_count:
                self._on_boot(message.boot_count, events)
                return
            if self._stop_pending and message.last_stop_id == self._stop_id:
                self._stop_done(message.executed, events)
            if frame.session == self.session and self.session:
                self._runs_state(message.state, events)
            if frame.session == 0 or frame.session != self.session:
                # Connected, every MCU frame carries our session (FIFO line, identify last):
                # another one means the MCU ended ours or adopted another (a stale hello).
                if self.state == "connected":
                    self._lose_session("MCU ended the session" if frame.session == 0
                                       else "MCU is in another session", events)
                return
            self._on_ack(message.ack_seq, now, events)
            self._note_executed(message.executed, events)
            return
        if frame.session != self.session or self.session == 0:
            if self.state == "connected" and isinstance(message, M.Nak) and (
                    frame.session == 0 or message.code == _ERR["no_session"]):
                self._lose_session("MCU has no session" if frame.session == 0
                                   else "MCU is in another session", events)
            return
        if isinstance(message, M.Ack):
            self._on_ack(message.ack_seq, now, events)
            self._note_executed(message.executed, events)
        elif isinstance(message, M.Nak):
            self.stats["naks"] += 1
            if message.code == _ERR["no_session"]:
                self._lose_session("MCU has no session", events)
            else:
                self._on_nak(message.expected_seq, now, out)
        elif isinstance(message, M.Telemetry):
            if message.source == 1 and self._runs and not self._runs[0].started:
                self._runs[0].started = True
                events.append(RunStarted(self._runs[0].request, self._runs[0].program_crc))
            events.append(TelemetryReceived(message))
        elif isinstance(message, M.ProgramStored):
            self._uploading = None
            events.append(ProgramStored(message.length, message.crc))
        elif isinstance(message, M.Error):
            if message.code in (_ERR["upload_crc_mismatch"], _ERR["upload_bad_offset"],
                                _ERR["upload_too_large"], _ERR["upload_incomplete"], _ERR["upload_not_begun"]):
                self._uploading = None
            if message.ref_msg == M.Run.ID and self._runs and not self._runs[-1].started:
                run = self._runs.pop()
                events.append(RunFailed(run.request, run.program_crc, _ERR_NAME.get(message.code, "?")))
            events.append(McuError(message.code, _ERR_NAME.get(message.code, "?"), message.ref_msg, message.detail))

    # ---- handshake, reset and resume ------------------------------------------------------

    def _begin_handshake(self, *, resume: bool, events: list[object] | None = None) -> None:
        for item in self._inflight:
            if item.run is not None:   # it may or may not have arrived: never resent blindly
                self._lost(events, item.run, "unacked", "session changed before the run was acknowledged")
        self.state = "handshaking"
        self.session = self._next_session
        self._next_session = self._next_session % 255 + 1
        self._my_sessions.add(self.session)
        self._resume = resume
        self._hello_at = -1e18
        self._hello_tries = 0
        self._inflight.clear()
        self._resend = 0
        self._next_seq = 0

    def _on_identify(self, identify: object, now: float, events: list[object]) -> None:
        if self.state != "handshaking":
            return
        if identify.version != VERSION:  # type: ignore[attr-defined]
            raise VersionMismatchError(VERSION, identify.version)  # type: ignore[attr-defined]
        if identify.session != self.session:  # type: ignore[attr-defined]
            return
        if self.session in self._hello_marks:
            self._prove(self._hello_marks[self.session])
        executed = identify.executed  # type: ignore[attr-defined]
        if self._resume:
            if identify.retained_session not in self._my_sessions:  # type: ignore[attr-defined]
                raise ResumeError("the MCU rebooted without its retained executed count "
                                  f"(session {identify.retained_session}); cannot tell which commands ran")  # type: ignore[attr-defined]
            if executed < self.executed or executed > self.sent_index:
                raise ResumeError(f"the MCU says {executed} commands ran; host knows {self.executed}..{self.sent_index}")
        self.identify = identify
        if self._boot_count is not None and identify.boot_count > self._boot_count:  # type: ignore[attr-defined]
            events.append(McuReset(identify.boot_count))  # type: ignore[attr-defined]
            self._reset_seen = True
            self._runs_reset(events)            # a reset seen first as a lost session
        self._boot_count = identify.boot_count  # type: ignore[attr-defined]
        self.state = "connected"
        self._note_executed(executed, events)
        self._rewind_to_executed(events)
        self._reset_seen = False
        self._last_ping = now
        self._last_rx = now                    # from here on, silence means a lost link
        events.append(Connected(identify, self._resume))

    def _rewind_to_executed(self, events: list[object]) -> None:
        """Forget everything in flight; resend commands from the executed index on."""
        self._inflight.clear()
        self._resend = 0
        self._next_seq = 0
        self.sent_index = self.executed
        if self.queued_index > self.sent_index and not any(isinstance(i, _StreamTo) for i in self._outbox):
            self._outbox.appendleft(_StreamTo(self.queued_index))
        if self._uploading is not None:   # the staged bytes died with the session: start over
            program = self._uploading.program
            events.append(UploadRestarted(len(program), crc32(program),
                                          "MCU reset" if self._reset_seen else "session changed"))
            self._outbox = deque(i for i in self._outbox if not isinstance(i, _UPLOAD_PARTS))
            self._outbox.appendleft(self._uploading)
            self._uploading = None

    def _on_boot(self, boot_count: int, events: list[object]) -> None:
        if self._boot_count is not None and boot_count <= self._boot_count:
            return
        if self._boot_count is None and self.state != "connected":
            return
        self._boot_count = boot_count
        events.append(McuReset(boot_count))
        self._reset_seen = True
        self._runs_reset(events)
        if self._stop_pending:
            self._stop_done(self.executed, events)
        if self.identify is not None:
            self._begin_handshake(resume=True, events=events)

    def _lost(self, events: list[object] | None, run: _Run, stage: str, reason: str) -> None:
        if events is not None:
            events.append(RunLost(run.request, run.program_crc, stage, reason))

    def _runs_reset(self, events: list[object]) -> None:
        """A reset ends every program run: report each one the host was following."""
        for run in self._runs:
            self._lost(events, run, "running" if run.started else "acked", "MCU reset")
        self._runs.clear()

    def _runs_state(self, state: int, events: list[object]) -> None:
        if not self._runs:
            return
        run = self._runs[0]
        if state == _STATE["running"] and not run.started:
            run.started = True
            events.append(RunStarted(run.request, run.program_crc))
        elif state != _STATE["running"] and run.started:
            self._runs.pop(0)
            events.append(RunFinished(run.request, run.program_crc))

    def _lose_session(self, reason: str, events: list[object]) -> None:
        events.append(SessionLost(reason))
        if self._stop_pending:
            return
        self._begin_handshake(resume=True, events=events)

    def _stop_done(self, executed: int, events: list[object]) -> None:
        self._stop_pending = False
        self._note_executed(executed, events)
        discarded = self.queued_index - self.executed
        self._commands.clear()
        self._base = self.executed
        self.queued_index = self.sent_index = self.executed
        self._outbox = deque(i for i in self._outbox if not isinstance(i, _StreamTo))
        for item in self._inflight:
            if item.run is not None:
                self._lost(events, item.run, "unacked", "stopped")
        for run in self._runs:                 # stop ends a running program too
            self._lost(events, run, "running" if run.started else "acked", "stopped")
        self._runs.clear()
        self._inflight.clear()
        self._resend = 0
        events.append(Stopped(self._stop_id, self.executed, discarded))
        self.session = 0
        self.state = "idle"
        if self._outbox:
            self._begin_handshake(resume=True)

    # ---- acks and retransmission ----------------------------------------------------------

    def _note_executed(self, executed: int, events: list[object], retained_session: int | None = None) -> None:
        if retained_session is not None and retained_session not in self._my_sessions:
            return
        executed = min(executed, self.sent_index if self.state == "connected" else self.queued_index)
        if executed > self.executed:
            events.append(Executed(self.executed, executed))
            self.executed = executed
            while self._base < executed and self._commands:
                self._commands.popleft()
                self._base += 1

    def _on_ack(self, ack_seq: int, now: float, events: list[object]) -> None:
        if not self._inflight:
            return
        mod = self.config.seq_mod
        count = _seq_distance(self._inflight[0].seq, ack_seq, mod)
        if count == 0 or count > len(self._inflight):
            return
        newest = None
        for _ in range(count):
            newest = self._inflight.popleft()
            if newest.run is not None:
                self._runs.append(newest.run)
        assert newest is not None
        self._resend = max(0, self._resend - count)
        # some copy of ``newest`` was consumed, so everything before its first copy was too
        self._prove(newest.first_end)
        if not newest.retransmitted:
            self._sample_rtt(now - newest.sent_at)
        self._backoff = 1
        self._timer_at = now   # RFC 6298 5.3: restart the timer when new data is acknowledged

    def _sample_rtt(self, rtt: float) -> None:
        if self._srtt is None:
            self._srtt, self._rttvar = rtt, rtt / 2
        else:
            self._rttvar = 0.75 * self._rttvar + 0.25 * abs(self._srtt - rtt)
            self._srtt = 0.875 * self._srtt + 0.125 * rtt
        self._rto = min(max(self._srtt + 4 * self._rttvar, self.config.rto_min), self.config.rto_max)

    def _on_nak(self, expected: int, now: float, out: bytearray) -> None:
        if not self._inflight:
            return
        mod = self.config.seq_mod
        count = _seq_distance(self._inflight[0].seq, expected, mod)
        if count > len(self._inflight) or count == len(self._inflight):
            return
        for _ in range(count):
            item = self._inflight.popleft()
            self._prove(item.first_end)
            if item.run is not None:
                self._runs.append(item.run)
        self._resend = max(0, self._resend - count)
        guard = self._srtt if self._srtt is not None else self.config.rto_min
        if self._last_nak and self._last_nak[0] == expected and now - self._last_nak[1] < guard:
            return
        self._last_nak = (expected, now)
        self._retransmit(now, out)

    def _retransmit(self, now: float, out: bytearray) -> None:
        """Go back N: resend everything in flight, as far as the RX byte window allows now;
        the rest follows (in order, before any new frame) as replies free room."""
        self._timer_at = now
        self._resend = 0
        self._resend_some(now, out)

    def _resend_some(self, now: float, out: bytearray) -> None:
        while self._resend < len(self._inflight):
            item = self._inflight[self._resend]
            if not self._fits(len(item.wire)):
                return
            self._emit(out, item.wire)
            item.sent_at = now
            item.retransmitted = True
            self._resend += 1
            self.stats["retransmits"] += 1

    # ---- output ---------------------------------------------------------------------------

    def _pump(self, now: float, events: list[object]) -> bytes:
        out = bytearray()
        cfg = self.config
        if (self.link_up and self._last_rx is not None
                and now - self._last_rx >= cfg.link_lost_misses * cfg.heartbeat_interval):
            self.link_up = False
            events.append(LinkLost(now - self._last_rx))
        if self._stop_pending and now - self._stop_sent_at >= self.rto:
            end = self._emit(out, encode_frame(M.to_frame(M.Stop(self._stop_id), session=self.session)))
            self._stop_marks.setdefault(self._stop_id, end)
            self._stop_sent_at = now
        if self.state == "handshaking":
            if now - self._hello_at >= min(cfg.rto_initial * 2 ** min(self._hello_tries, 8), cfg.rto_max):
                if cfg.handshake_attempts is not None and self._hello_tries >= cfg.handshake_attempts:
                    raise ProtocolTimeoutError(f"no identify after {self._hello_tries} hellos")
                flags = RESUME if self._resume else 0
                end = self._emit(out, encode_frame(M.to_frame(
                    M.Hello(VERSION, CONSTANTS["protocol_major"], self.session, flags))))
                self._hello_marks.setdefault(self.session, end)
                self._hello_at = now
                self._hello_tries += 1
            return bytes(out)
        if self.state != "connected":
            return bytes(out)
        if self._inflight and now - self._timer_at >= self.rto:
            self.stats["timeouts"] += 1
            self._backoff = min(self._backoff * 2, 64)
            self._retransmit(now, out)
        else:
            self._resend_some(now, out)
        blocked = self._resend < len(self._inflight)
        if not self._stop_pending and not blocked:
            blocked = self._fill_window(now, out)
        # window blocked by bytes no reply has accounted for (lost on the line, or the MCU is
        # slow): a ping probes, its status echo proves everything before it consumed
        probe = blocked and self.rx_outstanding > 0 and now - self._probe_at >= self.rto
        if probe or now - self._last_ping >= cfg.heartbeat_interval:
            self._ping(now, out)
            if probe:
                self._probe_at = now
                self.stats["probes"] += 1
        return bytes(out)

    def _ping(self, now: float, out: bytearray) -> None:
        self._stamp = max(int(now * _MS), self._stamp + 1) & 0xFFFFFFFF or 1
        end = self._emit(out, encode_frame(M.to_frame(M.Ping(self._stamp), session=self.session)))
        self._ping_marks[self._stamp] = end
        self._last_ping = now

    def _fill_window(self, now: float, out: bytearray) -> bool:
        """Send new sequenced frames; True when the RX byte window (not credit) stopped it."""
        ident = self.identify
        assert ident is not None
        while self._outbox and len(self._inflight) < self.config.window:
            head = self._outbox[0]
            if isinstance(head, _StreamTo):
                message, count = self._next_batch(head.end, ident)
                if message is None:
                    return False
            elif isinstance(head, _Upload):
                self._outbox.popleft()
                self._uploading = head
                self._expand_upload(head)
                continue
            elif isinstance(head, _Run):
                message, count = M.Run(head.program_crc), 0
            else:
                message, count = head, 0
            assert isinstance(message, M.Message)
            wire = encode_frame(M.to_frame(message, seq=self._next_seq, session=self.session))
            if not self._fits(len(wire)):
                return True
            if isinstance(head, _StreamTo):
                self.sent_index += count
                if self.sent_index >= head.end:
                    self._outbox.popleft()
            else:
                self._outbox.popleft()
            if not self._inflight:
                self._timer_at = now
            end = self._emit(out, wire)
            self._inflight.append(_InFlight(self._next_seq, message, wire, now, count, end,
                                            run=head if isinstance(head, _Run) else None))
            self._resend = len(self._inflight)
            self._next_seq = (self._next_seq + 1) % self.config.seq_mod
            self.stats["sent_frames"] += 1
        return False

    def _next_batch(self, end: int, ident: object) -> tuple[object | None, int]:
        credit = ident.stream_capacity - (self.sent_index - self.executed)  # type: ignore[attr-defined]
        room = self._tail_room(M.Stream)
        body = bytearray()
        index = self.sent_index
        while index < end and index - self.sent_index < min(credit, self.config.stream_batch_max):
            raw = self._commands[index - self._base]
            if len(body) + len(raw) > room:
                break
            body += raw
            index += 1
        if index == self.sent_index:
            return None, 0
        return M.Stream(self.sent_index, bytes(body)), index - self.sent_index

    def _tail_room(self, cls: object) -> int:
        """Tail bytes a frame of ``cls`` may carry so that the frame fits the byte window."""
        fixed = cls.DEF.fixed_size  # type: ignore[attr-defined]
        return min(MAX_PAYLOAD - fixed, self._data_limit() - fixed - _FRAME_OVERHEAD)

    def _expand_upload(self, upload: _Upload) -> None:
        program, size = upload.program, max(1, min(self.config.chunk_size, self._tail_room(M.UploadChunk)))
        items: list[object] = [M.UploadBegin(len(program), crc32(program))]
        items += [M.UploadChunk(o, program[o:o + size]) for o in range(0, len(program), size)]
        items.append(M.UploadCommit(crc32(program)))
        for item in reversed(items):
            self._outbox.appendleft(item)


# ---- the MCU side ---------------------------------------------------------------------------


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


@dataclass(frozen=True, slots=True)
class Executed_:
    """One command the MCU ran (the actuator's log: it survives resets)."""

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
        self.log: list[Executed_] = []
        # RX ring diagnostics, kept across resets for tests: overflow bursts and bytes dropped
        self.rx_overflows = 0
        self.rx_dropped = 0
        self.rx_peak = 0
        self._boot(0.0, cause=0)

    def _boot(self, now: float, cause: int) -> None:
        self.boot_count += 1
        self.cause = cause
        self.session = 0
        self.state = _STATE["no_session"]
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
        self.state = _STATE["stopped"]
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
            self.state = _STATE["idle"]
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
                self.state = _STATE["streaming"]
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
            self.state = _STATE["running"]
            return b""
        return b""

    # ---- time -----------------------------------------------------------------------------

    def poll(self, now: float) -> bytes:
        out = bytearray(self._drain(now) if self.mcu.rx_rate is not None else b"")
        if self.state == _STATE["streaming"] and now - self.last_host > self.link.host_timeout:
            self._end_session(now)
            out += self._error("host_silent", 0)
            out += self._status(now)
        while now >= self.busy_until:
            if self.program_pc is not None:
                if self.program_pc >= len(self._program_commands):
                    self.program_pc = None
                    self.state = _STATE["idle"]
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
            if self.session == 0 and self.state == _STATE["no_session"]:
                out += self._send(M.ResetNotice(self.boot_count, self.cause, self.executed, self.retained_session))
            out += self._status(now)
        return bytes(out)

    def _run(self, raw: bytes, source: str, index: int, now: float) -> bytes:
        duration = self.mcu.duration(raw)
        self.log.append(Executed_(source, index, raw))
        self.busy_until = now + duration
        if not self.mcu.telemetry:
            return b""
        tick = int((now - self.boot_time) * _MS) & 0xFFFFFFFF
        return self._send(M.Telemetry(index & 0xFFFFFFFF, raw[0], 0 if source == "stream" else 1, tick,
                                      int(duration * _MS), 0, 0))
