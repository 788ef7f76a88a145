"""Issue 8, the spec must be enough to build a peer: one directed test per rule SPEC.md settles
(receiver rules, rejected batches, hello and nak timing, the byte-window floor, busy, the
bounded transmit queue). The MCU is driven frame by frame, as a C implementation would be."""

import pytest

from protocol import messages as M
from protocol.channel import Wire
from protocol.config import RESUME, LinkConfig, McuConfig, McuState
from protocol.definitions import CONSTANTS, ERROR_CODES, VERSION
from protocol.events import McuError, ProgramStored
from protocol.frames import crc32, decode_frame, encode_frame, Frame
from protocol.host import HostLink
from protocol.mcu import McuLink
from protocol.opcodes import Motion, encode_motion

CFG = LinkConfig(handshake_attempts=None)
MAJOR = CONSTANTS["protocol_major"]


def replies(data: bytes) -> list[tuple[Frame, M.Message]]:
    out = []
    for piece in data.split(b"\x00"):
        if piece:
            frame = decode_frame(piece)
            out.append((frame, M.from_frame(frame)))
    return out


def send(mcu: McuLink, message: M.Message, now: float, *, seq: int = 0, session: int = 1) -> list[M.Message]:
    return [m for _, m in replies(mcu.feed(encode_frame(M.to_frame(message, seq=seq, session=session)), now))]


def in_session(mcu_config: McuConfig = McuConfig(telemetry=False)) -> McuLink:
    mcu = McuLink(CFG, mcu_config)
    mcu.poll(0.0)
    got = send(mcu, M.Hello(VERSION, MAJOR, 1, 0), 0.0)
    for step in range(1, 50):
        got += [m for _, m in replies(mcu.poll(step * 0.001))]
    assert any(isinstance(m, M.Identify) and m.session == 1 for m in got)
    return mcu


def errors(messages):
    return [(m.code, m.ref_msg, m.detail) for m in messages if isinstance(m, M.Error)]


def acks(messages):
    return [m.ack_seq for m in messages if isinstance(m, M.Ack)]


# ---- item 2: the frame session of a hello --------------------------------------------------

def test_hello_frames_carry_session_0_and_seq_0():
    host = HostLink(CFG)
    host.connect()
    out, _ = host.poll(0.0)
    (frame, hello), = replies(out)
    assert isinstance(hello, M.Hello) and hello.session == 1
    assert (frame.session, frame.seq) == (0, 0)


# ---- item 3: a ping from a wrong session ----------------------------------------------------

def test_a_ping_from_another_session_is_answered_and_its_stamp_recorded_but_keeps_nothing_alive():
    mcu = in_session()
    send(mcu, M.Stream(0, bytes([1])), 0.0, seq=0)
    assert mcu.state is McuState.STREAMING
    status = [m for m in send(mcu, M.Ping(4242), 0.5, session=9) if isinstance(m, M.Status)]
    assert status and status[-1].stamp == 4242        # the echo proves the bytes before it
    assert mcu.last_host == 0.0                       # but it does not keep stream mode alive
    mcu.poll(1.2)
    assert mcu.state is McuState.STOPPED


# ---- item 4: receiver rules -------------------------------------------------------------------

def test_a_non_zero_seq_on_an_unsequenced_frame_is_ignored():
    mcu = in_session()
    status = [m for m in send(mcu, M.Ping(7), 0.01, seq=5) if isinstance(m, M.Status)]
    assert status and status[-1].stamp == 7 and mcu.expected == 0


def test_an_mcu_to_host_message_arriving_at_the_mcu_is_ignored():
    mcu = in_session()
    assert send(mcu, M.Ack(3, 0, 0, 0), 0.01) == []
    assert send(mcu, M.Status(1, 0, 0, 1, 0, 0, 0, 0, 0, 0), 0.02) == []
    assert mcu.errors == [] and mcu.expected == 0


