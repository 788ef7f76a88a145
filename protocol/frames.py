"""Frames: the bytes between two 0x00 delimiters, and the decoder that finds them in a stream.

Layout before COBS (all multi-byte numbers little-endian)::

    LEN  MSG  SEQ  SES  PAYLOAD[LEN]  CRC32[4]

CRC-32 is the standard ISO-HDLC CRC (``zlib.crc32``, check value 0xCBF43926) over LEN..PAYLOAD.
The body is COBS-encoded (no 0x00 inside) and sent as ``00 <cobs> 00``: the leading delimiter
means a frame whose trailing delimiter is destroyed cannot take the next good frame with it,
and the explicit LEN catches the dropped-delimiter case that lets a shortened CRC match.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

from cobs import cobs

from protocol.definitions import CONSTANTS
from protocol.errors import (CobsError, CrcError, FrameError, LengthMismatchError,
                             OversizeFrameError, TruncatedFrameError)

DELIMITER = 0x00
HEADER = struct.Struct("<BBBB")
CRC = struct.Struct("<I")
MAX_PAYLOAD = CONSTANTS["max_payload"]
OVERHEAD = HEADER.size + CRC.size
MAX_BODY = OVERHEAD + MAX_PAYLOAD
#: COBS adds one code byte per 254 bytes (one, for every frame this protocol allows).
MAX_ENCODED = MAX_BODY + MAX_BODY // 254 + 1
#: The most bytes one frame takes on the wire, both delimiters included.
MAX_WIRE = MAX_ENCODED + 2

assert HEADER.size == CONSTANTS["header_size"] and CRC.size == CONSTANTS["crc_size"]


def crc32(data: bytes, value: int = 0) -> int:
    """CRC-32/ISO-HDLC (poly 0x04C11DB7 reflected, init and xorout 0xFFFFFFFF)."""
    return zlib.crc32(data, value)


@dataclass(frozen=True, slots=True)
class Frame:
    """One checked frame: message id, sequence number, session and raw payload."""

    msg: int
    seq: int
    session: int
    payload: bytes = b""


def frame_body(frame: Frame) -> bytes:
    """The frame before COBS: header, payload and CRC."""
    if len(frame.payload) > MAX_PAYLOAD:
        raise FrameError(f"payload of {len(frame.payload)} bytes exceeds {MAX_PAYLOAD}")
    head = HEADER.pack(len(frame.payload), frame.msg, frame.seq, frame.session) + frame.payload
    return head + CRC.pack(zlib.crc32(head))


def encode_frame(frame: Frame, *, leading_delimiter: bool = True) -> bytes:
    """The frame as it goes on the wire: ``00 COBS(body) 00`` (or without the leading 00)."""
    encoded = cobs.encode(frame_body(frame))
    return (b"\x00" + encoded + b"\x00") if leading_delimiter else (encoded + b"\x00")


def parse_body(body: bytes) -> Frame:
    """Check a decoded body (header, payload, CRC) and return its frame, or raise FrameError."""
    if len(body) < OVERHEAD:
        raise TruncatedFrameError(f"{len(body)} bytes is shorter than a frame ({OVERHEAD})")
    length, msg, seq, session = HEADER.unpack_from(body)
    if length != len(body) - OVERHEAD:
        raise LengthMismatchError(f"length byte says {length}, frame holds {len(body) - OVERHEAD}")
    if zlib.crc32(body[:-4]) != CRC.unpack_from(body, len(body) - 4)[0]:
        raise CrcError("CRC-32 mismatch")
    return Frame(msg, seq, session, bytes(body[HEADER.size:-4]))


def decode_frame(encoded: bytes) -> Frame:
    """Decode the bytes between two delimiters (COBS, without the 00s), or raise FrameError."""
    if len(encoded) > MAX_ENCODED:
        raise OversizeFrameError(f"{len(encoded)} bytes between delimiters exceed {MAX_ENCODED}")
    try:
        body = cobs.decode(encoded)
    except cobs.DecodeError as error:
        raise CobsError(f"COBS: {error}") from None
    return parse_body(body)


class FrameDecoder:
    """Split a byte stream at 0x00 and decode each piece.

    ``feed`` returns, in order, a :class:`Frame` for every good frame and a :class:`FrameError`
    instance (returned, not raised) for every non-empty piece that is not one. It never raises
    on input bytes and holds at most ``MAX_ENCODED`` bytes: longer runs without a delimiter
    are dropped and reported once, when the next delimiter arrives.
    """

    __slots__ = ("_buffer", "_overflow", "frames", "errors")

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._overflow = 0
        self.frames = 0
        self.errors = 0

    def reset(self) -> None:
        """Forget a partial frame (the MCU does this at boot)."""
        self._buffer.clear()
        self._overflow = 0

    def feed(self, data: bytes) -> list[Frame | FrameError]:
        out: list[Frame | FrameError] = []
        start, end = 0, len(data)
        while start < end:
            stop = data.find(b"\x00", start)
            if stop < 0:
                self._append(data[start:])
                break
            self._append(data[start:stop])
            start = stop + 1
            if self._overflow:
                out.append(OversizeFrameError(f"{self._overflow} bytes without a delimiter"))
                self._overflow = 0
                self.errors += 1
            elif self._buffer:
                try:
                    out.append(decode_frame(bytes(self._buffer)))
                    self.frames += 1
                except FrameError as error:
                    out.append(error)
                    self.errors += 1
            self._buffer.clear()
        return out

    def _append(self, piece: bytes) -> None:
        if self._overflow:
            self._overflow += len(piece)
        elif len(self._buffer) + len(piece) > MAX_ENCODED:
            self._overflow = len(self._buffer) + len(piece)
            self._buffer.clear()
        else:
            self._buffer += piece
