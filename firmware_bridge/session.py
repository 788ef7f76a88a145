"""Real-clock sessions: the sans-IO ``HostLink`` driven over a :class:`Link`.

A :class:`Session` owns one HostLink and one Link. Its loop polls the HostLink on the link's
clock (the wall clock, or the emulator's virtual clock for ``emu://?speed=0``), writes what it
says to send, reads what arrives and feeds it back, and turns the events into what a command
needs: commands executed, telemetry rows (written as they arrive), resets, crashes.

* :meth:`Session.stream`: send a Program live with flow control; Ctrl-C sends stop first.
* :meth:`Session.flash`: upload, verify and commit; the board keeps its old program until the
  commit is verified, so an interrupted flash can simply be run again.
* :meth:`Session.run_stored`: run the stored program and follow it to its end.
* :meth:`Session.monitor`: listen, reporting telemetry as it arrives.

A port that disappears mid-session (a USB board unplugged) is reopened for up to
``reconnect_timeout`` seconds; the HostLink then resumes from the board's executed index, so
nothing is lost or run twice. If it does not come back, :class:`PortLost` says how many
commands were confirmed executed.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from export.program import Program
from firmware_bridge.emulator import CRASH_CODE
from firmware_bridge.errors import (BridgeError, Crashed, NoAnswer, PortLost, ProgramTooLarge,
                                    RunFailedError)
from firmware_bridge.links.base import Link
from firmware_bridge.recorder import TelemetryRecorder
from protocol import messages as M
from protocol.config import LinkConfig
from protocol.errors import MessageError, ProtocolTimeoutError
from protocol.events import (Connected, Executed, LinkLost, LinkRestored, McuError, McuReset,
                             ProgramStored, RunFailed, RunFinished, RunLost, RunStarted, SessionLost,
                             Stopped, TelemetryReceived, UploadRestarted)
from protocol.frames import FrameDecoder, crc32
from protocol.host import HostLink, HostState

UPLOAD_MESSAGES = (M.UploadBegin.ID, M.UploadChunk.ID, M.UploadCommit.ID)
UPLOAD_ERRORS = ("upload_too_large", "upload_crc_mismatch", "upload_bad_offset", "upload_incomplete",
                 "upload_not_begun", "busy")


@dataclass
class SessionStats:
    """The counters every command's ``--json`` summary reports (one vocabulary)."""

    commands_sent: int = 0
    commands_executed: int = 0
    retransmits: int = 0
    duplicates_dropped: int = 0
    crc_errors: int = 0
    resets_seen: int = 0
    link_lost: int = 0
    reconnects: int = 0
    telemetry_rows: int = 0
    elapsed_s: float = 0.0
    predicted_s: float | None = None
    measured_s: float = 0.0

    def as_json(self) -> dict[str, Any]:
        return {
            "commands_sent": self.commands_sent,
            "commands_executed": self.commands_executed,
            "retransmits": self.retransmits,
            "duplicates_dropped": self.duplicates_dropped,
            "crc_errors": self.crc_errors,
            "resets_seen": self.resets_seen,
            "link_lost": self.link_lost,
            "reconnects": self.reconnects,
            "telemetry_rows": self.telemetry_rows,
            "elapsed_s": round(self.elapsed_s, 6),
            "predicted_s": None if self.predicted_s is None else round(self.predicted_s, 6),
            "measured_s": round(self.measured_s, 6),
        }


@dataclass
class _Watch:
    """What the loop is waiting for; set by event handlers."""

    stored: ProgramStored | None = None
    upload_error: str | None = None
    run_request: int | None = None
    run_done: str | None = None          # finished / failed: why / lost: why
    stopped: Stopped | None = None
    crash: McuError | None = None
    errors: list[McuError] = field(default_factory=list)


