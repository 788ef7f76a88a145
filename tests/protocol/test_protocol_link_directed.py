"""Directed regression tests, one per fault case in PROTOCOL_NOTES.md: random search alone
missed a real double-execution bug, so each case is pinned down by hand here."""

import pytest

from protocol.channel import Wire, split_frames
from protocol import messages as M
from protocol.definitions import ERROR_CODES, STATES, VERSION
from protocol.errors import OpcodeError, ProtocolError, ResumeError, VersionMismatchError
from protocol.frames import crc32, encode_frame
from protocol.link import (Connected, Executed, HostLink, LinkConfig, McuConfig, McuError, McuLink,
                           LinkLost, LinkRestored, McuReset, ProgramStored, RunFinished, RunLost,
                           RunStarted, SessionLost, UploadRestarted,
                           Stopped)
from protocol.opcodes import Motion, encode_motion

CFG = LinkConfig(seq_bits=3, handshake_attempts=None)
SLOW = McuConfig(stream_capacity=6, duration=lambda raw: 0.05)


def connected(mcu_config=SLOW, config=CFG) -> Wire:
    wire = Wire(HostLink(config), McuLink(config, mcu_config))
    wire.host.connect()
    wire.settle(limit=2, until=lambda: wire.host.state == "connected")
    return wire


def commands(n):
    return [Motion("F", i % 63 + 1) for i in range(n)]


def raw(n):
    return [encode_motion(m) for m in commands(n)]


def assert_exactly_once(wire, n):
    wire.settle(limit=60, until=lambda: wire.host.executed == n)
    assert wire.stream_log() == list(enumerate(raw(n)))


def test_clean_stream_runs_everything_once():
    wire = connected()
    wire.host.stream(commands(40))
    assert_exactly_once(wire, 40)
    assert any(isinstance(e, Connected) for e in wire.events)
    assert sum(e.end - e.first for e in wire.events if isinstance(e, Executed)) == 40


def test_reset_after_ack_before_run_with_idle_host():
    # notes bug 1: acked is not done; the host must notice the reset and resend.
    wire = connected()
    wire.host.stream(commands(5))
    wire.tick()
    wire.deliver("up", 10)                 # MCU buffers and acks all 5, runs none yet
    wire.deliver("down", 10)
    assert not wire.host._inflight and len(wire.mcu.buffer) == 4   # acked; one started, four wait
    wire.down.clear()
    wire.mcu.reset(wire.now)               # the reset notice is lost too
    assert_exactly_once(wire, 5)
    assert any(isinstance(e, McuReset) for e in wire.events)


def test_lost_last_credit_ack_does_not_stall():
    # notes bug 2: the ack carrying free space is lost; the periodic status repeats it.
    wire = connected(McuConfig(stream_capacity=3, duration=lambda raw: 0.0))
    wire.host.stream(commands(9))
    for _ in range(40):
        wire.tick(0.001)
        wire.deliver("up", 10)
        wire.down = [f for f in wire.down if M.from_frame(_decode(f[0])).__class__ not in (M.Ack,)]
        wire.deliver("down", 10)
    assert_exactly_once(wire, 9)


def _decode(frame_bytes):
    from protocol.frames import decode_frame
    return decode_frame(frame_bytes[1:-1])


def test_rebooted_mcu_does_not_rerun_a_command_whose_ack_was_lost():
    # the seeded bug: the executed index is retained, so nothing runs twice.
    wire = connected(McuConfig(stream_capacity=6, duration=lambda raw: 0.0))
    wire.host.stream(commands(3))
    wire.tick()
    wire.deliver("up", 10)
    wire.tick()                            # MCU runs all three
    assert len(wire.stream_log()) == 3
    wire.down.clear()                      # every ack, status and telemetry lost
    wire.mcu.reset(wire.now)
    wire.host.stream(commands(6)[3:])
    assert_exactly_once(wire, 6)
    assert wire.mcu.session != 1           # the rebooted MCU demanded (and got) a new session


def test_repeated_resets_and_reset_during_handshake():
    wire = connected()
    wire.host.stream(commands(12))
    for _ in range(4):
        wire.tick(0.06)
        wire.deliver("up", 3)
        wire.deliver("down", 2)
        wire.mcu.reset(wire.now)
        wire.tick(0.3)
        wire.deliver("up", 1)              # a hello gets in ... and the MCU resets again
        wire.mcu.reset(wire.now)
    assert_exactly_once(wire, 12)