def test_reserved_hello_flag_bits_are_ignored():
    mcu = in_session()
    send(mcu, M.Stream(0, bytes([1, 2])), 0.0, seq=0)
    mcu.poll(0.01)
    ident = [m for m in send(mcu, M.Hello(VERSION, MAJOR, 2, 0xFE), 0.02) if isinstance(m, M.Identify)]
    assert ident[0].session == 2 and ident[0].executed == 0          # bit 0 clear: no resume
    ident = [m for m in send(mcu, M.Hello(VERSION, MAJOR, 3, 0xFF), 0.03) if isinstance(m, M.Identify)]
    assert ident[0].session == 3 and ident[0].retained_session == 2  # bit 0 set: resume


def test_a_protocol_major_mismatch_is_refused_like_a_version_mismatch():
    mcu = McuLink(CFG)
    ident = [m for m in send(mcu, M.Hello(VERSION, MAJOR + 1, 1, 0), 0.0, session=0) if isinstance(m, M.Identify)]
    assert ident and ident[0].session == 0 and mcu.session == 0
    assert ERROR_CODES["version_mismatch"] in mcu.errors


# ---- item 5: an over-long run without a delimiter -------------------------------------------

def test_an_over_long_run_is_one_bad_frame_at_the_next_delimiter():
    mcu = in_session()
    out = mcu.feed(b"\x00" + bytes(range(1, 201)) * 2, 0.1)        # 400 bytes, no delimiter yet
    assert not [m for _, m in replies(out) if isinstance(m, M.Nak)]
    naks = [m for _, m in replies(mcu.feed(b"\x00", 0.2)) if isinstance(m, M.Nak)]
    assert [(n.expected_seq, n.code) for n in naks] == [(0, ERROR_CODES["bad_frame"])]
    assert acks(send(mcu, M.Stream(0, bytes([1])), 0.3, seq=0)) == [1]   # the next frame is fine


# ---- items 6 and 7: batch limits and rejected batches ----------------------------------------

def test_more_than_stream_batch_max_commands_is_bad_payload_consuming_the_seq():
    mcu = in_session(McuConfig(stream_capacity=64, telemetry=False))
    n = CONSTANTS["stream_batch_max"] + 1
    got = send(mcu, M.Stream(0, bytes([1]) * n), 0.01, seq=0)
    assert errors(got) == [(ERROR_CODES["bad_payload"], M.Stream.ID, n)]
    assert acks(got) == [1] and mcu.received == 0
    got = send(mcu, M.Stream(0, bytes([1]) * (n - 1)), 0.02, seq=1)
    assert acks(got) == [2] and mcu.received == n - 1


@pytest.mark.parametrize("commands, code", [(bytes([0x83]), "bad_opcode"),
                                            (bytes([0xF0, 0, 0, 0]), "bad_opcode"),   # item 11
                                            (bytes([0x05, 0xF1]), "bad_opcode")])
def test_a_rejected_batch_consumes_its_seq_and_is_acked(commands, code):
    mcu = in_session()
    got = send(mcu, M.Stream(0, commands), 0.01, seq=0)
    assert errors(got) == [(ERROR_CODES[code], M.Stream.ID, 0)] and acks(got) == [1]
    assert mcu.received == 0 and not mcu.log


def test_an_index_gap_consumes_its_seq_and_is_acked():
    mcu = in_session()
    got = send(mcu, M.Stream(5, bytes([1])), 0.01, seq=0)
    assert errors(got) == [(ERROR_CODES["index_gap"], M.Stream.ID, 5)] and acks(got) == [1]


def test_stream_overflow_sends_its_error_and_keeps_what_fits():
    mcu = in_session(McuConfig(stream_capacity=4, telemetry=False, duration=lambda raw: 1.0))
    got = send(mcu, M.Stream(0, bytes([1, 2, 3, 4, 5, 6])), 0.01, seq=0)
    assert mcu.received == 4                      # four fit; the main loop then starts one
    assert errors(got) == [(ERROR_CODES["stream_overflow"], M.Stream.ID, 2)]
    assert acks(got)[-1] == 1 and [m.received for m in got if isinstance(m, M.Ack)][-1] == 4


# ---- item 8: hello retries ------------------------------------------------------------------

