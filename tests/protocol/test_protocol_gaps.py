"""The four gaps the bridge found (crash code, pose and walls in telemetry, RunFailed for a
refused run, resume from another host process), each pinned down by a directed test."""

import pytest

from protocol import messages as M
from protocol.channel import Wire
from protocol.config import (POSE_UNKNOWN, TELEMETRY_CRASHED, MotionOutcome, walls_byte,
                             walls_letters)
from protocol.definitions import ERROR_CODES, STATES
from protocol.errors import LinkStateError, ResumeError
from protocol.frames import crc32
from protocol.link import (Connected, Crashed, HostLink, LinkConfig, McuConfig, McuError, McuLink,
                           RunFailed, RunFinished, RunLost, TelemetryReceived, UploadFailed)
from protocol.opcodes import Motion, encode_motion

CFG = LinkConfig(seq_bits=3, handshake_attempts=None)


def commands(n):
    return [Motion("F", i % 63 + 1) for i in range(n)]


def raw(n):
    return [encode_motion(m) for m in commands(n)]


def connected(mcu_config, host=None):
    wire = Wire(host or HostLink(CFG), McuLink(CFG, mcu_config))
    wire.host.connect()
    wire.settle(limit=2, until=lambda: wire.host.state == "connected")
    return wire


def crash_at(index, source_log):
    """A duration hook that crashes the ``index``-th motion it runs."""
    def duration(raw_command):
        source_log.append(raw_command)
        if len(source_log) - 1 == index:
            return MotionOutcome(0.004, x=3, y=5, heading=2, walls=walls_byte("N", "NES"), crashed=True)
        return MotionOutcome(0.01, x=1, y=2 * len(source_log) + 1, heading=0, walls=walls_byte("EW", "NEW"))
    return duration


# ---- 1. crash -------------------------------------------------------------------------------

def test_crash_code_is_in_the_table():
    assert ERROR_CODES["crash"] == 19


def test_crash_in_a_stream_stops_discards_and_ends_the_session():
    runs = []
    wire = connected(McuConfig(stream_capacity=8, duration=crash_at(3, runs)))
    wire.host.stream(commands(20))
    wire.settle(limit=3, until=lambda: any(isinstance(e, Crashed) for e in wire.events))
    wire.settle(limit=0.5)
    crash = next(e for e in wire.events if isinstance(e, Crashed))
    assert crash == Crashed("stream", 3, 4, 16)
    error = next(e for e in wire.events if isinstance(e, McuError))
    assert (error.name, error.ref_msg, error.detail) == ("crash", M.Stream.ID, 3)
    # nothing after the crash ran, and the host does not resend the rest
    assert [i for i, _ in wire.stream_log()] == [0, 1, 2, 3]
    assert len(runs) == 4
    assert wire.mcu.state == STATES["stopped"] and wire.mcu.session == 0 and wire.mcu.executed == 4
    assert wire.host.state == "idle" and wire.host.executed == 4 and wire.host.queued_index == 4
    crashed_rows = [e.telemetry for e in wire.events if isinstance(e, TelemetryReceived)
                    and e.telemetry.flags & TELEMETRY_CRASHED]
    assert [(t.index, t.x, t.y, t.heading) for t in crashed_rows] == [(3, 3, 5, 2)]
    # streaming again continues after the crashed command (the operator decides to go on)
    wire.host.stream(commands(2))
    wire.settle(limit=3, until=lambda: wire.host.executed == 6)
    assert [i for i, _ in wire.stream_log()] == [0, 1, 2, 3, 4, 5]


def test_crash_in_a_stored_program_fails_the_run():
    runs = []
    wire = connected(McuConfig(duration=crash_at(2, runs)))
    program = b"".join(raw(10))
    wire.host.upload(program)
    wire.settle(limit=3, until=lambda: wire.mcu.program == program)
    request = wire.host.run(crc32(program))
    wire.settle(limit=3, until=lambda: any(isinstance(e, RunFailed) for e in wire.events))
    assert RunFailed(request, crc32(program), "crash") in wire.events
    assert Crashed("program", 2, 0, 0) in wire.events
    assert not any(isinstance(e, (RunFinished, RunLost)) for e in wire.events)
    assert len(runs) == 3 and wire.mcu.program_pc is None and wire.mcu.session == 0


# ---- 2. pose and walls in telemetry ----------------------------------------------------------

def test_telemetry_carries_pose_walls_and_flags():
    wire = connected(McuConfig(duration=crash_at(99, [])))
    wire.host.stream(commands(3))
    wire.settle(limit=2, until=lambda: len([e for e in wire.events if isinstance(e, TelemetryReceived)]) == 3)
    rows = [e.telemetry for e in wire.events if isinstance(e, TelemetryReceived)]
    assert [(t.x, t.y, t.heading, t.flags) for t in rows] == [(1, 3, 0, 0), (1, 5, 0, 0), (1, 7, 0, 0)]
    assert walls_letters(rows[0].walls) == ("EW", "NEW")


