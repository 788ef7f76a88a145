"""Messages as values: the typed classes of ``message_types`` (generated from ``messages.toml``)
and their codec.

``Hello``, ``Ack``, ``Stream`` ... are frozen dataclasses (``CamelCase`` of the TOML name), each
with ``ID``, ``NAME``, ``SEQUENCED``, ``DIRECTION`` and its ``DEF``. The codec is the
definitions' struct layout, little-endian, with an optional ``bytes`` tail::

    payload = encode_payload(Ack(ack_seq=3, received=10, executed=7))
    decode_payload(Ack.ID, payload) == Ack(3, 10, 7)
"""

from __future__ import annotations

import struct
from dataclasses import astuple, fields
from typing import Mapping

from protocol.definitions import DEFINITIONS
from protocol.errors import DefinitionError, MessageError, UnknownMessageError
from protocol.frames import MAX_PAYLOAD, Frame
from protocol.message_types import (ALL, Ack, Error, Hello, HostMessage, Identify, McuMessage, Message, Nak,
                                    Ping, ProgramStored, ResetNotice, Run, Status, Stop, Stream, Telemetry,
                                    UploadBegin, UploadChunk, UploadCommit)

__all__ = ["Message", "HostMessage", "McuMessage", "Hello", "Ping", "Stop", "UploadBegin", "UploadChunk",
           "UploadCommit", "Run", "Stream", "Identify", "Ack", "Nak", "Status", "Telemetry", "ResetNotice",
           "Error", "ProgramStored", "BY_ID", "BY_NAME", "max_tail", "encode_payload", "decode_payload",
           "to_frame", "from_frame"]


def _bind() -> dict[int, type[Message]]:
    """Attach each definition to its generated class; refuse a stale message_types.py."""
    by_name = {cls.NAME: cls for cls in ALL}
    out: dict[int, type[Message]] = {}
    for definition in DEFINITIONS.messages:
        cls = by_name.get(definition.name)
        names = [f.name for f in fields(cls)] if cls is not None else None  # type: ignore[arg-type]
        if (cls is None or cls.ID != definition.id or cls.SEQUENCED != definition.sequenced
                or names != [f.name for f in definition.fields]):
            raise DefinitionError(f"protocol/message_types.py is stale for {definition.name!r}: "
                                  "run python -m protocol.gen_messages")
        cls.DEF = definition
        out[definition.id] = cls
    if len(out) != len(ALL):
        raise DefinitionError("protocol/message_types.py is stale: run python -m protocol.gen_messages")
    return out


BY_ID: Mapping[int, type[Message]] = _bind()
BY_NAME: Mapping[str, type[Message]] = {cls.NAME: cls for cls in BY_ID.values()}
_STRUCTS = {msg_id: struct.Struct(cls.DEF.struct_format) for msg_id, cls in BY_ID.items()}


def max_tail(cls: type[Message]) -> int:
    """Bytes the tail field of ``cls`` may hold in one frame."""
    return MAX_PAYLOAD - cls.DEF.fixed_size


def encode_payload(message: Message) -> bytes:
    """The payload bytes of a message (raises MessageError for out-of-range fields)."""
    values = astuple(message)  # type: ignore[call-overload]
    layout = _STRUCTS[message.ID]
    try:
        if message.DEF.has_tail:
            payload = layout.pack(*values[:-1]) + bytes(values[-1])
        else:
            payload = layout.pack(*values)
    except (struct.error, TypeError) as error:
        raise MessageError(f"{message.NAME}: {error}") from None
    if len(payload) > MAX_PAYLOAD:
        raise MessageError(f"{message.NAME}: {len(payload)} bytes exceed {MAX_PAYLOAD}")
    return payload


def decode_payload(msg_id: int, payload: bytes) -> Message:
    """The message a payload encodes, or raise MessageError (UnknownMessageError for the id)."""
    cls = BY_ID.get(msg_id)
    if cls is None:
        raise UnknownMessageError(f"unknown message id 0x{msg_id:02x}")
    layout = _STRUCTS[msg_id]
    if cls.DEF.has_tail:
        if len(payload) < layout.size:
            raise MessageError(f"{cls.NAME}: {len(payload)} bytes, needs at least {layout.size}")
        return cls(*layout.unpack_from(payload), bytes(payload[layout.size:]))  # type: ignore[call-arg]
    if len(payload) != layout.size:
        raise MessageError(f"{cls.NAME}: {len(payload)} bytes, needs {layout.size}")
    return cls(*layout.unpack(payload))


def to_frame(message: Message, *, seq: int = 0, session: int = 0) -> Frame:
    """The frame carrying ``message`` (payload encoded) with the given header fields."""
    return Frame(message.ID, seq, session, encode_payload(message))


def from_frame(frame: Frame) -> Message:
    """The message a frame carries, or raise MessageError."""
    return decode_payload(frame.msg, frame.payload)