def test_cold_boot_refuses_to_guess():
    wire = connected()
    wire.host.stream(commands(4))
    wire.tick()
    wire.deliver("up", 10)
    wire.mcu.reset(wire.now, cold=True)
    with pytest.raises(ResumeError) as caught:
        wire.settle(limit=5, until=lambda: False)
    assert isinstance(caught.value, ProtocolError)


def test_version_mismatch_names_both_versions():
    config = CFG
    wire = Wire(HostLink(config), McuLink(config, SLOW, version=0x12345678))
    wire.host.connect()
    with pytest.raises(VersionMismatchError) as caught:
        wire.settle(limit=2, until=lambda: False)
    assert f"{VERSION:08x}" in str(caught.value) and "12345678" in str(caught.value)
    assert isinstance(caught.value, ConnectionError)


def test_duplicates_and_reorder_across_sequence_wrap():
    wire = connected(McuConfig(stream_capacity=40, duration=lambda raw: 0.0), LinkConfig(
        seq_bits=3, stream_batch_max=1, handshake_attempts=None))
    wire.host.stream(commands(30))
    for step in range(60):
        wire.tick(0.001)
        if len(wire.up) >= 2:
            wire.up[0], wire.up[1] = wire.up[1], wire.up[0]
        if wire.up:
            wire.up.insert(1, list(wire.up[0]))
        wire.deliver("up", 3)
        wire.deliver("down", 5)
    assert_exactly_once(wire, 30)
    assert wire.host._next_seq != 0 or wire.host.stats["sent_frames"] > 8  # wrapped at least once


