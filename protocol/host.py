"""The host's half of the link: :class:`HostLink`, a pure state machine.

No threads, sockets or clocks: every call takes ``now`` (seconds, any monotonic origin) and
returns the bytes to put on the wire and the events (``protocol.events``) that happened.
SPEC.md has the rules in full; in short:

* Sequenced messages (stream, upload, run) carry ``seq`` mod 2**seq_bits and the session; the
  host retransmits everything in flight from the seq a nak names or after a timeout. The
  window is bounded by the seq space, by the MCU's receive ring in bytes and by its stream
  buffer in commands, counted from the MCU's *executed* index, so the stream buffer cannot
  overflow even when acks are lost.
* A command is done when the MCU reports it executed (ack, status, identify), not when acked.
* Stream commands have absolute indices, so after a reset the host reconnects with RESUME and
  resends from the MCU's retained executed index.
* Stop is unsequenced and overtakes everything queued.
* Every byte sent counts against the MCU's RX ring until a reply proves it consumed
  (``HostLink.rx_outstanding``), so a well-behaved host cannot overflow it.
"""

from __future__ import annotations

import functools
from collections import deque
from dataclasses import dataclass
from enum import StrEnum
from typing import Callable, Iterable, Union

from protocol import messages as M
from protocol.config import RESUME, RUN_UNATTENDED, LinkConfig, McuState, seq_distance as _seq_distance
from protocol.definitions import CONSTANTS, ERROR_CODES, VERSION
from protocol.errors import (FrameError, LinkStateError, MessageError, OpcodeError, ProtocolTimeoutError, ResumeError,
                             VersionMismatchError)
from protocol.events import (Connected, Crashed, Event, Executed, LinkLost, LinkRestored, McuError, McuReset,
                             ProgramStored, RunFailed, RunFinished, RunLost, RunStarted, SessionLost,
                             Stopped, TelemetryReceived, UploadFailed, UploadRestarted)
from protocol.frames import MAX_PAYLOAD, Frame, FrameDecoder, crc32, encode_frame
from protocol.opcodes import Motion, encode_motion, split_commands

_UPLOAD_PARTS = (M.UploadBegin, M.UploadChunk, M.UploadCommit)
_UPLOAD_IDS = tuple(part.ID for part in _UPLOAD_PARTS)
_ERR = ERROR_CODES
_ERR_NAME = {v: k for k, v in ERROR_CODES.items()}
_MS = 1000.0
_FRAME_OVERHEAD = 11   # header 4, CRC 4, one COBS code byte (bodies under 254 bytes), two delimiters
# room kept free in the MCU's RX ring for unsequenced frames: a stop, a hello and two pings
_CONTROL_RESERVE = sum(len(encode_frame(M.to_frame(m, session=255))) for m in (
    M.Stop(255), M.Hello(VERSION, 255, 255, 255), M.Ping(0xFFFFFFFF), M.Ping(0xFFFFFFFF)))


@functools.lru_cache(maxsize=512)
def _best_tail(p: float, waste: float, least: int) -> int:
    """See HostLink._adaptive_tail."""
    overhead = _FRAME_OVERHEAD + M.Stream.DEF.fixed_size

    def goodput(n: int) -> float:
        arrives = (1.0 - p) ** (overhead + n)
        return n / (overhead + n) * arrives / (1.0 + (1.0 - arrives) * waste)
    return max(range(least, MAX_PAYLOAD - M.Stream.DEF.fixed_size + 1), key=goodput)


def _one_command(command: Motion | bytes) -> bytes:
    """The opcode bytes of one motion command, or raise OpcodeError."""
    if isinstance(command, Motion):
        return encode_motion(command)
    if not isinstance(command, (bytes, bytearray)):
        raise OpcodeError(f"a stream item is a Motion or one command's bytes, not {type(command).__name__}")
    parts = split_commands(bytes(command))
    if len(parts) != 1:
        raise OpcodeError(f"stream item {bytes(command).hex()} holds {len(parts)} commands; give one per item")
    return parts[0]


class RttEstimator:
    """Round-trip time and the retransmission timeout (RFC 6298 smoothing, clamped to
    ``rto_min .. rto_max``), with a backoff factor the caller doubles on a timeout."""

    __slots__ = ("config", "srtt", "rttvar", "base", "backoff")

    def __init__(self, config: LinkConfig) -> None:
        self.config = config
        self.srtt: float | None = None
        self.rttvar = 0.0
        self.base = config.rto_initial
        self.backoff = 1

    def sample(self, rtt: float) -> None:
        if self.srtt is None:
            self.srtt, self.rttvar = rtt, rtt / 2
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt
        self.base = min(max(self.srtt + 4 * self.rttvar, self.config.rto_min), self.config.rto_max)

    @property
    def smoothed(self) -> float:
        """srtt, or rto_min before the first sample."""
        return self.srtt if self.srtt is not None else self.config.rto_min

    @property
    def rto(self) -> float:
        return min(self.base * self.backoff, self.config.rto_max)


