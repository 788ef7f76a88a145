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

Across processes: a stream keeps a small resume file (:class:`ResumeState`, JSON, next to the
telemetry logs: ``timing_data/<robot>/stream-resume.json``) naming the board session and the
confirmed index; ``Session.stream(program, resume=state)`` in a new process continues that
stream exactly once (``HostLink.resume``: the board's executed count decides where).

The HostLink is paced at the link's line rate (``LinkConfig.tx_rate = baud / 10``), so a stop
never waits behind more than a few ms of queued frames, and frames are not written faster than
the UART carries them.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

from export.program import Program
from planner.files import write_atomically
from firmware_bridge.errors import (BadResumeFile, BridgeError, Crashed, Interrupted, NoAnswer,
                                    PortLost, ProgramTooLarge, RunFailedError)
from firmware_bridge.links.base import Link
from firmware_bridge.recorder import TelemetryRecorder
from protocol import messages as M
from protocol.config import POSE_UNKNOWN, TELEMETRY_CRASHED, LinkConfig
from protocol.errors import MessageError, ProtocolTimeoutError
from protocol.events import (Connected, Crashed as CrashEvent, Executed, LinkLost, LinkRestored,
                             McuError, McuReset, ProgramStored, RunFailed, RunFinished, RunLost,
                             RunStarted, SessionLost, Stopped, TelemetryReceived, UploadFailed,
                             UploadRestarted)
from protocol.frames import MAX_WIRE, FrameDecoder, crc32
from protocol.host import HostLink, HostState

RESUME_FILE = "stream-resume.json"
HEADINGS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


@dataclass(frozen=True)
class ResumeState:
    """What a new process needs to continue a stream exactly once (the resume file).

    ``session``: the board session the stream last had; ``executed``: the stream index the
    host had confirmed executed (a lower bound: the board's own count decides); ``offset``:
    program command = stream index + offset; ``program_crc`` names the program; ``run_id``
    the telemetry log the rows go on being appended to."""

    session: int
    executed: int
    offset: int
    program_crc: int
    program_length: int
    run_id: str = ""
    port: str = ""

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "ResumeState":
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            return cls(**{k: data[k] for k in ("session", "executed", "offset", "program_crc", "program_length")},
                       run_id=str(data.get("run_id", "")), port=str(data.get("port", "")))
        except FileNotFoundError:
            raise BadResumeFile(f"{path}: no stream to resume (no resume file)", path=str(path)) from None
        except OSError as error:
            raise BadResumeFile(f"{path}: cannot read: {error.strerror}", path=str(path)) from None
        except (ValueError, KeyError, TypeError) as error:
            raise BadResumeFile(f"{path}: not a stream resume file ({error})", path=str(path)) from None

    def save(self, path: str | os.PathLike[str]) -> None:
        """Written whole to a temporary file, then renamed: a crash leaves the old or the new."""
        write_atomically(path, (json.dumps(asdict(self)) + "\n").encode("utf-8"))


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
    crash: CrashEvent | None = None
    crash_row: Any = None                # the crashed command's telemetry, when it arrived
    errors: list[McuError] = field(default_factory=list)


class Session:
    """One host session over one link (see the module docstring)."""

    def __init__(self, link: Link, *, config: LinkConfig | None = None,
                 recorder: TelemetryRecorder | None = None, reconnect_timeout: float = 5.0,
                 connect_timeout: float = 5.0, on_progress: Callable[[int, int], None] | None = None,
                 on_telemetry: Callable[[Any], None] | None = None,
                 resume_path: str | os.PathLike[str] | None = None) -> None:
        self.link = link
        config = config or LinkConfig()
        if config.tx_rate is None and link.baud:
            # pace writes at the line rate: a stop then waits behind at most tx_lead of bytes
            config = replace(config, tx_rate=link.baud / 10.0)
        self.config = config
        first = int.from_bytes(os.urandom(1), "little") % 255 + 1   # a new session id per process
        self.host = HostLink(self.config, first_session=first)
        self.resume_path = Path(resume_path) if resume_path is not None else None
        self._resume: ResumeState | None = None        # what the resume file says now
        self.stream_offset = 0                          # program command = stream index + this
        self.stream_first = 0                           # the program command the stream began at
        self._dropped_before = 0                        # status.telemetry_dropped as a stream began
        self._resume_saved_at = -1e18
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
        # events first: a new session is in the resume file before frames of it leave
        out, events = self.host.poll(self.link.time())
        self._handle(events)
        self._send(out)
        data = self.link.read(self._tick)
        if data:
            self._sniff(data)
            out, events = self.host.feed(data, self.link.time())
            self._handle(events)
            self._send(out)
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
        elif got and self.link.baud and self.link.baud * self.connect_timeout / 10 < 2 * MAX_WIRE:
            # a handshake's frames need more than the wait at this rate: the line is the reason
            hint = (f"{got} bytes arrived, but the handshake cannot finish in "
                    f"{self.connect_timeout:g} s at {self.link.baud} baud: use a faster --baud")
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
        self._save_resume(force=True)
        again = ("run the same stream command with --resume once the board is back (it goes on "
                 "where the board is, nothing twice)") if self.resume_path is not None and self._resume \
            else f"stream again with --from {self.host.executed + self.stream_offset} once the board is back at that point"
        raise PortLost(f"{lost}; not back after {self.reconnect_timeout:g} s: {self.host.executed} of "
                       f"{total} commands confirmed executed (the board stops by itself within "
                       f"{self.config.host_timeout:g} s); {again}") from None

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
            elif isinstance(event, CrashEvent):
                self.watch.crash = event      # the board stopped and ended the stream itself
            elif isinstance(event, UploadFailed):
                self.watch.upload_error = event.error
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
            elif isinstance(event, Connected):
                self._save_resume(force=True)
            elif isinstance(event, (LinkRestored, SessionLost, UploadRestarted)):
                pass
            if isinstance(event, Executed):
                self._save_resume()

    def _telemetry(self, telemetry: Any) -> None:
        key = (telemetry.source, telemetry.index, telemetry.start_tick)
        if key in self._seen:
            self.stats.duplicates_dropped += 1
            return
        self._seen.add(key)
        self.stats.measured_s += telemetry.duration_ticks / 1000.0
        if telemetry.flags & TELEMETRY_CRASHED:
            self.watch.crash_row = telemetry
        if self.recorder is not None:
            self.recorder.record(telemetry)
            self.stats.telemetry_rows = self.recorder.rows
        if self.on_telemetry is not None:
            self.on_telemetry(telemetry)

    # ---- requests -------------------------------------------------------------------------

    def connect(self) -> Any:
        """Handshake; returns the board's identify (raises NoAnswer, VersionMismatchError)."""
        self.host.connect()
        return self._connect_wait()

    def _connect_wait(self) -> Any:
        deadline = self.link.time() + self.connect_timeout
        while self.host.state is not HostState.CONNECTED:
            if self.link.time() > deadline:
                raise self._no_answer()
            self.step()
        return self.host.identify

    def stream(self, program: Program, *, first: int = 0, resume: ResumeState | None = None) -> SessionStats:
        """Stream ``program`` from command ``first``; returns when every command ran.

        ``resume``: continue the stream an earlier process left (its resume file) instead:
        the board says how far it got, and the stream goes on from exactly there (``first``
        is then ignored). Raises Crashed when the mouse hits a wall; Ctrl-C stops the mouse,
        then raises Interrupted (commands executed, whether the stop was confirmed). With a
        ``resume_path`` the resume file follows the stream, and is removed once every command
        ran."""
        if resume is not None:
            if (resume.program_crc, resume.program_length) != (program.crc32, len(program)):
                raise BadResumeFile(f"the stream to resume was another program (CRC 0x{resume.program_crc:08x}, "
                                    f"{resume.program_length} commands), not this one", path=str(self.resume_path or ""))
            if self.host.state is not HostState.IDLE or self.host.identify is not None:
                raise BadResumeFile("resume needs a fresh session", path=str(self.resume_path or ""))
            self.host.resume(resume.session, resume.executed)
            self._connect_wait()
            base = self.host.executed
            first = base + resume.offset
            if not 0 <= first <= len(program):
                raise BadResumeFile(f"the board is at stream index {base}, outside this program", path=str(self.resume_path or ""))
        else:
            if self.host.state is not HostState.CONNECTED:
                self.connect()
            base = self.host.queued_index
        motions = program.motions[first:]
        offset = self.stream_offset = first - base
        self.stream_first = first
        if self.recorder is not None:
            self.recorder.begin("stream", program, offset=offset)
        self._resume = ResumeState(self.host.session, self.host.executed, offset, program.crc32, len(program),
                                   self.recorder.run_id if self.recorder is not None else "", self.link.channel)
        self._save_resume(force=True)
        self._progress_total = base + len(motions)
        self._dropped_before = self._telemetry_dropped()
        indices = self.host.stream(motions)
        self.stats.commands_sent += len(indices)
        try:
            self._pump_until(lambda: self.host.executed >= indices.stop)
            self._await_telemetry(0, indices)
        except KeyboardInterrupt:
            confirmed = self.stop() is not None
            raise Interrupted("stream", executed=self.host.executed + offset, total=len(program),
                              stop_confirmed=confirmed) from None
        finally:
            self._save_resume(force=True)
        if self.watch.crash is not None:
            self._await_crash_row()
            raise self._crashed(program, offset)
        self._resume = None
        if self.resume_path is not None:   # every command ran: nothing is left to resume
            self.resume_path.unlink(missing_ok=True)
        return self.stats

    def _save_resume(self, *, force: bool = False) -> None:
        """Keep the resume file current: the session exactly (on every Connected), the
        confirmed index at most every 0.2 s (it is only a lower bound)."""
        if self.resume_path is None or self._resume is None or not self.host.session:
            return
        now = self.link.time()
        if not force and now - self._resume_saved_at < 0.2:
            return
        self._resume = replace(self._resume, session=self.host.session, executed=self.host.executed)
        try:
            self._resume.save(self.resume_path)
        except OSError as error:
            raise BadResumeFile(f"{self.resume_path}: cannot write the resume file: {error.strerror}",
                                path=str(self.resume_path)) from None
        self._resume_saved_at = now

    def _await_crash_row(self, grace: float = 0.5) -> None:
        """The crashed command's telemetry follows the board's error (control frames go first):
        give it ``grace`` seconds, for the pose in the message."""
        deadline = self.link.time() + grace
        while self.watch.crash_row is None and self.link.time() < deadline:
            try:
                self.step()
            except (PortLost, NoAnswer):
                return

    def _await_telemetry(self, source: int, indices: range, grace: float = 1.0) -> None:
        """Executed is reported as a command starts, and acks overtake telemetry in the MCU's
        transmit queue: give the last records up to ``grace`` seconds to arrive (telemetry is
        best effort; only when some arrived at all)."""
        if not any(s == source and i in indices for s, i, _ in self._seen):
            return
        deadline = self.link.time() + grace
        while self.link.time() < deadline and self.watch.crash is None:
            have = {i for s, i, _ in self._seen if s == source}
            missing = sum(1 for i in indices if i not in have)
            if missing <= self._telemetry_dropped() - self._dropped_before:
                return     # the board says it dropped that many (its transmit queue was full)
            self.step()

    def reported(self, source: int) -> int:
        """Commands of ``source`` (0 stream, 1 program) whose telemetry arrived, logged or not."""
        return len({i for s, i, _ in self._seen if s == source})

    def _telemetry_dropped(self) -> int:
        """status.telemetry_dropped of the latest status heard (0 before any)."""
        return int(self.status.telemetry_dropped) if self.status is not None else 0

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
            confirmed = self.stop() is not None
            raise Interrupted("flash", total=len(program), stop_confirmed=confirmed,
                              stored=self.watch.stored is not None and self.watch.stored.crc == crc) from None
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
                raise RunFailedError(self._no_program(None))
        if self.recorder is not None:
            self.recorder.begin("program", program, offset=0)
        self._progress_total = len(program) if program is not None else 0
        self.watch.run_done = None
        self.watch.run_request = self.host.run(program_crc)
        try:
            self._pump_until(lambda: self.watch.run_done is not None, timeout=timeout, what="the run")
        except KeyboardInterrupt:
            confirmed = self.stop() is not None
            raise Interrupted("run", executed=self.reported(1),
                              total=len(program) if program is not None else None,
                              stop_confirmed=confirmed) from None
        if self.watch.crash is not None:
            self._await_crash_row()
            raise self._crashed(program, 0)
        if self.watch.run_done == "failed: no_program":
            raise RunFailedError(self._no_program(program_crc))
        if self.watch.run_done != "finished":
            raise RunFailedError(f"run on {self.link.channel} {self.watch.run_done}")
        return self.stats

    def _no_program(self, wanted: int | None) -> str:
        """Why a run was refused for want of the program: the board holds none, or another."""
        held = self.status.program_crc if self.status is not None else 0
        if held and wanted is not None and held != wanted:
            what = (f"{self.link.channel} holds another program (CRC 0x{held:08x}), not this one "
                    f"(CRC 0x{wanted:08x}): store it first with `micromouse flash PROGRAM --port PORT`")
        else:
            what = (f"{self.link.channel} holds no program: store one first with "
                    "`micromouse flash PROGRAM --port PORT`")
        if getattr(self.link, "backend", "") == "emu" and not getattr(self.link, "flash_path", None):
            what += ("; an emu:// board starts erased in every command, so name a file that keeps "
                     "its flash between commands: emu://?maze=FILE&flash=board.flash")
        return what

    def monitor(self, seconds: float | None = None) -> SessionStats:
        """Listen for ``seconds`` (None: until Ctrl-C), reporting telemetry as it arrives.
        Ctrl-C raises Interrupted with the records received (the mouse is left alone)."""
        if self.host.state is not HostState.CONNECTED:
            self.connect()
        if self.recorder is not None:
            self.recorder.begin("program", None, offset=0)
        end = None if seconds is None else self.link.time() + seconds
        try:
            self._pump_until(lambda: end is not None and self.link.time() >= end)
        except KeyboardInterrupt:
            raise Interrupted("monitor", executed=len(self._seen)) from None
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
        """One line: where the board says the mouse stopped (its crash telemetry), which command."""
        event = self.watch.crash
        assert event is not None
        index = event.index + offset
        text = ""
        if program is not None and 0 <= index < len(program):
            text = f" ({program.commands[index].text})"
        row = self.watch.crash_row
        if row is not None and POSE_UNKNOWN not in (row.x, row.y, row.heading):
            where = (f"({(row.x - 1) // 2}, {(row.y - 1) // 2})" if row.x % 2 and row.y % 2
                     else f"half-cell point ({row.x}, {row.y})")
            place = f" at {where} heading {HEADINGS[row.heading % 8]},"
        else:   # the crash record was lost (best effort), or the board tracks no pose
            traced = self.recorder.where(index) if self.recorder is not None else ""
            place = f"{traced.lstrip(',')}," if traced else ""
        return Crashed(f"the mouse crashed into a wall{place} command {index}{text}; it stopped there")

    def close(self) -> None:
        self.link.close()
        if self.recorder is not None:
            self.recorder.close()