def test_hello_is_repeated_every_rto_initial():
    host = HostLink(LinkConfig(handshake_attempts=None))
    host.connect()
    sent_at = []
    t = 0.0
    while t < 1.01:
        out, _ = host.poll(t)
        if any(isinstance(m, M.Hello) for _, m in replies(out)):
            sent_at.append(round(t, 3))
        t += 0.001
    assert sent_at == [0.0, 0.25, 0.5, 0.75, 1.0]


# ---- item 9: the byte-window floor ----------------------------------------------------------

@pytest.mark.parametrize("rx_capacity, limit", [(512, 512 - 60), (1024, 1024 - 60), (100, 50), (64, 32)])
def test_the_data_byte_window_is_the_ring_less_the_control_reserve_but_at_least_half(rx_capacity, limit):
    wire = Wire(HostLink(CFG), McuLink(CFG, McuConfig(rx_capacity=rx_capacity)))
    wire.host.connect()
    wire.settle(limit=2, until=lambda: wire.host.state == "connected")
    assert wire.host._data_limit() == limit


# ---- item 10: the nak rate ------------------------------------------------------------------

def test_naks_at_most_once_per_holdoff_rearmed_by_an_in_order_frame():
    mcu = in_session()
    bad = b"\x00\x05\x01\x02\x03\x04\x00"

    def naks(data, now):
        return [m for _, m in replies(mcu.feed(data, now)) if isinstance(m, M.Nak)]
    holdoff = CONSTANTS["nak_holdoff_ms"] / 1000
    assert len(naks(bad, 1.000)) == 1
    assert naks(bad, 1.0 + holdoff * 0.8) == []                    # within the holdoff: silent
    assert len(naks(bad, 1.0 + holdoff * 1.1)) == 1                # holdoff over
    send(mcu, M.Stream(0, bytes([1])), 1.0 + holdoff * 1.2, seq=0)  # in order: the burst ends
    assert len(naks(bad, 1.0 + holdoff * 1.3)) == 1


# ---- item 11: busy is a safety rule -----------------------------------------------------------

def test_an_upload_while_a_program_runs_is_refused_busy():
    config = McuConfig(duration=lambda raw: 0.05)
    wire = Wire(HostLink(CFG), McuLink(CFG, config))
    wire.host.connect()
    wire.settle(limit=2, until=lambda: wire.host.state == "connected")
    program = b"".join(encode_motion(Motion("F", 1)) for _ in range(40))
    wire.host.upload(program)
    wire.settle(limit=3, until=lambda: any(isinstance(e, ProgramStored) for e in wire.events))
    wire.host.run(crc32(program))
    wire.settle(limit=1, until=lambda: wire.mcu.state is McuState.RUNNING)
    wire.host.upload(b"\x01\x02")
    wire.settle(limit=1, until=lambda: any(isinstance(e, McuError) for e in wire.events))
    refused = [e for e in wire.events if isinstance(e, McuError)]
    assert refused[0].name == "busy" and refused[0].ref_msg == M.UploadBegin.ID
    assert wire.mcu.program == program and wire.mcu.state is McuState.RUNNING
    wire.settle(limit=0.3)
    # begin, chunk and commit were pipelined: each refused, none changed the stored program
    assert {e.name for e in wire.events if isinstance(e, McuError)} == {"busy"}
    assert wire.mcu.program == program and wire.host._uploading is None


# ---- the bounded transmit queue ----------------------------------------------------------------

def test_telemetry_is_dropped_and_counted_when_the_tx_queue_is_full_and_acks_go_first():
    config = McuConfig(stream_capacity=64, telemetry=True, tx_rate=11520.0, tx_capacity=200)
    mcu = in_session(config)
    mcu.poll(0.1)                                  # the line is free again
    out = mcu.feed(encode_frame(M.to_frame(M.Stream(0, bytes([1]) * 32), seq=0, session=1)), 0.2)
    first = replies(out)
    assert first and not isinstance(first[0][1], M.Telemetry)    # the ack overtook the telemetry
    assert mcu.telemetry_dropped > 0 and mcu.tx_queued <= 200
    dropped = mcu.telemetry_dropped
    got = send(mcu, M.Ping(99), 0.5)               # the line has drained by now
    assert [m.telemetry_dropped for m in got if isinstance(m, M.Status)] == [dropped]
    assert mcu.tx_peak <= 200