class HostState(StrEnum):
    """Where the host's handshake stands (a StrEnum: compares equal to its value)."""

    IDLE = "idle"                 # no session: before connect, or after a stop
    HANDSHAKING = "handshaking"   # hello sent, waiting for the identify that echoes the session
    CONNECTED = "connected"       # in a session: sequenced frames flow


@dataclass(slots=True)
class _Run:
    request: int
    program_crc: int
    flags: int = 0
    started: bool = False


@dataclass(slots=True)
class _InFlight:
    seq: int
    message: M.Message
    wire: bytes
    sent_at: float
    commands: int
    first_end: int                 # host byte position after the first transmission
    retransmitted: bool = False
    held: bool = False             # the MCU reported it holds this frame (selective repeat)
    due: bool = False              # waiting to be resent
    run: _Run | None = None        # the run request this frame carries


@dataclass(frozen=True, slots=True)
class _StreamTo:
    end: int


@dataclass(frozen=True, slots=True)
class _Upload:
    program: bytes


# what the outbox holds: stream commands up to an index, an upload (expanded into its parts
# when it reaches the head), its parts, and run requests
_Outgoing = Union[_StreamTo, _Upload, _Run, M.UploadBegin, M.UploadChunk, M.UploadCommit]



class HostLink:
    """The host's half: queue commands, uploads and stops; feed it bytes; poll it on a timer."""

    def __init__(self, config: LinkConfig = LinkConfig(), *, first_session: int = 1) -> None:
        self.config = config
        self.state = HostState.IDLE
        self.session = 0
        self._next_session = (first_session - 1) % 255 + 1
        self._my_sessions: set[int] = set()
        # resume(): (session, executed, sent) of an earlier host whose stream this one continues
        self._resume_from: tuple[int, int, int | None] | None = None
        self._foreign_sessions: set[int] = set()
        self._resume = False
        self.identify: M.Identify | None = None
        self._decoder = FrameDecoder()
        self._commands: deque[bytes] = deque()  # commands from index self._base on
        self._base = 0
        self.executed = 0                      # stream index of the next command to execute
        self.sent_index = 0                    # next command index to put into a frame
        self.queued_index = 0                  # index after the last queued command
        self._outbox: deque[_Outgoing] = deque()
        self._inflight: deque[_InFlight] = deque()
        self._next_seq = 0
        self.rtt = RttEstimator(config)
        self._last_nak: tuple[int, float] | None = None
        self._timer_at = 0.0
        self._hello_at = -1e18
        self._hello_tries = 0
        self._last_ping = -1e18
        # stop: the request number stop() returns (and Stopped names), and the id on the wire,
        # chosen unlike the last stop id the MCU reported so that an old status cannot confirm it
        self._stop_id = 0
        self._stop_wire = 0
        self._stop_pending = False
        self._connect_asked = False            # connect() was called: new work may reconnect
        self._stop_sent_at = -1e18
        self._stop_id_known = False            # the MCU's last_stop_id was known when it was chosen
        self._mcu_stop_id: int | None = None   # last_stop_id of the latest status
        # host-side UART pacing (LinkConfig.tx_rate): when the bytes written so far leave the wire
        self._line_free_at = -1e18
        self._now = 0.0
        # adaptive stream frames: retransmission rounds per new frame, smoothed, and frame size
        # byte error rate measured on the line from the MCU (bad pieces per byte received),
        # decayed so that it follows a changing line; a UART's two directions share the noise
        self._rx_bytes = 0.0
        self._rx_bad = 0.0
        self._boot_count: int | None = None
        self._uploading: _Upload | None = None
        # RX byte window: every byte sent counts until a reply proves the MCU consumed it (or
        # that it was lost before the MCU's ring): see _prove and SPEC.md section 5.
        self._tx_pos = 0                       # bytes this host has put on the wire
        self._floor = 0                        # bytes proven consumed (or lost) by the MCU
        self._ping_marks: dict[int, int] = {}  # ping stamp -> byte position after it
        self._ping_times: dict[int, float] = {}  # ping stamp -> when it was sent (RTT samples)
        self._hello_marks: dict[int, int] = {}  # session -> position after its first hello
        self._stop_marks: dict[int, int] = {}  # stop id -> position after its first stop
        self._stamp = 0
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
        self._connect_asked = True
        if self.state is HostState.IDLE:
            self._begin_handshake(resume=False)

    def _wake(self) -> None:
        """New work while idle after a stop: connect again (resuming), if the user asked to
        connect at all. A stop that ended an unfinished handshake leaves the host idle and
        never connected; without this its next work would wait forever. Resume only a
        session the host had: one that never connected starts afresh."""
        if self.state is HostState.IDLE and self.session == 0 and (
                self.identify is not None or self._connect_asked):
            self._begin_handshake(resume=self.identify is not None)

    def resume(self, session: int, executed: int, *, sent: int | None = None) -> None:
        """Continue the stream of an earlier host, e.g. a process that died mid-stream.

        ``session`` is the session that host last had (its :attr:`session`, saved while it ran),
        ``executed`` the stream index it had confirmed (its :attr:`executed`) and ``sent``, if
        known, the index after the last command it sent. Call it instead of :meth:`connect`,
        before queuing anything. The handshake is a hello with RESUME under a new session id;
        the MCU flushes its stream buffer and keeps its executed count. The host then accepts
        the MCU's ``identify`` only if its ``retained_session`` is ``session`` and its
        ``executed`` lies in ``executed .. sent`` (else ResumeError: another host ran in
        between, or a cold boot lost the count), and continues from the MCU's count:
        :attr:`executed`, :attr:`queued_index` and the indices :meth:`stream` returns start
        there, so nothing the earlier host streamed runs twice and nothing is skipped."""
        if not 1 <= session <= 255:
            raise LinkStateError(f"resume: session {session} is not 1..255")
        if (self.state is not HostState.IDLE or self.identify is not None or self.queued_index
                or self._outbox or self._my_sessions):
            raise LinkStateError("resume() must come first: before connect, stream, upload or run")
        if executed < 0 or (sent is not None and sent < executed):
            raise LinkStateError(f"resume: executed {executed}, sent {sent} are not an index range")
        self._resume_from = (session, executed, sent)
        self._connect_asked = True
        self._foreign_sessions.add(session)
        self._my_sessions.add(session)
        self._begin_handshake(resume=True)

    @property
    def resume_point(self) -> tuple[int, int, int]:
        """(session, executed, sent): what :meth:`resume` needs to continue this host's stream
        from another process; save it as it changes (after Connected and Executed events)."""
        return self.session, self.executed, self.sent_index

    def stream(self, commands: Iterable[Motion | bytes]) -> range:
        """Queue motion commands, one stream index each; returns their indices.

        Each item is a :class:`Motion` or the opcode bytes of exactly ONE command: an item
        holding two commands would take one index and make the host's count of executed
        commands disagree with the MCU's. Anything else raises OpcodeError and queues nothing.
        """
        raws = [_one_command(command) for command in commands]
        first = self.queued_index
        self._commands.extend(raws)
        self.queued_index += len(raws)
        if self.queued_index > first:
            if self._outbox and isinstance(self._outbox[-1], _StreamTo):
                self._outbox[-1] = _StreamTo(self.queued_index)
            else:
                self._outbox.append(_StreamTo(self.queued_index))
        self._wake()
        return range(first, self.queued_index)

    def upload(self, program: bytes) -> None:
        """Queue a program upload (begin, chunks, commit); ProgramStored reports success."""
        self._outbox.append(_Upload(bytes(program)))
        self._wake()

    def run(self, program_crc: int, *, unattended: bool = False) -> int:
        """Queue a run of the stored program; returns the request id that RunStarted,
        RunFinished, RunFailed and RunLost name. The MCU stops the run when the host falls
        silent for host_timeout (as in stream mode) unless ``unattended``."""
        self._run_requests += 1
        self._outbox.append(_Run(self._run_requests, program_crc, RUN_UNATTENDED if unattended else 0))
        self._wake()
        return self._run_requests

    def stop(self) -> int:
        """Stop now: overtakes everything queued; discards the commands not yet executed,
        those queued before the MCU confirms the stop included (stream again after Stopped).
        Returns the request number that Stopped names. The stop is repeated every
        ``stop_retry`` until the MCU's answer to it arrives (or a reset is detected)."""
        self._stop_id += 1
        self._stop_pending = True
        self._stop_sent_at = -1e18
        self._choose_stop_wire()
        return self._stop_id

    def _choose_stop_wire(self) -> None:
        """A wire id (1..255) the MCU cannot report before it has acted on this stop: unlike
        the last stop id it reported. If none was reported yet, the first status tells."""
        wire = self._stop_wire % 255 + 1
        if wire == self._mcu_stop_id:
            wire = wire % 255 + 1
        self._stop_wire = wire
        self._stop_id_known = self._mcu_stop_id is not None
        self._stop_sent_at = -1e18

    @property
    def stop_pending(self) -> bool:
        """A stop was asked for and the MCU has not yet confirmed it."""
        return self._stop_pending

    @property
    def pending(self) -> int:
        """Commands queued but not yet reported executed."""
        return self.queued_index - self.executed

    @property
    def rto(self) -> float:
        """The data retransmission timeout now (backoff included)."""
        return self.rtt.rto

    @property
    def rx_outstanding(self) -> int:
        """Bytes sent that no reply has yet proven consumed: an upper bound on what this host
        can have in the MCU's RX ring (and on the line towards it)."""
        return self._tx_pos - self._floor

    def _emit(self, out: bytearray, wire: bytes) -> int:
        """Put ``wire`` on the wire after ``out``; returns the byte position after it."""
        out += wire
        self._tx_pos += len(wire)
        if self.config.tx_rate is not None:
            self._line_free_at = max(self._line_free_at, self._now) + len(wire) / self.config.tx_rate
        return self._tx_pos

    def _line_ready(self) -> bool:
        """Sequenced frames go out only while the UART has at most ``tx_lead`` seconds of bytes
        queued, so that a stop waits behind at most that and one frame (LinkConfig.tx_rate)."""
        return self.config.tx_rate is None or self._line_free_at - self._now <= self.config.tx_lead

    def _prove(self, position: int) -> None:
        """A reply shows the MCU consumed every byte before ``position`` (its ring is FIFO)."""
        if position > self._floor:
            self._floor = position
            for marks in (self._ping_marks, self._hello_marks, self._stop_marks):
                for key in [k for k, v in marks.items() if v <= position]:
                    del marks[key]

    def _data_limit(self) -> int:
        """Bytes sequenced frames may occupy: the advertised ring less room for control frames."""
        assert self.identify is not None
        rx = self.identify.rx_capacity
        return max(rx - _CONTROL_RESERVE, rx // 2)

    def _fits(self, size: int) -> bool:
        outstanding = self.rx_outstanding
        assert self.identify is not None
        return outstanding + size <= self._data_limit() or (outstanding == 0 and size <= self.identify.rx_capacity)

    # ---- the machine ----------------------------------------------------------------------

    def feed(self, data: bytes, now: float) -> tuple[bytes, list[Event]]:
        """Bytes that arrived from the MCU at ``now``: returns the bytes to send at once and the
        events they caused. Bad frames are counted (``stats``) and otherwise ignored."""
        self._now = now
        events: list[Event] = []
        out = bytearray()
        if self._rx_bytes > self.config.error_window:      # decay: recent bytes count most
            self._rx_bytes /= 2
            self._rx_bad /= 2
        self._rx_bytes += len(data)
        for item in self._decoder.feed(data):
            if isinstance(item, FrameError):
                self.stats["bad_frames"] += 1
                self._rx_bad += 1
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

    def poll(self, now: float) -> tuple[bytes, list[Event]]:
        """Advance to ``now`` (call it every few ms): returns the bytes due (hellos, pings,
        stops, new and retransmitted frames) and the events of timers that ran out."""
        self._now = now
        events: list[Event] = []
        return self._pump(now, events), events

    def _handle(self, frame: Frame, message: M.Message, now: float, events: list[Event], out: bytearray) -> None:
        if isinstance(message, M.Identify):
            self._on_identify(message, now, events)
            return
        if isinstance(message, M.ResetNotice):
            self._on_boot(message.boot_count, events, message.executed)
            self._note_executed(message.executed, events, retained_session=message.retained_session)
            return
        if isinstance(message, M.Status):
            if message.stamp in self._ping_times:
                # a unique stamp: an RTT sample with no retransmission ambiguity (go-back-N at
                # high loss retransmits nearly every frame, and Karn's rule then samples none).
                # A periodic status repeats the last stamp, so a late echo is no sample.
                rtt = now - self._ping_times.pop(message.stamp)
                if rtt < self.config.status_interval / 4:
                    self.rtt.sample(rtt)
            if message.stamp in self._ping_marks:
                self._prove(self._ping_marks[message.stamp])
            if message.last_stop_id in self._stop_marks:
                self._prove(self._stop_marks[message.last_stop_id])
            if self._boot_count is not None and message.boot_count > self._boot_count:
                self._on_boot(message.boot_count, events, message.executed)
                return
            self._mcu_stop_id = message.last_stop_id
            if self._stop_pending:
                if message.last_stop_id != self._stop_wire:
                    self._stop_id_known = True     # from now on our id in a status is our answer
                elif self._stop_id_known:
                    self._stop_done(message.executed, events)
                else:                              # maybe an older host's stop: ask again, unmistakably
                    self._choose_stop_wire()
            if frame.session == self.session and self.session:
                self._runs_state(message.state, events)
            if frame.session == 0 or frame.session != self.session:
                # Connected, every MCU frame carries our session (FIFO line, identify last):
                # another one means the MCU ended ours or adopted another (a stale hello).
                if self.state is HostState.CONNECTED:
                    self._lose_session("MCU ended the session" if frame.session == 0
                                       else "MCU is in another session", events)
                return
            self._on_ack(message.ack_seq, now, events)
            self._note_executed(message.executed, events)
            # fast retransmit: a status sent after the oldest frame in flight should have arrived
            # still expects it, so it (or its nak) was lost: no need to wait for the timer
            if self._inflight and self._inflight[0].seq == message.ack_seq:
                guard = 1.5 * self.rtt.smoothed
                if now - self._inflight[0].sent_at > guard:
                    self._on_nak(message.ack_seq, now, out)
            return
        if isinstance(message, M.Telemetry) and frame.session in self._my_sessions:
            # best effort and unsequenced: a record queued before the MCU ended the session
            # (a crash's own record comes after its error: control frames go first) still counts
            if message.source == 1 and self._runs and not self._runs[0].started:
                self._runs[0].started = True
                events.append(RunStarted(self._runs[0].request, self._runs[0].program_crc))
            events.append(TelemetryReceived(message))
            return
        if frame.session != self.session or self.session == 0:
            if self.state is HostState.CONNECTED and isinstance(message, M.Nak) and (
                    frame.session == 0 or message.code == _ERR["no_session"]):
                self._lose_session("MCU has no session" if frame.session == 0
                                   else "MCU is in another session", events)
            return
        if isinstance(message, M.Ack):
            self._on_ack(message.ack_seq, now, events)
            self._mark_held(message.ack_seq, message.held)
            self._note_executed(message.executed, events)
        elif isinstance(message, M.Nak):
            self.stats["naks"] += 1
            if message.code == _ERR["no_session"]:
                self._lose_session("MCU has no session", events)
            else:
                self._mark_held(message.expected_seq, message.held)
                self._on_nak(message.expected_seq, now, out)
        elif isinstance(message, M.ProgramStored):
            self._uploading = None
            events.append(ProgramStored(message.length, message.crc))
        elif isinstance(message, M.Error):
            upload_failed = message.code in (_ERR["upload_crc_mismatch"], _ERR["upload_bad_offset"],
                                             _ERR["upload_too_large"], _ERR["upload_incomplete"],
                                             _ERR["upload_not_begun"])
            name = _ERR_NAME.get(message.code, "?")
            if upload_failed or (message.code == _ERR["busy"] and message.ref_msg in _UPLOAD_IDS):
                if self._uploading is not None:   # the rest of it can only fail too: drop it
                    self._outbox = deque(i for i in self._outbox if not isinstance(i, _UPLOAD_PARTS))
                    program = self._uploading.program
                    events.append(UploadFailed(len(program), crc32(program), name))
                self._uploading = None
            events.append(McuError(message.code, name, message.ref_msg, message.detail))
            if message.code == _ERR["crash"]:
                self._on_crash(message, events)
            elif message.ref_msg == M.Run.ID:
                self._run_refused(name, events)

    def _run_refused(self, name: str, events: list[Event]) -> None:
        """error(ref_msg = run): the MCU sends it while handling the run frame, before that
        frame's ack, so the refused run is the oldest one still in flight (or, if an ack
        overtook the error, the newest acknowledged run not seen running)."""
        for item in self._inflight:
            if item.run is not None:
                run, item.run = item.run, None    # its ack, when it comes, starts nothing
                events.append(RunFailed(run.request, run.program_crc, name))
                return
        if self._runs and not self._runs[-1].started:
            run = self._runs.pop()
            events.append(RunFailed(run.request, run.program_crc, name))

    def _on_crash(self, message: M.Error, events: list[Event]) -> None:
        """error(crash): the MCU stopped against a wall and ends the session (SPEC.md 5)."""
        if message.ref_msg == M.Run.ID:
            if self._runs:
                run = self._runs.pop(0)
                events.append(RunFailed(run.request, run.program_crc, "crash"))
            else:
                self._run_refused("crash", events)
            source = "program"
        else:
            source = "stream"
            # the MCU counted the crashed command executed before it started (at most once)
            self._note_executed(message.detail + 1, events)
        discarded = self._discard_stream(events, "crashed into a wall")
        events.append(Crashed(source, message.detail, self.executed, discarded))
        if self._stop_pending:        # a stop in flight is still confirmed by its own answer
            return
        self.session = 0
        self.state = HostState.IDLE
        if self._outbox:
            self._begin_handshake(resume=True)

    # ---- handshake, reset and resume ------------------------------------------------------

    def _begin_handshake(self, *, resume: bool, events: list[Event] | None = None) -> None:
        for item in self._inflight:
            if item.run is not None:   # it may or may not have arrived: never resent blindly
                self._lost(events, item.run, "unacked", "session changed before the run was acknowledged")
        self.state = HostState.HANDSHAKING
        while self._next_session in self._foreign_sessions:   # never reopen the earlier host's
            self._next_session = self._next_session % 255 + 1
        self.session = self._next_session
        self._next_session = self._next_session % 255 + 1
        self._my_sessions.add(self.session)
        self._resume = resume
        self._hello_at = -1e18
        self._hello_tries = 0
        self._inflight.clear()
        self._next_seq = 0

    def _on_identify(self, identify: M.Identify, now: float, events: list[Event]) -> None:
        if self.state is not HostState.HANDSHAKING:
            return
        if identify.version != VERSION or identify.protocol_major != CONSTANTS["protocol_major"]:
            raise VersionMismatchError(VERSION, identify.version)
        if identify.session != self.session:
            return
        if self.session in self._hello_marks:
            self._prove(self._hello_marks[self.session])
        if self._hello_tries == 1 and self.rtt.srtt is None:
            self.rtt.sample(now - self._hello_at)     # the first RTT sample: an unrepeated hello
        executed = identify.executed
        if self._resume_from is not None:
            session, confirmed, sent = self._resume_from
            if identify.retained_session != session:
                raise ResumeError(f"the MCU's executed count belongs to session {identify.retained_session}, "
                                  f"not {session}: another host streamed since, or it rebooted cold")
            if executed < confirmed or (sent is not None and executed > sent):
                upper = "" if sent is None else f"..{sent}"
                raise ResumeError(f"the MCU says {executed} commands ran; the earlier host knew {confirmed}{upper}")
            self._resume_from = None
            self.executed = self.sent_index = self.queued_index = self._base = executed
        elif self._resume:
            if identify.retained_session not in self._my_sessions:
                raise ResumeError("the MCU rebooted without its retained executed count "
                                  f"(session {identify.retained_session}); cannot tell which commands ran")
            if executed < self.executed or executed > self.sent_index:
                raise ResumeError(f"the MCU says {executed} commands ran; host knows {self.executed}..{self.sent_index}")
        self.identify = identify
        if self._boot_count is not None and identify.boot_count > self._boot_count:
            events.append(McuReset(identify.boot_count, identify.executed))
            self._reset_seen = True
            self._runs_reset(events)            # a reset seen first as a lost session
        self._boot_count = identify.boot_count
        self.state = HostState.CONNECTED
        self._note_executed(executed, events)
        self._rewind_to_executed(events)
        self._reset_seen = False
        self._last_ping = now
        self._last_rx = now                    # from here on, silence means a lost link
        events.append(Connected(identify, self._resume))

    def _rewind_to_executed(self, events: list[Event]) -> None:
        """Forget everything in flight; resend commands from the executed index on."""
        self._inflight.clear()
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

    def _on_boot(self, boot_count: int, events: list[Event], executed: int | None = None) -> None:
        if self._boot_count is not None and boot_count <= self._boot_count:
            return
        if self._boot_count is None and self.state is not HostState.CONNECTED:
            return
        self._boot_count = boot_count
        events.append(McuReset(boot_count, executed))
        self._reset_seen = True
        self._runs_reset(events)
        if self._stop_pending:
            self._stop_done(self.executed, events)
        if self.identify is not None:
            self._begin_handshake(resume=True, events=events)

    def _lost(self, events: list[Event] | None, run: _Run, stage: str, reason: str) -> None:
        if events is not None:
            events.append(RunLost(run.request, run.program_crc, stage, reason))

    def _runs_reset(self, events: list[Event]) -> None:
        """A reset ends every program run: report each one the host was following."""
        for run in self._runs:
            self._lost(events, run, "running" if run.started else "acked", "MCU reset")
        self._runs.clear()

    def _runs_state(self, state: int, events: list[Event]) -> None:
        if not self._runs:
            return
        run = self._runs[0]
        if state == McuState.RUNNING and not run.started:
            run.started = True
            events.append(RunStarted(run.request, run.program_crc))
        elif state != McuState.RUNNING and run.started:
            self._runs.pop(0)
            events.append(RunFinished(run.request, run.program_crc))

    def _lose_session(self, reason: str, events: list[Event]) -> None:
        events.append(SessionLost(reason))
        if self._stop_pending:
            return
        self._begin_handshake(resume=True, events=events)

    def _discard_stream(self, events: list[Event], reason: str) -> int:
        """The MCU ended the stream (stop, crash): drop what did not run; returns how many."""
        discarded = self.queued_index - self.executed
        self._commands.clear()
        self._base = self.executed
        self.queued_index = self.sent_index = self.executed
        self._outbox = deque(i for i in self._outbox if not isinstance(i, _StreamTo))
        for item in self._inflight:
            if item.run is not None:
                self._lost(events, item.run, "unacked", reason)
        for run in self._runs:                 # it ends a running program too
            self._lost(events, run, "running" if run.started else "acked", reason)
        self._runs.clear()
        self._inflight.clear()
        return discarded

    def _stop_done(self, executed: int, events: list[Event]) -> None:
        self._stop_pending = False
        self._note_executed(executed, events)
        discarded = self._discard_stream(events, "stopped")
        events.append(Stopped(self._stop_id, self.executed, discarded))
        self.session = 0
        self.state = HostState.IDLE
        if self._outbox:
            self._begin_handshake(resume=True)

    # ---- acks and retransmission ----------------------------------------------------------

    def _note_executed(self, executed: int, events: list[Event], retained_session: int | None = None) -> None:
        if retained_session is not None and retained_session not in self._my_sessions:
            return
        executed = min(executed, self.sent_index if self.state is HostState.CONNECTED else self.queued_index)
        if executed > self.executed:
            events.append(Executed(self.executed, executed))
            self.executed = executed
            while self._base < executed and self._commands:
                self._commands.popleft()
                self._base += 1

    def _on_ack(self, ack_seq: int, now: float, events: list[Event]) -> None:
        if not self._inflight:
            return
        mod = self.config.seq_mod
        count = _seq_distance(self._inflight[0].seq, ack_seq, mod)
        if count == 0 or count > len(self._inflight):
            return
        newest = None
        clean = True                 # no frame of this ack waited for a retransmission
        for _ in range(count):
            newest = self._inflight.popleft()
            clean = clean and not newest.retransmitted and not newest.held
            if newest.run is not None:
                self._runs.append(newest.run)
        assert newest is not None
        # some copy of ``newest`` was consumed, so everything before its first copy was too
        self._prove(newest.first_end)
        if clean:   # Karn: a frame held behind a gap, or after a resent one, measures the loss
            self.rtt.sample(now - newest.sent_at)
        self.rtt.backoff = 1
        self._timer_at = now   # RFC 6298 5.3: restart the timer when new data is acknowledged

    def _mark_held(self, expected: int, mask: int) -> None:
        """Frames the MCU reports holding after the gap at ``expected`` need no resend."""
        if not mask:
            return
        mod = self.config.seq_mod
        for item in self._inflight:
            ahead = _seq_distance(expected, item.seq, mod)
            if 1 <= ahead <= 16 and mask >> (ahead - 1) & 1:
                item.held = True

    @property
    def byte_error_rate(self) -> float:
        """Bad frames per byte received from the MCU, recent bytes weighted most."""
        return self._rx_bad / self._rx_bytes if self._rx_bytes else 0.0

    def _on_nak(self, expected: int, now: float, out: bytearray) -> None:
        """Go back to ``expected``: a nak named it, or a status showed nothing after it arrived."""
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
        guard = self.rtt.smoothed
        if self._last_nak and self._last_nak[0] == expected and now - self._last_nak[1] < guard:
            return
        self._last_nak = (expected, now)
        # selective repeat: resend every frame in flight the MCU does not hold (measured: waiting
        # for frames that may still be on their way costs more timeouts than resending them)
        self._retransmit(now, out)

    def _retransmit(self, now: float, out: bytearray,
                    which: Callable[[int, _InFlight], bool] = lambda i, item: True) -> None:
        """Resend the frames in flight that ``which`` picks and the MCU does not hold, as far
        as the RX byte window allows now; the rest follow (in order, before any new frame) as
        replies free room."""
        self._timer_at = now
        for i, item in enumerate(self._inflight):
            if which(i, item) and not item.held:
                item.due = True
        self._resend_some(now, out)

    @property
    def _resend_pending(self) -> bool:
        return any(item.due for item in self._inflight)

    def _resend_some(self, now: float, out: bytearray) -> None:
        for item in self._inflight:
            if not self._line_ready():
                return
            if not item.due:
                continue
            if item.held:                      # the MCU has it after all
                item.due = False
                continue
            if not self._fits(len(item.wire)):
                return
            self._emit(out, item.wire)
            item.sent_at = now
            item.retransmitted = True
            item.due = False
            self.stats["retransmits"] += 1

    # ---- output ---------------------------------------------------------------------------

    def _pump(self, now: float, events: list[Event]) -> bytes:
        out = bytearray()
        cfg = self.config
        if (self.link_up and self._last_rx is not None
                and now - self._last_rx >= cfg.link_lost_misses * cfg.heartbeat_interval):
            self.link_up = False
            events.append(LinkLost(now - self._last_rx))
        if self._stop_pending and now - self._stop_sent_at >= cfg.stop_retry:
            wire = encode_frame(M.to_frame(M.Stop(self._stop_wire), session=self.session))
            # never more than the ring holds: a stop copy that would overflow it waits for a reply
            if self.identify is None or self.rx_outstanding + len(wire) <= self.identify.rx_capacity:
                end = self._emit(out, wire)
                self._stop_marks.setdefault(self._stop_wire, end)
                self._stop_sent_at = now
        if self.state is HostState.HANDSHAKING:
            if now - self._hello_at >= cfg.rto_initial:
                if cfg.handshake_attempts is not None and self._hello_tries >= cfg.handshake_attempts:
                    raise ProtocolTimeoutError(f"no identify after {self._hello_tries} hellos")
                flags = RESUME if self._resume else 0
                end = self._emit(out, encode_frame(M.to_frame(
                    M.Hello(VERSION, CONSTANTS["protocol_major"], self.session, flags))))
                self._hello_marks.setdefault(self.session, end)
                self._hello_at = now
                self._hello_tries += 1
            return bytes(out)
        if self.state is not HostState.CONNECTED:
            return bytes(out)
        if self._inflight and now - self._timer_at >= self.rto:
            self.stats["timeouts"] += 1
            self.rtt.backoff = min(self.rtt.backoff * 2, cfg.rto_backoff_max)
            self._retransmit(now, out)
        else:
            self._resend_some(now, out)
        pending = self._resend_pending
        blocked = pending and self._line_ready()
        if not self._stop_pending and not pending:
            blocked = self._fill_window(now, out)
        # window blocked by bytes no reply has accounted for (lost on the line, or the MCU is
        # slow): a ping probes, its status echo proves everything before it consumed
        probe_every = self.config.rto_min
        probe = blocked and self.rx_outstanding > 0 and now - self._probe_at >= probe_every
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
        if len(self._ping_times) > 16:
            self._ping_times.clear()
        self._ping_times[self._stamp] = now
        self._last_ping = now

    def _fill_window(self, now: float, out: bytearray) -> bool:
        """Send new sequenced frames; True when the RX byte window (not credit) stopped it."""
        ident = self.identify
        assert ident is not None
        while self._outbox and len(self._inflight) < self.config.window and self._line_ready():
            head = self._outbox[0]
            message: M.Message
            if isinstance(head, _StreamTo):
                batch, count = self._next_batch(head.end, ident)
                if batch is None:
                    return False
                message = batch
            elif isinstance(head, _Upload):
                self._outbox.popleft()
                self._uploading = head
                self._expand_upload(head)
                continue
            elif isinstance(head, _Run):
                message, count = M.Run(head.program_crc, head.flags), 0
            else:
                message, count = head, 0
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
            self._next_seq = (self._next_seq + 1) % self.config.seq_mod
            self.stats["sent_frames"] += 1
        return False

    def _next_batch(self, end: int, ident: M.Identify) -> tuple[M.Stream | None, int]:
        credit = ident.stream_capacity - (self.sent_index - self.executed)
        room = min(self._tail_room(M.Stream), self._adaptive_tail())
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

    def _adaptive_tail(self) -> int:
        """Command bytes per stream frame that maximise goodput at the measured byte error
        rate p (``byte_error_rate``, measured on frames from the MCU): a frame of L = O + n
        wire bytes (O: frame overhead) carrying n command bytes arrives with s = (1 - p)**L,
        and under go-back-N each loss also costs about ``loss_waste`` frames already sent
        behind it, so n maximises n / L * s / (1 + (1 - s) * loss_waste)."""
        p = self.byte_error_rate
        if not self.config.adaptive_frames or p < 1e-4:
            return MAX_PAYLOAD
        return _best_tail(round(min(p, 0.5), 4), self.config.loss_waste, self.config.min_stream_tail)

    def _tail_room(self, cls: type[M.Message]) -> int:
        """Tail bytes a frame of ``cls`` may carry so that the frame fits the byte window."""
        fixed = cls.DEF.fixed_size
        return min(MAX_PAYLOAD - fixed, self._data_limit() - fixed - _FRAME_OVERHEAD)

    def _expand_upload(self, upload: _Upload) -> None:
        program, size = upload.program, max(1, min(self.config.chunk_size, self._tail_room(M.UploadChunk)))
        items: list[_Outgoing] = [M.UploadBegin(len(program), crc32(program))]
        items += [M.UploadChunk(o, program[o:o + size]) for o in range(0, len(program), size)]
        items.append(M.UploadCommit(crc32(program)))
        for item in reversed(items):
            self._outbox.appendleft(item)

