"""Issue 8, safety: a stop that cannot be confirmed by an older one, a stop retried on its own
short timer, a deadman for stored-program runs, and retained RAM validated across a reset.
Each test failed before its fix."""

import pytest

from protocol import messages as M
from protocol.channel import Wire
from protocol.config import LinkConfig, McuConfig, McuState
from protocol.definitions import CONSTANTS, ERROR_CODES
from protocol.errors import ResumeError
from protocol.events import McuReset, ProgramStored, Stopped
from protocol.frames import crc32, decode_frame
from protocol.host import HostLink
from protocol.mcu import McuLink, read_retained, retained_image
from protocol.opcodes import Motion, encode_motion

CFG = LinkConfig(seq_bits=3, handshake_attempts=None)


def messages_in(queue):
    return [M.from_frame(decode_frame(frame[1:-1])) for frame, _ in queue]


def connected(host, mcu):
    wire = Wire(host, mcu)
    wire.host.connect()
    wire.settle(limit=2, until=lambda: wire.host.state == "connected")
    return wire


def an_mcu_stopped_by_an_earlier_host():
    mcu = McuLink(CFG, McuConfig(stream_capacity=8, duration=lambda raw: 0.05))
    earlier = connected(HostLink(CFG), mcu)
    earlier.host.stream([Motion("F", 1)] * 3)
    earlier.settle(limit=1, until=lambda: bool(mcu.log))
    earlier.host.stop()
    earlier.settle(limit=1, until=lambda: any(isinstance(e, Stopped) for e in earlier.events))
    assert mcu.last_stop_id == 1
    return mcu, earlier.now


def _stop_and_lose_the_first_copy(wire):
    stop_request = wire.host.stop()
    wire.tick()
    stops = [i for i, m in enumerate(messages_in(wire.up)) if isinstance(m, M.Stop)]
    assert stops
    del wire.up[stops[0]]                  # the single copy of the stop is corrupted on the line
    return stop_request


def _stop_confirmation_waits_for_the_mcu(wire, stop_request):
    # the MCU keeps sending statuses; none of them may confirm a stop it never received
    for _ in range(3):
        wire.mcu.last_status = -1e18
        wire.down += [[f, False] for f in _frames(wire.mcu.poll(wire.now))]
        wire.deliver("down", len(wire.down))
        assert not any(isinstance(e, Stopped) for e in wire.events), "confirmed a stop the MCU never got"
        wire.up.clear()                    # and every repeat of the stop is lost too
    wire.settle(limit=1, until=lambda: any(isinstance(e, Stopped) for e in wire.events))
    stopped = [e for e in wire.events if isinstance(e, Stopped)]
    assert [e.stop_id for e in stopped] == [stop_request]
    assert wire.mcu.state is McuState.STOPPED and wire.mcu.last_stop_id != 1


def _frames(data):
    return [b"\x00" + p + b"\x00" for p in data.split(b"\x00") if p]


def test_a_restarted_host_in_session_is_not_confirmed_by_the_earlier_hosts_stop_id():
    # issue 8: every HostLink numbered its stops from 1; the MCU still reported last_stop_id 1
    mcu, now = an_mcu_stopped_by_an_earlier_host()
    wire = Wire(HostLink(CFG), mcu, now=now)
    wire.host.connect()
    wire.settle(limit=2, until=lambda: wire.host.state == "connected")
    wire.host.stream([Motion("F", 1)] * 5)
    wire.settle(limit=1, until=lambda: len(mcu.log) >= 4)
    stop_request = _stop_and_lose_the_first_copy(wire)
    _stop_confirmation_waits_for_the_mcu(wire, stop_request)


def test_a_stop_sent_before_the_host_heard_anything_is_asked_again_unmistakably():
    mcu, now = an_mcu_stopped_by_an_earlier_host()
    wire = Wire(HostLink(CFG), mcu, now=now)       # a fresh host: it knows no last_stop_id
    stop_request = _stop_and_lose_the_first_copy(wire)
    _stop_confirmation_waits_for_the_mcu(wire, stop_request)


