"""The protocol's error tree: one base class, each error also a builtin type.

Callers (the CLI among them) catch ``ProtocolError`` to handle every protocol failure, or the
builtin (``ValueError``, ``TimeoutError``, ``ConnectionError``) when they only care about the
kind. ``str(error)`` is always one line fit to show a user.

The frame decoder *returns* :class:`FrameError` instances beside good frames instead of raising
them, so one bad frame never stops a stream; everything else raises.
"""

from __future__ import annotations


class ProtocolError(Exception):
    """Base of every error raised (or reported) by ``protocol``."""


class DefinitionError(ProtocolError, ValueError):
    """The message or opcode definitions (the TOML data files) are inconsistent."""


class FrameError(ProtocolError, ValueError):
    """Bytes between two delimiters that are not one whole frame with a good CRC."""


class CobsError(FrameError):
    """The COBS layer is malformed (a code byte points past the end of the frame)."""


class TruncatedFrameError(FrameError):
    """Fewer bytes than the smallest frame (header and CRC)."""


class LengthMismatchError(FrameError):
    """The length byte disagrees with the number of bytes received."""


class CrcError(FrameError):
    """The CRC-32 over the frame does not match."""


class OversizeFrameError(FrameError):
    """More bytes arrived without a delimiter than the largest frame can have."""


class MessageError(ProtocolError, ValueError):
    """A frame whose message id is unknown or whose payload does not fit the message."""


class UnknownMessageError(MessageError, LookupError):
    """A message id (or name) that the definitions do not list."""


class OpcodeError(ProtocolError, ValueError):
    """Motion opcode bytes that do not decode, or a motion that has no encoding."""


class VersionMismatchError(ProtocolError, ConnectionError):
    """Host and MCU were built from different message definitions."""

    def __init__(self, host_version: int, mcu_version: int) -> None:
        self.host_version = host_version
        self.mcu_version = mcu_version
        super().__init__(f"protocol version mismatch: host 0x{host_version:08x}, "
                         f"MCU 0x{mcu_version:08x}; rebuild one side from the same messages.toml")


class ProtocolTimeoutError(ProtocolError, TimeoutError):
    """The peer stopped answering (handshake or link supervision ran out of retries)."""


class ResumeError(ProtocolError, ConnectionError):
    """After an MCU reset the host cannot tell which commands ran, so it will not guess."""


class LinkStateError(ProtocolError, RuntimeError):
    """A host call that the link's current state does not allow (e.g. stream before connect)."""
