"""Frames: round trip, the decoder's contract on arbitrary bytes, and the measured weak spots."""

import random
import zlib

import pytest
from cobs import cobs
from hypothesis import given, strategies as st

from protocol import frames
from protocol.errors import (CrcError, FrameError, LengthMismatchError, OversizeFrameError,
                             ProtocolError, TruncatedFrameError)
from protocol.frames import Frame, FrameDecoder, decode_frame, encode_frame, parse_body
from protocol_hyp import fast

frame_strategy = st.builds(Frame, st.integers(0, 255), st.integers(0, 255), st.integers(0, 255),
                           st.binary(max_size=frames.MAX_PAYLOAD))


def test_crc_is_the_standard_crc32():
    assert frames.crc32(b"123456789") == 0xCBF43926


def test_worked_example_from_the_spec():
    # SPEC.md, example 1: stream seq 3, session 1, first_index 0, commands F5 L F3.
    frame = Frame(0x14, 3, 1, bytes.fromhex("00000000 05 80 03".replace(" ", "")))
    wire = encode_frame(frame)
    assert wire.hex(" ") == "00 05 07 14 03 01 01 01 01 08 05 80 03 bc b2 9f 3d 00"
    assert FrameDecoder().feed(wire) == [frame]


@fast(300)
@given(frame_strategy)
def test_every_frame_round_trips(frame):
    wire = encode_frame(frame)
    assert 0 not in wire[1:-1]
    assert len(wire) <= frames.MAX_WIRE
    assert FrameDecoder().feed(wire) == [frame]
    assert decode_frame(wire[1:-1]) == frame


@fast(300)
@given(st.lists(frame_strategy, max_size=5), st.integers(1, 40))
def test_stream_split_anywhere(frame_list, piece):
    wire = b"".join(encode_frame(f) for f in frame_list)
    decoder, got = FrameDecoder(), []
    for i in range(0, len(wire), piece):
        got += decoder.feed(wire[i:i + piece])
    assert got == frame_list


@fast(500)
@given(st.binary(max_size=600), st.integers(1, 64))
def test_any_bytes_give_only_good_frames_or_typed_errors(data, piece):
    decoder = FrameDecoder()
    for i in range(0, len(data), piece):
        for item in decoder.feed(data[i:i + piece]):
            if isinstance(item, Frame):
                body = frames.frame_body(item)
                assert zlib.crc32(body[:-4]) == int.from_bytes(body[-4:], "little")
            else:
                assert isinstance(item, FrameError) and isinstance(item, ProtocolError)


@fast(300)
@given(st.binary(max_size=300))
def test_decode_frame_raises_only_frame_errors(data):
    try:
        decode_frame(data)
    except FrameError:
        pass


@fast(200)
@given(frame_strategy, st.binary(min_size=1, max_size=80), frame_strategy)
def test_garbage_between_frames_costs_nothing_good(a, garbage, b):
    wire = encode_frame(a) + garbage + encode_frame(b)
    got = [x for x in FrameDecoder().feed(wire) if isinstance(x, Frame)]
    assert got[0] == a and got[-1] == b


def test_garbage_longer_than_a_frame_is_reported_once_then_resyncs():
    good = Frame(0x82, 0, 1, b"\x01" * 9)
    items = FrameDecoder().feed(b"\x55" * 2000 + encode_frame(good))
    assert [type(x) for x in items] == [OversizeFrameError, Frame] and items[1] == good


def test_typed_errors():
    body = frames.frame_body(Frame(1, 2, 3, b"abc"))
    with pytest.raises(TruncatedFrameError):
        parse_body(body[:5])
    with pytest.raises(LengthMismatchError):
        parse_body(body[:-1])
    bad = bytearray(body)
    bad[5] ^= 1
    with pytest.raises(CrcError):
        parse_body(bytes(bad))
    with pytest.raises(FrameError):
        frames.frame_body(Frame(1, 0, 0, bytes(frames.MAX_PAYLOAD + 1)))


def _command_frames(rng):
    """Zero-heavy command frames like the real traffic (small indices, short batches)."""
    out = []
    for i in range(40):
        commands = bytes(rng.choice([1, 2, 3, 0x80, 0x81, 0xA0, 0xA1, 0xC0]) for _ in range(rng.randint(1, 14)))
        out.append(Frame(0x14, i % 256, 1, i.to_bytes(4, "little") + commands))
        out.append(Frame(0x82, 0, 1, bytes([i % 256]) + (i).to_bytes(4, "little") + (0).to_bytes(4, "little")))
    return out


def test_single_bit_flips_never_accepted_and_never_cost_the_next_frame():
    rng = random.Random(1)
    follower = Frame(0x84, 0, 1, bytes(range(27)))
    follower_wire = encode_frame(follower)
    for frame in _command_frames(rng)[:20]:
        wire = bytearray(encode_frame(frame))
        for bit in range(len(wire) * 8):
            wire[bit // 8] ^= 1 << (bit % 8)
            got = [x for x in FrameDecoder().feed(bytes(wire) + follower_wire) if isinstance(x, Frame)]
            wire[bit // 8] ^= 1 << (bit % 8)
            assert got == [follower], f"bit {bit} of {frame}"



def test_dropped_trailing_delimiter_is_caught_by_the_length_byte():
    frame = Frame(0x14, 1, 1, bytes(8))
    encoded = cobs.encode(frames.frame_body(frame))
    with pytest.raises(FrameError):
        decode_frame(encoded[:-1])