# ---- selective repeat: frames after a gap are held, reported, and not resent ---------------------

def test_frames_after_a_gap_are_held_reported_and_run_in_order_once_the_gap_is_filled():
    mcu = in_session(McuConfig(stream_capacity=64, telemetry=False, duration=lambda raw: 1.0))
    frames = [M.Stream(i, bytes([i + 1])) for i in range(4)]
    got = send(mcu, frames[1], 0.010, seq=1)                          # seq 0 was lost
    assert [(m.expected_seq, m.held) for m in got if isinstance(m, M.Nak)] == [(0, 0b01)]
    got = send(mcu, frames[2], 0.011, seq=2) + send(mcu, frames[3], 0.012, seq=3)
    assert [(m.ack_seq, m.held) for m in got if isinstance(m, M.Ack)] == [(0, 0b011), (0, 0b111)]
    assert mcu.received == 0 and not mcu.log                           # held, not run
    beyond = send(mcu, M.Stream(4, bytes([5])), 0.013, seq=1 + CONSTANTS["reorder_frames"])
    assert not any(isinstance(m, M.Ack) and m.held >> 3 for m in beyond)   # beyond reach: dropped
    got = send(mcu, frames[0], 0.05, seq=0)
    assert acks(got) == [4] and mcu.received == 4                      # 0 released 1, 2 and 3
    assert [raw for raw in mcu.buffer] == [bytes([2]), bytes([3]), bytes([4])]   # 1 is running


def test_the_host_resends_only_the_frames_the_mcu_does_not_hold():
    config = LinkConfig(seq_bits=8, stream_batch_max=1, handshake_attempts=None)
    wire = Wire(HostLink(config), McuLink(config, McuConfig(stream_capacity=16, duration=lambda raw: 0.0)))
    wire.host.connect()
    wire.settle(limit=2, until=lambda: wire.host.state == "connected")
    wire.host.stream([Motion("F", 1)] * 4)
    wire.tick()
    assert len(wire.up) == 4
    del wire.up[0]                                     # the first stream frame is lost
    wire.deliver("up", 3)                              # 1..3 arrive and are held
    assert isinstance(messages_of(wire.down)[0], M.Nak)
    wire.drop("down")                                  # the nak is lost; the acks say 1..3 are held
    wire.deliver("down", len(wire.down))
    wire.tick(wire.host.rto + 0.001)                   # the timer runs out
    resent = [m for m in messages_of(wire.up) if isinstance(m, M.Stream)]
    assert [m.first_index for m in resent] == [0]
    wire.settle(limit=1, until=lambda: wire.host.executed == 4)
    assert [(r.index, r.raw) for r in wire.mcu.log] == [(i, bytes([1])) for i in range(4)]


def messages_of(queue):
    return [M.from_frame(decode_frame(frame[1:-1])) for frame, _ in queue]


# ---- issue 13: points a C implementation found open ----------------------------------------

def test_a_commit_of_bytes_that_are_not_whole_commands_is_refused_and_keeps_the_old_program():
    mcu = in_session()
    good, bad = bytes([0x05, 0x80]), bytes([0x05, 0x83, 0x80])
    for seq, message in enumerate([M.UploadBegin(2, crc32(good)), M.UploadChunk(0, good), M.UploadCommit(crc32(good)),
                                   M.UploadBegin(3, crc32(bad)), M.UploadChunk(0, bad)]):
        send(mcu, message, 0.1, seq=seq)
    got = send(mcu, M.UploadCommit(crc32(bad)), 0.1, seq=5)
    assert errors(got) == [(ERROR_CODES["bad_opcode"], M.UploadCommit.ID, 1)]
    assert mcu.program == good and mcu.program_crc == crc32(good)