def test_a_plain_duration_reports_an_unknown_pose_and_nothing_sensed():
    wire = connected(McuConfig(duration=lambda raw: 0.01))
    wire.host.stream(commands(1))
    wire.settle(limit=2, until=lambda: any(isinstance(e, TelemetryReceived) for e in wire.events))
    t = next(e.telemetry for e in wire.events if isinstance(e, TelemetryReceived))
    assert (t.x, t.y, t.heading, t.walls, t.flags) == (POSE_UNKNOWN,) * 3 + (0, 0)


def test_walls_byte_bit_order():
    assert walls_byte("", "") == 0
    assert walls_byte("N", "N") == 0x11
    assert walls_byte("W", "NESW") == 0xF8      # everything sensed, a wall to the west only
    assert walls_letters(0xF8) == ("W", "NESW")
    assert walls_letters(0x0F) == ("", "")     # a wall bit without its sensed bit means nothing


def test_telemetry_payload_layout():
    message = M.Telemetry(7, 0x05, 0, 1000, 250, 0, 0, 9, 11, 4, 0x5A, 1)
    body = M.encode_payload(message)
    assert len(body) == 23
    assert body[18:] == bytes([9, 11, 4, 0x5A, 1])
    assert M.decode_payload(M.Telemetry.ID, body) == message


# ---- 3. a refused run is RunFailed -----------------------------------------------------------

@pytest.mark.parametrize("setup, error", [("none", "no_program"), ("busy", "busy")])
def test_a_refused_run_is_reported_as_run_failed(setup, error):
    wire = connected(McuConfig(duration=lambda raw: 0.05))
    program = b"".join(raw(4))
    if setup == "busy":
        wire.host.upload(program)
        wire.settle(limit=3, until=lambda: wire.mcu.program == program)
        wire.host.stream(commands(10))        # stream commands wait: a run is refused busy
        wire.settle(limit=1, until=lambda: wire.host.executed >= 1)
    request = wire.host.run(crc32(program))
    wire.settle(limit=2, until=lambda: any(isinstance(e, RunFailed) for e in wire.events))
    assert RunFailed(request, crc32(program), error) in wire.events
    wire.settle(limit=1)                       # its ack arrives later: it starts nothing
    assert not any(isinstance(e, (RunLost, RunFinished)) for e in wire.events)
    assert not wire.host._runs


def test_a_refused_upload_is_reported_as_upload_failed():
    wire = connected(McuConfig(program_capacity=16, duration=lambda raw: 0.0))
    program = b"".join(raw(40))
    wire.host.upload(program)
    wire.settle(limit=2, until=lambda: any(isinstance(e, UploadFailed) for e in wire.events))
    assert UploadFailed(40, crc32(program), "upload_too_large") in wire.events


# ---- 4. resume in a new host process ---------------------------------------------------------

def _kill_host_mid_stream(n, mcu):
    """Host A streams ``n`` commands and dies with frames in flight and commands buffered at
    the MCU; returns what it had saved (its resume point) and the MCU."""
    wire = Wire(HostLink(CFG, first_session=7), mcu)
    wire.host.connect()
    wire.settle(limit=2, until=lambda: wire.host.state == "connected")
    wire.host.stream(commands(n))
    wire.settle(limit=30, until=lambda: wire.host.executed >= n // 3 and len(mcu.buffer) > 2)
    saved = wire.host.resume_point
    assert saved[1] < mcu.executed + len(mcu.buffer)    # the MCU holds commands A never saw run
    return saved, wire.now


def test_a_new_host_resumes_an_old_session_exactly_once():
    n = 60
    mcu = McuLink(CFG, McuConfig(stream_capacity=12, duration=lambda raw: 0.02))
    (session, executed, sent), now = _kill_host_mid_stream(n, mcu)
    host = HostLink(CFG, first_session=session)    # a new process may well pick the same id
    host.resume(session, executed, sent=sent)
    wire = Wire(host, mcu)
    wire.now = now + 0.05
    wire.settle(limit=2, until=lambda: host.state == "connected")
    assert host.session != session
    first = host.executed
    assert executed <= first <= sent
    indices = host.stream(commands(n)[first:])
    assert indices == range(first, n)
    wire.settle(limit=30, until=lambda: host.executed == n)
    assert [r.index for r in mcu.log] == list(range(n))       # zero lost, zero duplicated
    assert [r for _, r in wire.stream_log()] == raw(n)
    assert next(e for e in wire.events if isinstance(e, Connected)).resumed


def test_resume_refuses_a_count_from_another_session():
    mcu = McuLink(CFG, McuConfig(stream_capacity=12, duration=lambda raw: 0.02))
    (session, executed, sent), now = _kill_host_mid_stream(30, mcu)
    host = HostLink(CFG, first_session=100)
    host.resume(session % 255 + 1, executed, sent=sent)
    wire = Wire(host, mcu)
    wire.now = now
    with pytest.raises(ResumeError, match="belongs to session"):
        wire.settle(limit=2, until=lambda: host.state == "connected")


def test_resume_must_come_first():
    host = HostLink(CFG)
    host.connect()
    with pytest.raises(LinkStateError):
        host.resume(3, 0)