class Session:
    """One host session over one link (see the module docstring)."""

    def __init__(self, link: Link, *, config: LinkConfig | None = None,
                 recorder: TelemetryRecorder | None = None, reconnect_timeout: float = 5.0,
                 connect_timeout: float = 5.0, on_progress: Callable[[int, int], None] | None = None,
                 on_telemetry: Callable[[Any], None] | None = None) -> None:
        self.link = link
        self.config = config or LinkConfig()
        first = int.from_bytes(os.urandom(1), "little") % 255 + 1   # a new session id per process
        self.host = HostLink(self.config, first_session=first)
        self.recorder = recorder
        self.reconnect_timeout = reconnect_timeout
        self.connect_timeout = connect_timeout
        self.on_progress = on_progress
        self.on_telemetry = on_telemetry
        self.stats = SessionStats()
        self.watch = _Watch()
        self.status: Any = None              # the last status frame seen (sniffed)
        self._sniffer = FrameDecoder()
        self._seen: set[tuple[int, int, int]] = set()
        self._progress_total = 0
        self._started = link.time()
        self._tick = 0.01 if link.virtual else 0.005

    # ---- the loop -------------------------------------------------------------------------

    def _send(self, data: bytes) -> None:
        if data:
            self.link.write(data)

    def _sniff(self, data: bytes) -> None:
        """Keep the last status (program CRC, state) the HostLink does not report as an event."""
        for item in self._sniffer.feed(data):
            if isinstance(item, Exception):
                continue
            try:
                message = M.from_frame(item)
            except MessageError:   # the host machine counts it as a bad frame
                continue
            if isinstance(message, M.Status):
                self.status = message

    def _once(self) -> None:
        """One turn: poll the host machine, read what arrived (up to a tick), feed it."""
        out, events = self.host.poll(self.link.time())
        self._send(out)
        self._handle(events)
        data = self.link.read(self._tick)
        if data:
            self._sniff(data)
            out, events = self.host.feed(data, self.link.time())
            self._send(out)
            self._handle(events)
        self._update_stats()

    def step(self) -> None:
        """One turn of the loop; a lost port is reopened (see reconnect_timeout)."""
        try:
            self._once()
        except PortLost as lost:
            self._reconnect(lost)
        except ProtocolTimeoutError:
            raise self._no_answer() from None

    def _no_answer(self) -> NoAnswer:
        bad = self.host.stats.get("bad_frames", 0)
        got = self.link.bytes_read
        if got and bad:
            hint = f"{got} bytes arrived but no valid frame ({bad} bad): wrong --baud, or not micromouse firmware?"
        elif got:
            hint = f"{got} bytes arrived but no answer to hello: not micromouse firmware?"
        else:
            hint = "nothing arrived: is the board powered and running its firmware?"
        return NoAnswer(f"no answer from {self.link.channel} at {self.link.baud} baud: {hint}")

    def _reconnect(self, lost: PortLost) -> None:
        self.stats.link_lost += 1
        deadline = self.link.time() + self.reconnect_timeout
        while self.link.time() < deadline:
            self._pause(0.2)
            try:
                self.link.reopen()
            except (BridgeError, OSError):   # still gone (PortLost, PortNotFound, PortBusy ...)
                continue
            self.stats.reconnects += 1
            return
        total = self._progress_total
        raise PortLost(f"{lost}; not back after {self.reconnect_timeout:g} s: {self.host.executed} of "
                       f"{total} commands confirmed executed (the board stops by itself within "
                       f"{self.config.host_timeout:g} s); stream again with --from {self.host.executed} "
                       "once the board is back at that point") from None

    def _pause(self, seconds: float) -> None:
        wait = getattr(self.link, "wait", None)
        if wait is not None:
            wait(seconds)
        else:
            time.sleep(seconds)

    def _pump_until(self, done: Callable[[], bool], *, timeout: float | None = None,
                    what: str = "the board") -> None:
        deadline = None if timeout is None else self.link.time() + timeout
        while not done():
            if self.watch.crash is not None:
                return
            if deadline is not None and self.link.time() > deadline:
                raise NoAnswer(f"{what} did not finish within {timeout:g} s on {self.link.channel}")
            self.step()

    def _update_stats(self) -> None:
        stats = self.host.stats
        self.stats.retransmits = stats.get("retransmits", 0)
        self.stats.crc_errors = stats.get("bad_frames", 0)
        self.stats.elapsed_s = self.link.time() - self._started

    # ---- events ---------------------------------------------------------------------------

    def _handle(self, events: list[Any]) -> None:
        for event in events:
            if isinstance(event, Executed):
                self.stats.commands_executed += event.end - event.first
                if self.on_progress is not None:
                    self.on_progress(self.host.executed, self._progress_total)
            elif isinstance(event, TelemetryReceived):
                self._telemetry(event.telemetry)
            elif isinstance(event, McuReset):
                self.stats.resets_seen += 1
            elif isinstance(event, McuError):
                self.watch.errors.append(event)
                if event.code == CRASH_CODE:
                    self.watch.crash = event
                    self.host.stop()          # make sure nothing else runs; keep the link
                elif event.ref_msg == M.Run.ID:
                    # HostLink reports RunFailed only after the run's ack, which the MCU sends
                    # after its error: the refusal itself is the answer
                    if self.watch.run_request is not None and self.watch.run_done is None:
                        self.watch.run_done = f"failed: {event.name}"
                elif event.name in UPLOAD_ERRORS and event.ref_msg in UPLOAD_MESSAGES:
                    self.watch.upload_error = event.name
            elif isinstance(event, ProgramStored):
                self.watch.stored = event
            elif isinstance(event, RunStarted):
                pass
            elif isinstance(event, RunFinished):
                if event.request == self.watch.run_request:
                    self.watch.run_done = "finished"
            elif isinstance(event, RunFailed):
                if event.request == self.watch.run_request:
                    self.watch.run_done = f"failed: {event.error}"
            elif isinstance(event, RunLost):
                if event.request == self.watch.run_request:
                    self.watch.run_done = f"lost ({event.stage}): {event.reason}"
            elif isinstance(event, Stopped):
                self.watch.stopped = event
            elif isinstance(event, LinkLost):
                self.stats.link_lost += 1
            elif isinstance(event, (Connected, LinkRestored, SessionLost, UploadRestarted)):
                pass

    def _telemetry(self, telemetry: Any) -> None:
        key = (telemetry.source, telemetry.index, telemetry.start_tick)
        if key in self._seen:
            self.stats.duplicates_dropped += 1
            return
        self._seen.add(key)
        self.stats.measured_s += telemetry.duration_ticks / 1000.0
        crash = self.watch.crash
        crashed = crash is not None and crash.detail == telemetry.index
        if self.recorder is not None:
            emulator = getattr(self.link, "emulator", None)   # in-process: its sensors' walls
            walls = emulator.sensed.get(("stream" if telemetry.source == 0 else "program", telemetry.index), "") \
                if emulator is not None else ""
            self.recorder.record(telemetry, crashed=crashed, walls=walls)
            self.stats.telemetry_rows = self.recorder.rows
        if self.on_telemetry is not None:
            self.on_telemetry(telemetry)

    # ---- requests -------------------------------------------------------------------------

    def connect(self) -> Any:
        """Handshake; returns the board's identify (raises NoAnswer, VersionMismatchError)."""
        self.host.connect()
        deadline = self.link.time() + self.connect_timeout
        while self.host.state is not HostState.CONNECTED:
            if self.link.time() > deadline:
                raise self._no_answer()
            self.step()
        return self.host.identify

    def stream(self, program: Program, *, first: int = 0) -> SessionStats:
        """Stream ``program`` from command ``first``; returns when every command ran.
        Raises Crashed when the mouse hits a wall; Ctrl-C stops the mouse, then re-raises."""
        motions = program.motions[first:]
        if self.host.state is not HostState.CONNECTED:
            self.connect()
        base = self.host.queued_index
        if self.recorder is not None:
            self.recorder.begin("stream", program, offset=first - base)
        self._progress_total = base + len(motions)
        indices = self.host.stream(motions)
        self.stats.commands_sent += len(indices)
        try:
            self._pump_until(lambda: self.host.executed >= indices.stop)
            self._await_telemetry(0, indices)
        except KeyboardInterrupt:
            self.stop()
            raise
        if self.watch.crash is not None:
            self._finish_stop()
            raise self._crashed(program, first - base)
        return self.stats

    def _await_telemetry(self, source: int, indices: range, grace: float = 1.0) -> None:
        """Executed is reported as a command starts, and acks overtake telemetry in the MCU's
        transmit queue: give the last records up to ``grace`` seconds to arrive (telemetry is
        best effort; only when some arrived at all)."""
        if not any(s == source and i in indices for s, i, _ in self._seen):
            return
        deadline = self.link.time() + grace
        while self.link.time() < deadline and self.watch.crash is None:
            have = {i for s, i, _ in self._seen if s == source}
            if all(i in have for i in indices):
                return
            self.step()

    def flash(self, program: Program, *, timeout: float = 60.0) -> SessionStats:
        """Upload, verify and commit ``program`` (the old one stays valid until the commit)."""
        data = program.to_bytes()
        identify = self.connect() if self.host.state is not HostState.CONNECTED else self.host.identify
        capacity: int = getattr(identify, "program_capacity")
        if len(data) > capacity:
            raise ProgramTooLarge(f"program is {len(data)} bytes; {self.link.channel} stores at most {capacity}")
        self._progress_total = len(data)
        self.watch.stored = None
        self.watch.upload_error = None
        self.host.upload(data)
        crc = crc32(data)
        try:
            self._pump_until(lambda: (self.watch.stored is not None and self.watch.stored.crc == crc)
                             or self.watch.upload_error is not None, timeout=timeout, what="the upload")
        except KeyboardInterrupt:
            self.stop()
            raise
        if self.watch.upload_error is not None:
            raise RunFailedError(f"{self.link.channel} refused the upload: {self.watch.upload_error}"
                                 " (its previous program is unchanged)")
        self.stats.commands_sent += len(program)
        return self.stats

    def run_stored(self, program: Program | None = None, *, program_crc: int | None = None,
                   timeout: float | None = None) -> SessionStats:
        """Run the stored program (CRC from ``program``, ``program_crc`` or the board's status)."""
        if self.host.state is not HostState.CONNECTED:
            self.connect()
        if program_crc is None and program is not None:
            program_crc = program.crc32
        if program_crc is None:
            self._pump_until(lambda: self.status is not None, timeout=2.0, what="the board's status")
            program_crc = self.status.program_crc
            if not program_crc:
                raise RunFailedError(f"{self.link.channel} has no stored program (flash one first)")
        if self.recorder is not None:
            self.recorder.begin("program", program, offset=0)
        self._progress_total = len(program) if program is not None else 0
        self.watch.run_done = None
        self.watch.run_request = self.host.run(program_crc)
        try:
            self._pump_until(lambda: self.watch.run_done is not None, timeout=timeout, what="the run")
        except KeyboardInterrupt:
            self.stop()
            raise
        if self.watch.crash is not None:
            self._finish_stop()
            raise self._crashed(program, 0)
        if self.watch.run_done != "finished":
            raise RunFailedError(f"run on {self.link.channel} {self.watch.run_done}")
        return self.stats

    def monitor(self, seconds: float | None = None) -> SessionStats:
        """Listen for ``seconds`` (None: until Ctrl-C), reporting telemetry as it arrives."""
        if self.host.state is not HostState.CONNECTED:
            self.connect()
        if self.recorder is not None:
            self.recorder.begin("program", None, offset=0)
        end = None if seconds is None else self.link.time() + seconds
        try:
            self._pump_until(lambda: end is not None and self.link.time() >= end)
        except KeyboardInterrupt:
            pass
        return self.stats

    def stop(self, timeout: float = 2.0) -> Stopped | None:
        """Stop the mouse now (overtakes everything queued) and wait for the board to confirm."""
        self.watch.stopped = None
        self.on_progress = None             # a progress bar must not interrupt the stop
        self.host.stop()
        self._finish_stop(timeout)
        return self.watch.stopped

    def _finish_stop(self, timeout: float = 2.0) -> None:
        deadline = self.link.time() + timeout
        while self.watch.stopped is None and self.link.time() < deadline:
            try:
                self.step()
            except (PortLost, NoAnswer):
                return

    def _crashed(self, program: Program | None, offset: int) -> Crashed:
        event = self.watch.crash
        assert event is not None
        index = event.detail + offset
        text = ""
        if program is not None and 0 <= index < len(program):
            text = f" ({program.commands[index].text})"
        where = self.recorder.where(index) if self.recorder is not None else ""
        return Crashed(f"the mouse crashed into a wall at command {index}{text}{where}; it stopped there")

    def close(self) -> None:
        self.link.close()
        if self.recorder is not None:
            self.recorder.close()