def test_bit_flips_truncation_and_garbage_between_frames():
    wire = connected()
    wire.host.stream(commands(20))
    for step in range(80):
        wire.tick(0.01)
        if wire.up and step % 3 == 0:
            data = bytearray(wire.up[0][0])
            data[len(data) // 2] ^= 0x10
            wire.up[0][0] = bytes(data)
        if wire.up and step % 5 == 1:
            wire.up[0][0] = wire.up[0][0][:5]
        if step % 7 == 2:
            wire.up.insert(0, [bytes([0x55]) * 600 + b"\x05\x14\x03", True])   # longer than a frame
        wire.deliver("up", 2)
        wire.deliver("down", 5)
    assert_exactly_once(wire, 20)


def test_dropped_delimiter_and_delimiter_inside_frame():
    wire = connected()
    wire.host.stream(commands(8))
    wire.tick()
    frame = wire.up[0][0]
    wire.up[0][0] = frame[:-1]               # trailing delimiter lost: the next frame survives
    wire.up.insert(1, [frame[:4] + b"\x00" + frame[5:], True])   # a byte turned into the delimiter
    assert_exactly_once(wire, 8)


def test_zero_credit_never_overflows_the_stream_buffer():
    wire = connected(McuConfig(stream_capacity=2, duration=lambda raw: 0.2))
    wire.host.stream(commands(10))
    for _ in range(200):
        wire.tick(0.01)
        wire.deliver("up", 5)
        wire.deliver("down", 5)
        assert len(wire.mcu.buffer) <= 2
    assert_exactly_once(wire, 10)
    assert ERROR_CODES["stream_overflow"] not in wire.mcu.errors


def test_stop_overtakes_a_full_window_and_discards_the_rest():
    wire = connected(McuConfig(stream_capacity=6, duration=lambda raw: 0.1))
    wire.host.stream(commands(30))
    wire.settle(limit=0.15, until=lambda: len(wire.stream_log()) >= 1)
    wire.host.stop()
    wire.tick()
    wire.drop("up")                          # the first stop is lost: it is repeated
    wire.settle(limit=3, until=lambda: any(isinstance(e, Stopped) for e in wire.events))
    ran = len(wire.stream_log())
    stopped = next(e for e in wire.events if isinstance(e, Stopped))
    assert stopped.executed == ran and stopped.discarded == 30 - ran and ran < 30
    wire.settle(limit=2)
    assert len(wire.stream_log()) == ran and wire.mcu.state == STATES["stopped"]
    wire.host.stream(commands(3))            # streaming again reopens a session
    wire.settle(limit=5, until=lambda: wire.host.executed == ran + 3)
    assert [i for i, _ in wire.stream_log()] == list(range(ran + 3))


def test_silent_host_in_stream_mode_stops_the_mcu_then_resumes():
    wire = connected(McuConfig(stream_capacity=6, duration=lambda raw: 0.1))
    wire.host.stream(commands(12))
    wire.settle(limit=0.25, until=lambda: len(wire.stream_log()) >= 2)
    ran_before = len(wire.stream_log())
    for _ in range(30):                      # 1.5 s: nothing from the host arrives
        wire.tick(0.05)
        wire.up.clear()
    assert wire.mcu.state == STATES["stopped"] and not wire.mcu.buffer
    assert ERROR_CODES["host_silent"] in wire.mcu.errors
    assert len(wire.stream_log()) <= ran_before + 6
    assert_exactly_once(wire, 12)
    assert any(isinstance(e, SessionLost) for e in wire.events)


def _upload(wire, program):
    wire.host.upload(program)
    wire.settle(limit=5, until=lambda: any(isinstance(e, (ProgramStored, McuError)) for e in wire.events))


def test_upload_and_run_program():
    wire = connected(McuConfig(duration=lambda raw: 0.0))
    program = b"".join(raw(300))
    _upload(wire, program)
    assert wire.mcu.program == program
    request = wire.host.run(crc32(program))
    wire.settle(limit=2, until=lambda: len([e for e in wire.mcu.log if e.source == "program"]) == 300)
    wire.settle(limit=1, until=lambda: any(isinstance(e, RunFinished) for e in wire.events))
    assert RunStarted(request, crc32(program)) in wire.events
    assert RunFinished(request, crc32(program)) in wire.events


def test_reset_during_upload_keeps_old_program_and_restarts():
    wire = connected(McuConfig(duration=lambda raw: 0.0))
    old, new = b"\x01\x02\x03", b"".join(raw(400))
    _upload(wire, old)
    wire.events.clear()
    wire.host.upload(new)
    wire.tick()
    wire.deliver("up", 2)                    # begin and one chunk
    wire.mcu.reset(wire.now)
    assert wire.mcu.program == old           # still valid: no verified commit yet
    for _ in range(2000):                    # step by step: the old program holds until the commit
        wire.tick(0.005)
        wire.deliver("up", 1)
        wire.deliver("down", len(wire.down))
        if any(isinstance(e, ProgramStored) for e in wire.events):
            break
        assert wire.mcu.program == old and wire.mcu.program_crc == crc32(old)
    restarted = [e for e in wire.events if isinstance(e, UploadRestarted)]
    assert restarted == [UploadRestarted(len(new), crc32(new), "MCU reset")]   # said so, once
    kinds = [type(e) for e in wire.events]
    assert kinds.index(McuReset) < kinds.index(UploadRestarted) < kinds.index(Connected)
    wire.settle(limit=10, until=lambda: any(isinstance(e, ProgramStored) for e in wire.events))
    assert wire.mcu.program == new
    assert [e for e in wire.events if isinstance(e, ProgramStored)] == [ProgramStored(len(new), crc32(new))]


def test_session_lost_mid_upload_restarts_it_and_says_so():
    wire = connected(McuConfig(duration=lambda raw: 0.0))
    old, new = b"\x01\x02\x03", b"".join(raw(400))
    _upload(wire, old)
    wire.events.clear()
    wire.host.upload(new)
    wire.tick()
    wire.deliver("up", 2)
    wire.mcu.feed(encode_frame(M.to_frame(M.Stop(99), session=wire.mcu.session)), wire.now)  # session ends
    wire.up.clear()
    wire.down.clear()
    wire.settle(limit=10, until=lambda: any(isinstance(e, ProgramStored) for e in wire.events))
    assert [e for e in wire.events if isinstance(e, UploadRestarted)] == [
        UploadRestarted(len(new), crc32(new), "session changed")]
    assert wire.mcu.program == new


def test_power_loss_during_commit_is_atomic():
    wire = connected(McuConfig(duration=lambda raw: 0.0))
    old, new = b"\x01\x02\x03", b"\x05\x06"
    _upload(wire, old)
    wire.host.upload(new)
    wire.tick()
    wire.deliver("up", 2)                    # begin + chunk; the commit is in flight
    wire.mcu.reset(wire.now)                 # power lost before commit is processed
    wire.up.clear()
    assert wire.mcu.program == old and wire.mcu.staging is None


def _raw_upload(mcu, now, *messages):
    seq = mcu.expected
    out = b""
    for m in messages:
        out += mcu.feed(encode_frame(M.to_frame(m, seq=seq, session=mcu.session)), now)
        seq = (seq + 1) % mcu.link.seq_mod
    return [M.from_frame(_decode(f)) for f in split_frames(out)]


@pytest.mark.parametrize("steps, code", [
    ([M.UploadBegin(4, 0xDEAD), M.UploadChunk(0, b"abcd"), M.UploadCommit(0xDEAD)], "upload_crc_mismatch"),
    ([M.UploadBegin(8, crc32(b"abcdefgh")), M.UploadChunk(4, b"efgh")], "upload_bad_offset"),
    ([M.UploadBegin(8, crc32(b"abcdefgh")), M.UploadChunk(0, b"abcd"), M.UploadChunk(0, b"abcd")], "upload_bad_offset"),
    ([M.UploadBegin(8, crc32(b"abcdefgh")), M.UploadChunk(0, b"abcd"), M.UploadCommit(crc32(b"abcdefgh"))], "upload_incomplete"),
    ([M.UploadBegin(10**6, 0)], "upload_too_large"),
    ([M.UploadCommit(0x1234)], "upload_not_begun"),
    ([M.UploadChunk(0, b"x")], "upload_not_begun"),
    ([M.Run(0x1234, 0)], "no_program"),
])
def test_upload_faults_are_typed_errors_and_keep_the_old_program(steps, code):
    wire = connected(McuConfig(duration=lambda raw: 0.0, program_capacity=1024))
    _upload(wire, b"\x01\x02")
    replies = _raw_upload(wire.mcu, wire.now, *steps)
    errors = [r.code for r in replies if isinstance(r, M.Error)]
    assert ERROR_CODES[code] in errors
    assert wire.mcu.program == b"\x01\x02"


def test_host_reconnect_while_program_runs():
    wire = connected(McuConfig(duration=lambda raw: 0.01))
    program = b"".join(raw(50))
    _upload(wire, program)
    wire.host.run(crc32(program))
    wire.settle(limit=0.1, until=lambda: wire.mcu.program_pc is not None)
    host2 = HostLink(CFG, first_session=100)   # a new host process connects mid-run
    wire.host = host2
    host2.connect()
    wire.settle(limit=2, until=lambda: host2.state == "connected")
    assert host2.identify.program_capacity > 0
    wire.settle(limit=2, until=lambda: wire.mcu.program_pc is None)
    assert [e.index for e in wire.mcu.log if e.source == "program"] == list(range(50))


# ---- the MCU's RX ring (a finite byte buffer the main loop drains at rx_rate) ----------------

RING = McuConfig(stream_capacity=250, rx_capacity=256, rx_rate=3000.0, duration=lambda raw: 0.0)
WIDE = LinkConfig(handshake_attempts=None)     # 12 frames in flight: the byte window binds


def test_slow_mcu_ring_never_overflows_under_a_well_behaved_host():
    wire = connected(RING, WIDE)
    wire.host.stream(commands(120))
    peak = 0
    for _ in range(4000):
        wire.tick(0.002)
        wire.deliver("up", len(wire.up))     # the line hands over everything at once
        wire.deliver("down", len(wire.down))
        peak = max(peak, len(wire.mcu.rx))
        assert wire.mcu.rx_overflows == 0
        if wire.host.executed == 120:
            break
    assert_exactly_once(wire, 120)
    assert wire.mcu.rx_peak <= RING.rx_capacity and peak > RING.rx_capacity // 2   # it was used


def test_garbage_flood_overflows_the_ring_and_the_link_recovers():
    wire = connected(RING, WIDE)
    wire.host.stream(commands(40))
    wire.settle(limit=1, until=lambda: len(wire.stream_log()) >= 5)
    wire.tick()
    wire.up.insert(0, [bytes(range(1, 256)) * 8, True])   # 2 KiB of noise, no delimiter
    wire.deliver("up", len(wire.up))
    assert wire.mcu.rx_overflows >= 1 and wire.mcu.rx_dropped > 0
    assert ERROR_CODES["rx_overflow"] in wire.mcu.errors
    errors = []
    wire.settle(limit=1, until=lambda: errors.extend(
        e for e in wire.events if isinstance(e, McuError) and e.name == "rx_overflow") or bool(errors))
    assert_exactly_once(wire, 40)            # nothing lost, nothing run twice


def test_host_with_a_bigger_window_than_the_ring_overflows_it_and_still_delivers_exactly_once():
    import dataclasses
    wire = connected(RING, WIDE)
    wire.host.identify = dataclasses.replace(wire.host.identify, rx_capacity=4096)   # misconfigured
    wire.host.stream(commands(600))
    assert_exactly_once(wire, 600)
    assert wire.mcu.rx_overflows > 0         # the ring really did overflow


# ---- a run in flight when the MCU resets: reported, never restarted by the link -------------


def _program_runs(wire):
    return [e.index for e in wire.mcu.log if e.source == "program"]


def _staged_run(duration=0.02, n=40):
    wire = connected(McuConfig(duration=lambda raw: duration))
    program = b"".join(raw(n))
    _upload(wire, program)
    wire.events.clear()
    return wire, program, wire.host.run(crc32(program))


def _after_reset_nothing_restarts(wire, request, program, stage):
    wire.settle(limit=3, until=lambda: any(isinstance(e, RunLost) for e in wire.events))
    lost = [e for e in wire.events if isinstance(e, RunLost)]
    assert lost == [RunLost(request, crc32(program), stage, lost[0].reason)]
    before = _program_runs(wire)
    wire.settle(limit=3)                     # the rebooted mouse stays put
    assert _program_runs(wire) == before and wire.mcu.program_pc is None
    assert wire.host.state == "connected"
    assert before == list(range(len(before)))   # no command ran twice


def test_reset_after_the_runs_ack_before_it_starts_is_reported():
    wire, program, request = _staged_run()
    wire.tick()
    run_frame = wire.up.pop(0)[0]
    wire.mcu._parse(run_frame, wire.now)     # parsed (not yet run: that is poll's job),
    wire.down += [[f, False] for f in split_frames(wire.mcu._flush(wire.now))]
    wire.deliver("down", len(wire.down))     # acked, and the reset comes before the main loop runs it
    assert not wire.host._inflight and not _program_runs(wire)
    wire.mcu.reset(wire.now)
    _after_reset_nothing_restarts(wire, request, program, "acked")
    assert not _program_runs(wire)


def test_reset_while_running_is_reported_and_not_restarted():
    wire, program, request = _staged_run()
    wire.settle(limit=2, until=lambda: len(_program_runs(wire)) >= 5 and
                any(isinstance(e, RunStarted) for e in wire.events))
    wire.mcu.reset(wire.now)
    _after_reset_nothing_restarts(wire, request, program, "running")
    assert 5 <= len(_program_runs(wire)) < 40


def test_runs_ack_lost_then_reset_is_reported_not_resent():
    wire, program, request = _staged_run()
    wire.tick()
    wire.deliver("up", 1)                    # the MCU starts the program ...
    wire.down.clear()                        # ... and its ack (and telemetry) are lost
    assert _program_runs(wire) == [0]
    wire.mcu.reset(wire.now)
    _after_reset_nothing_restarts(wire, request, program, "unacked")
    assert _program_runs(wire) == [0]


# ---- link lost: nothing valid from the MCU for link_lost_misses heartbeat intervals -----------


def _silence(wire, seconds, *, up_too=False, dt=0.01):
    for _ in range(round(seconds / dt)):
        wire.tick(dt)
        wire.down.clear()                    # every frame from the MCU is lost
        if up_too:
            wire.up.clear()
        wire.deliver("up", len(wire.up))
        wire.down.clear()


def test_link_lost_after_four_missed_heartbeats_then_restored():
    wire = connected(McuConfig(stream_capacity=6, duration=lambda raw: 0.02))
    wire.host.stream(commands(30))
    wire.settle(limit=0.1, until=lambda: wire.host.executed >= 3)
    last_heard = wire.now
    limit = CFG.link_lost_misses * CFG.heartbeat_interval
    _silence(wire, limit - 0.02)
    assert wire.host.link_up and not any(isinstance(e, LinkLost) for e in wire.events)
    _silence(wire, 0.05)
    lost = [e for e in wire.events if isinstance(e, LinkLost)]
    assert len(lost) == 1 and not wire.host.link_up
    assert limit <= lost[0].silent_for <= limit + 0.02 and wire.now - last_heard >= limit
    _silence(wire, 0.5)                      # still lost: reported once
    assert len([e for e in wire.events if isinstance(e, LinkLost)]) == 1
    assert_exactly_once(wire, 30)            # frames come back: the stream carries on
    assert wire.host.link_up and any(isinstance(e, LinkRestored) for e in wire.events)


def test_link_lost_while_the_mcu_resets_resumes_when_it_comes_back():
    wire = connected(McuConfig(stream_capacity=6, duration=lambda raw: 0.02))
    wire.host.stream(commands(20))
    wire.settle(limit=0.1, until=lambda: wire.host.executed >= 3)
    _silence(wire, 0.6, up_too=True)         # cable out
    wire.mcu.reset(wire.now)
    _silence(wire, 0.8, up_too=True)
    assert any(isinstance(e, LinkLost) for e in wire.events)
    assert_exactly_once(wire, 20)            # cable in: reset detected, resumed from executed
    kinds = [type(e) for e in wire.events]
    assert kinds.index(LinkLost) < kinds.index(LinkRestored) < kinds.index(McuReset)


def test_mcu_left_in_an_older_session_by_a_stale_hello_is_noticed():
    # Found by the long stateful run: after several resets the MCU adopted an older hello
    # that arrived last, while the host, connected in the newer session, ignored every frame
    # of the other session and waited forever. Any other session from a connected MCU now
    # starts a new (resuming) handshake.
    wire = connected()
    wire.host.stream(commands(3))
    assert_exactly_once(wire, 3)
    older = wire.host.session
    wire.mcu.reset(wire.now)
    wire.down.clear()
    wire.settle(limit=2, until=lambda: wire.host.state == "connected" and wire.host.session != older)
    # A stale hello of the old session reaches the MCU after the new handshake.
    stale = encode_frame(M.to_frame(M.Hello(VERSION, 1, older, 1), session=older))
    wire._push("down", wire.mcu.feed(stale, wire.now))
    assert wire.mcu.session == older != wire.host.session
    wire.host.stream(commands(5)[3:])
    assert_exactly_once(wire, 5)
    assert any(isinstance(e, SessionLost) and "another session" in e.reason for e in wire.events)


def test_stream_refuses_an_item_holding_two_commands():
    # issue 8: stream([b"\x05\x80"]) took F5 and L as one index; the host then counted 5
    # commands executed when the MCU had 6 to run, and the last one was never executed.
    host = HostLink(CFG)
    for bad in (b"\x05\x80", b"", b"\x00", b"\xf0\x03", bytes([0xF0, 0, 0, 0]), "F5"):
        with pytest.raises(OpcodeError):
            host.stream([Motion("F", 1), bad])
    assert host.queued_index == 0 and host.pending == 0          # nothing half-queued
    assert host.stream([b"\x05", Motion("L"), bytes([0xF0, 70, 0, 0])]) == range(0, 3)


@pytest.mark.parametrize("request_kind", ["stream", "run", "upload"])
def test_work_queued_after_a_stop_that_ended_an_unfinished_handshake_still_connects(request_kind):
    # Found by the stateful test: the host connects, its hellos are lost, a stop is confirmed
    # by the MCU's status (stops need no session), and the stop's end left the host idle. New
    # work then waited forever: the host only re-handshook if it had been connected once.
    wire = Wire(HostLink(CFG), McuLink(CFG, SLOW))
    wire.host.connect()
    wire.tick()
    wire.up.clear()                        # the first hello is lost
    wire.host.stop()
    wire.settle(limit=2, until=lambda: not wire.host.stop_pending)
    assert any(isinstance(e, Stopped) for e in wire.events)
    assert wire.host.identify is None      # never connected
    if request_kind == "stream":
        wire.host.stream(commands(3))
        assert_exactly_once(wire, 3)
    elif request_kind == "run":
        wire.host.run(0)
        wire.settle(limit=5, until=lambda: wire.host.state == "connected")
    else:
        wire.host.upload(bytes(raw(3)[0]))
        wire.settle(limit=5, until=lambda: any(isinstance(e, ProgramStored) for e in wire.events))