def test_stop_is_retried_on_its_own_short_timer_not_the_rto():
    wire = connected(HostLink(CFG), McuLink(CFG, McuConfig(duration=lambda raw: 0.05)))
    wire.host.rtt.backoff = 2                           # a data timeout has just doubled the RTO
    assert wire.host.rto >= 2 * CFG.rto_min > CFG.stop_retry
    wire.host.stop()
    wire.tick()
    wire.up.clear()                                  # the first copy is lost
    wire.tick(CFG.stop_retry + 0.001)
    assert any(isinstance(m, M.Stop) for m in messages_in(wire.up))
    assert CFG.stop_retry == CONSTANTS["stop_retry_ms"] / 1000 <= 0.02


def _program_wire(duration=0.05, n=60):
    wire = connected(HostLink(CFG), McuLink(CFG, McuConfig(duration=lambda raw: duration)))
    program = b"".join(encode_motion(Motion("F", 1 + i % 60)) for i in range(n))
    wire.host.upload(program)
    wire.settle(limit=5, until=lambda: any(isinstance(e, ProgramStored) for e in wire.events))
    return wire, program


@pytest.mark.parametrize("unattended", [False, True])
def test_a_stored_program_stops_when_the_host_falls_silent_unless_unattended(unattended):
    wire, program = _program_wire()
    wire.host.run(crc32(program), unattended=unattended)
    wire.settle(limit=1, until=lambda: wire.mcu.state is McuState.RUNNING and len(wire.mcu.log) > 2)
    silent_from = wire.now
    while wire.now < silent_from + 1.5:              # the host is gone: only the MCU runs
        wire.now += 0.01
        wire.mcu.poll(wire.now)
    if unattended:
        assert wire.mcu.state is McuState.RUNNING
        return
    assert wire.mcu.state is McuState.STOPPED and wire.mcu.program_pc is None
    assert ERROR_CODES["host_silent"] in wire.mcu.errors
    last = [r for r in wire.mcu.log if r.source == "program"][-1]
    assert wire.mcu.busy_until - 0.05 <= silent_from + CFG.host_timeout + 0.011   # started in time
    assert last.index < len(program) - 1


def test_a_running_program_is_kept_alive_by_the_hosts_heartbeat():
    wire, program = _program_wire(duration=0.02, n=120)    # 2.4 s, longer than host_timeout
    wire.host.run(crc32(program))
    wire.settle(limit=4, until=lambda: len([r for r in wire.mcu.log if r.source == "program"]) == 120
                and wire.mcu.program_pc is None)
    assert ERROR_CODES["host_silent"] not in wire.mcu.errors


def test_retained_block_is_validated_by_magic_and_crc():
    image = retained_image(7, 1234, 3)
    assert len(image) == 17 and image[:4] == CONSTANTS["retained_magic"].to_bytes(4, "little")
    assert read_retained(image) == (7, 1234, 3)
    for bit in range(len(image) * 8):
        bad = bytearray(image)
        bad[bit // 8] ^= 1 << (bit % 8)
        assert read_retained(bytes(bad)) is None


def test_a_warm_reset_with_corrupt_retained_ram_is_a_cold_boot_and_the_host_refuses_to_guess():
    wire = connected(HostLink(CFG), McuLink(CFG, McuConfig(duration=lambda raw: 0.01)))
    wire.host.stream([Motion("F", 1)] * 6)
    wire.settle(limit=1, until=lambda: len(wire.mcu.log) >= 3)
    wire.mcu.retained[6] ^= 0x10                     # noinit RAM damaged (brown-out, stray write)
    wire.down += [[f, False] for f in _frames(wire.mcu.reset(wire.now))]
    assert wire.mcu.retained_session == 0 and wire.mcu.executed == 0
    with pytest.raises(ResumeError):
        wire.settle(limit=3, until=lambda: False)


def test_a_reset_reports_the_retained_executed_index():
    # at most once: executed counts a command before it starts; McuReset says where that stands
    wire = connected(HostLink(CFG), McuLink(CFG, McuConfig(duration=lambda raw: 0.05)))
    wire.host.stream([Motion("F", 1)] * 6)
    wire.settle(limit=1, until=lambda: len(wire.mcu.log) >= 3)
    executed = wire.mcu.executed
    assert executed == len(wire.mcu.log)             # advanced as the command started
    wire.down += [[f, False] for f in _frames(wire.mcu.reset(wire.now))]
    wire.deliver("down", len(wire.down))
    resets = [e for e in wire.events if isinstance(e, McuReset)]
    assert resets and resets[0].executed == executed
