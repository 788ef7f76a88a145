"""Messages and opcodes: every message and every motion round-trips through bytes."""

import pytest
from hypothesis import given, strategies as st

from protocol import definitions, messages, opcodes
from protocol.errors import MessageError, OpcodeError, ProtocolError, UnknownMessageError
from protocol.frames import FrameDecoder, encode_frame
from protocol.opcodes import Motion
from protocol_hyp import fast

_RANGES = {"u8": (0, 255), "u16": (0, 0xFFFF), "u32": (0, 0xFFFFFFFF),
           "i8": (-128, 127), "i16": (-32768, 32767), "i32": (-2**31, 2**31 - 1)}


def message_strategy(cls):
    args = []
    for f in cls.DEF.fields:
        if f.type == "bytes":
            args.append(st.binary(max_size=messages.max_tail(cls)))
        else:
            args.append(st.integers(*_RANGES[f.type]))
    return st.builds(cls, *args)


any_message = st.sampled_from(sorted(messages.BY_ID.values(), key=lambda c: c.ID)).flatmap(message_strategy)


@fast(600)
@given(any_message, st.integers(0, 255), st.integers(0, 255))
def test_every_message_round_trips_through_frames(message, seq, session):
    frame = messages.to_frame(message, seq=seq, session=session)
    (back,) = FrameDecoder().feed(encode_frame(frame))
    assert back == frame and messages.from_frame(back) == message


@fast(300)
@given(st.integers(1, 255), st.binary(max_size=60))
def test_any_payload_decodes_or_raises_message_error(msg_id, payload):
    try:
        message = messages.decode_payload(msg_id, payload)
    except MessageError as error:
        assert isinstance(error, ProtocolError)
    else:
        assert messages.encode_payload(message) == payload


def test_bad_messages_raise_typed_errors():
    with pytest.raises(UnknownMessageError):
        messages.decode_payload(0x7F, b"")
    with pytest.raises(MessageError):
        messages.encode_payload(messages.Ack(256, 0, 0, 0))
    with pytest.raises(MessageError):
        messages.decode_payload(messages.Ack.ID, b"\x00")


motion_strategy = st.one_of(
    st.builds(Motion, st.sampled_from(sorted(opcodes.RUNS)), st.integers(1, 255), st.integers(0, 0xFFFF)),
    st.builds(Motion, st.sampled_from(sorted(opcodes.FIXED))))


@fast(400)
@given(st.lists(motion_strategy, max_size=40))
def test_every_motion_round_trips(motions):
    data = opcodes.encode_motions(motions)
    assert opcodes.decode_motions(data) == tuple(motions)
    assert len(opcodes.split_commands(data)) == len(motions)


@fast(400)
@given(st.binary(max_size=40))
def test_any_opcode_bytes_decode_or_raise_opcode_error(data):
    try:
        motions = opcodes.decode_motions(data)
    except OpcodeError:
        pass
    else:
        assert all(m.mnemonic in opcodes.MNEMONICS for m in motions)


def test_compact_forms_follow_libmaze_layout():
    assert opcodes.encode_motion(Motion("F", 7)) == bytes([0b00000111])
    assert opcodes.encode_motion(Motion("D", 3)) == bytes([0b01000011])
    assert opcodes.encode_motion(Motion("L")) == bytes([0b10000000])
    assert opcodes.encode_motion(Motion("FS90R")) == bytes([0b10100001])
    assert opcodes.encode_motion(Motion("STOP")) == bytes([0b11000000])
    assert opcodes.encode_motion(Motion("F", 64)) == bytes([0xF0, 64, 0, 0])
    assert opcodes.encode_motion(Motion("F", 2, 1500)) == bytes([0xF0, 2, 0xDC, 0x05])
    for bad in (Motion("F", 0), Motion("L", 2), Motion("X")):
        with pytest.raises(OpcodeError):
            opcodes.encode_motion(bad)


def test_planner_mnemonics_all_have_opcodes():
    # The planner's Op values (kept as literals: protocol/ must not import planner/).
    planner_ops = {"F", "D", "L", "R", "U", "FS90L", "FS90R", "F90L", "F90R", "F180L", "F180R",
                   "F45L", "F45R", "F135L", "F135R", "FV90L", "FV90R", "STOP"}
    assert planner_ops <= opcodes.MNEMONICS


def test_version_ignores_docs_but_not_definitions():
    import copy
    import tomllib
    m = tomllib.loads(definitions.MESSAGES_PATH.read_text())
    o = tomllib.loads(definitions.OPCODES_PATH.read_text())
    assert definitions.definitions_hash(m, o) == definitions.VERSION
    m2 = copy.deepcopy(m)
    m2["message"][0]["doc"] = "changed words"
    assert definitions.definitions_hash(m2, o) == definitions.VERSION
    m2["message"][0]["fields"][0]["type"] = "u16"
    assert definitions.definitions_hash(m2, o) != definitions.VERSION
