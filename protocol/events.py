"""What the host reports to its application: one frozen dataclass per event, and ``Event``,
their union. ``HostLink.feed`` and ``HostLink.poll`` return lists of ``Event``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

from protocol import messages as M

@dataclass(frozen=True, slots=True)
class Connected:
    identify: M.Identify
    resumed: bool


@dataclass(frozen=True, slots=True)
class Executed:
    """Stream commands ``first .. end - 1`` ran (the MCU said so)."""

    first: int
    end: int


@dataclass(frozen=True, slots=True)
class TelemetryReceived:
    telemetry: M.Telemetry


@dataclass(frozen=True, slots=True)
class McuReset:
    """The MCU rebooted (``boot_count`` is its new count). ``executed`` is its retained stream
    index when known: the MCU counts a command executed *before* it starts it (at most once),
    so the command ``executed - 1`` may have been cut short, or never started at all, by the
    reset. The host resumes from ``executed`` and never resends that command."""

    boot_count: int
    executed: int | None = None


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
    """Run request ``request`` failed: the MCU refused it (``error``: no_program, busy ...; the
    MCU's error frame arrives before the run's ack, and the host matches it to the oldest run
    request in flight), or the running program crashed into a wall (``error`` "crash")."""

    request: int
    program_crc: int
    error: str


@dataclass(frozen=True, slots=True)
class Crashed:
    """The mouse drove into a wall (``error(crash)``): the command ``index`` of ``source``
    ("stream" or "program") stopped against it, the MCU ended the stream or program run and the
    session (SPEC.md section 5, crash). ``discarded`` stream commands will not run and are not
    resent; the host's stream index continues from ``executed`` (streaming again resumes)."""

    source: str
    index: int
    executed: int
    discarded: int


@dataclass(frozen=True, slots=True)
class UploadFailed:
    """The MCU refused the upload of ``length`` bytes with CRC ``crc`` (``error`` names why:
    upload_too_large, upload_crc_mismatch, busy ...); the rest of it is dropped, not resent.
    Its previous stored program is unchanged."""

    length: int
    crc: int
    error: str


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



Event = Union[Connected, Executed, TelemetryReceived, McuReset, SessionLost, Stopped, ProgramStored,
              LinkLost, LinkRestored, RunStarted, RunFinished, RunLost, RunFailed, UploadRestarted,
              UploadFailed, Crashed, McuError]
