"""Messages as values, built from ``messages.toml``: one frozen dataclass per message.

``Hello``, ``Ack``, ``Stream`` ... are generated at import (``CamelCase`` of the TOML name) and
each carries ``ID``, ``NAME``, ``SEQUENCED``, ``DIRECTION`` and its ``DEF``. The codec is the
definitions' struct layout, little-endian, with an optional ``bytes`` tail::

    payload = encode_payload(Ack(ack_seq=3, received=10, executed=7))
    decode_payload(Ack.ID, payload) == Ack(3, 10, 7)
"""

from __future__ import annotations

import struct
from dataclasses import astuple, make_dataclass
from typing import Any, Mapping

from protocol.definitions import DEFINITIONS, MessageDef
from protocol.errors import MessageError, UnknownMessageError
from protocol.frames import MAX_PAYLOAD, Frame


class Message:
    """Base of every generated message class (for isinstance checks and typing)."""

    __slots__ = ()
    ID: int
    NAME: str
    SEQUENCED: bool
    DIRECTION: str
    DEF: MessageDef


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("_"))


def _build(definition: MessageDef) -> type[Message]:
    fields = [(f.name, bytes if f.type == "bytes" else int) for f in definition.fields]
    namespace = {"ID": definition.id, "NAME": definition.name, "SEQUENCED": definition.sequenced,
                 "DIRECTION": definition.direction, "DEF": definition,
                 "__doc__": definition.doc, "__module__": __name__}
    cls = make_dataclass(_camel(definition.name), fields, bases=(Message,), namespace=namespace,
                         frozen=True, slots=True)
    return cls


BY_ID: Mapping[int, type[Message]] = {d.id: _build(d) for d in DEFINITIONS.messages}
BY_NAME: Mapping[str, type[Message]] = {cls.NAME: cls for cls in BY_ID.values()}
_STRUCTS = {msg_id: struct.Struct(cls.DEF.struct_format) for msg_id, cls in BY_ID.items()}
globals().update({cls.__name__: cls for cls in BY_ID.values()})

# Names for static readers; the classes above are the same objects.
Hello: Any = BY_NAME["hello"]
Ping: Any = BY_NAME["ping"]
Stop: Any = BY_NAME["stop"]
UploadBegin: Any = BY_NAME["upload_begin"]
UploadChunk: Any = BY_NAME["upload_chunk"]
UploadCommit: Any = BY_NAME["upload_commit"]
Run: Any = BY_NAME["run"]
Stream: Any = BY_NAME["stream"]
Identify: Any = BY_NAME["identify"]
Ack: Any = BY_NAME["ack"]
Nak: Any = BY_NAME["nak"]
Status: Any = BY_NAME["status"]
Telemetry: Any = BY_NAME["telemetry"]
ResetNotice: Any = BY_NAME["reset_notice"]
Error: Any = BY_NAME["error"]
ProgramStored: Any = BY_NAME["program_stored"]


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
    cls: Any = BY_ID.get(msg_id)
    if cls is None:
        raise UnknownMessageError(f"unknown message id 0x{msg_id:02x}")
    layout = _STRUCTS[msg_id]
    if cls.DEF.has_tail:
        if len(payload) < layout.size:
            raise MessageError(f"{cls.NAME}: {len(payload)} bytes, needs at least {layout.size}")
        return cls(*layout.unpack_from(payload), bytes(payload[layout.size:]))
    if len(payload) != layout.size:
        raise MessageError(f"{cls.NAME}: {len(payload)} bytes, needs {layout.size}")
    return cls(*layout.unpack(payload))


def to_frame(message: Message, *, seq: int = 0, session: int = 0) -> Frame:
    return Frame(message.ID, seq, session, encode_payload(message))


def from_frame(frame: Frame) -> Message:
    return decode_payload(frame.msg, frame.payload)
