"""Motion commands as opcode bytes, driven by ``opcodes.toml``.

A :class:`Motion` names its primitive by mnemonic (``"F"``, ``"FS90L"``, ``"STOP"`` ...), the
same names as the planner's program text, so a layer above maps its commands here by name
without this layer knowing them. Straights of 1..63 with the default speed take one byte;
longer ones or an explicit speed take the 4-byte extended form.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Iterable, Mapping

from protocol.definitions import DEFINITIONS, OpcodeDef
from protocol.errors import OpcodeError

RUN_MAX = 63
EXTENDED_MAX = 255
SPEED_MAX = 0xFFFF
_EXTENDED = struct.Struct("<BBH")


@dataclass(frozen=True, slots=True)
class Motion:
    """One motion command on the wire: mnemonic, count (straights), speed in mm/s (0 = default)."""

    mnemonic: str
    count: int = 1
    speed_mm_s: int = 0

    @property
    def text(self) -> str:
        body = f"{self.mnemonic}{self.count}" if self.mnemonic in RUNS else self.mnemonic
        return body if not self.speed_mm_s else f"{body}@{self.speed_mm_s}mm/s"


def _index(ops: Iterable[OpcodeDef]) -> tuple[dict[str, int], dict[str, int], dict[str, int], dict[int, OpcodeDef]]:
    runs, fixed, extended, by_code = {}, {}, {}, {}
    for op in ops:
        if op.form == "run":
            runs[op.mnemonic] = op.code
            by_code.update({op.code | n: op for n in range(1, RUN_MAX + 1)})
        elif op.form == "fixed":
            fixed[op.mnemonic] = op.code
            by_code[op.code] = op
        else:
            extended[op.mnemonic] = op.code
            by_code[op.code] = op
    return runs, fixed, extended, by_code


RUNS, FIXED, EXTENDED, BY_CODE = _index(DEFINITIONS.opcodes)
MNEMONICS: frozenset[str] = frozenset(RUNS) | frozenset(FIXED)
#: Bytes of the command that starts with each valid code (absent: invalid code).
LENGTH: Mapping[int, int] = {code: op.size for code, op in BY_CODE.items()}


def encode_motion(motion: Motion) -> bytes:
    """The shortest opcode bytes for one motion (raises OpcodeError if it has none)."""
    m = motion.mnemonic
    if m in RUNS:
        if not 1 <= motion.count <= EXTENDED_MAX or not 0 <= motion.speed_mm_s <= SPEED_MAX:
            raise OpcodeError(f"{motion.text}: count must be 1..{EXTENDED_MAX}, speed 0..{SPEED_MAX} mm/s")
        if motion.count <= RUN_MAX and not motion.speed_mm_s:
            return bytes((RUNS[m] | motion.count,))
        return _EXTENDED.pack(EXTENDED[m], motion.count, motion.speed_mm_s)
    if m in FIXED:
        if motion.count != 1 or motion.speed_mm_s:
            raise OpcodeError(f"{m} takes no count and no speed")
        return bytes((FIXED[m],))
    raise OpcodeError(f"no opcode for motion {m!r}")


def encode_motions(motions: Iterable[Motion]) -> bytes:
    return b"".join(encode_motion(m) for m in motions)


def split_commands(data: bytes) -> list[bytes]:
    """Cut opcode bytes into one ``bytes`` per command (raises OpcodeError on a bad code,
    a truncated command, or an extended F/D whose count is 0)."""
    out, i = [], 0
    while i < len(data):
        size = LENGTH.get(data[i])
        if size is None:
            raise OpcodeError(f"byte {i}: invalid opcode 0x{data[i]:02x}")
        if i + size > len(data):
            raise OpcodeError(f"byte {i}: opcode 0x{data[i]:02x} needs {size} bytes")
        if size == _EXTENDED.size and data[i + 1] == 0:
            raise OpcodeError(f"byte {i}: extended opcode 0x{data[i]:02x} with count 0")
        out.append(bytes(data[i:i + size]))
        i += size
    return out


def first_invalid_command(data: bytes) -> int | None:
    """Byte offset of the first command :func:`split_commands` refuses, or None when all are valid."""
    i = 0
    while i < len(data):
        size = LENGTH.get(data[i])
        if size is None or i + size > len(data) or (size == _EXTENDED.size and data[i + 1] == 0):
            return i
        i += size
    return None


def decode_command(raw: bytes) -> Motion:
    """The motion of one command's bytes (as cut by split_commands)."""
    op = BY_CODE.get(raw[0]) if raw else None
    if op is None or len(raw) != op.size:
        raise OpcodeError(f"invalid opcode bytes {raw.hex()}")
    if op.form == "run":
        return Motion(op.mnemonic, raw[0] & RUN_MAX)
    if op.form == "extended":
        _, count, speed = _EXTENDED.unpack(raw)
        if count == 0:
            raise OpcodeError(f"extended {op.mnemonic} with count 0")
        return Motion(op.mnemonic, count, speed)
    return Motion(op.mnemonic)


def decode_motions(data: bytes) -> tuple[Motion, ...]:
    """Every motion in opcode bytes (raises OpcodeError on anything invalid)."""
    return tuple(decode_command(raw) for raw in split_commands(data))
