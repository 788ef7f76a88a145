"""An emulated board's flash kept in a file: ``emu://?maze=FILE&flash=out/board.flash``.

A real board keeps its program store across power cycles; an ``emu://`` board lives only as
long as the command that opened it. Naming a flash file in the URL keeps the store between
processes, so ``micromouse flash PROG --port URL`` then ``micromouse run PROG --port URL``
runs what was flashed. A missing file is an erased store (no program).

The file holds exactly what the MCU keeps in flash (``protocol.mcu.McuLink.program`` and its
``program_crc``), in a small binary layout, all integers little-endian:

======  ====  ==============================================================================
offset  size  field
======  ====  ==============================================================================
0       4     magic ``MMEF`` (micromouse emulator flash)
4       2     format version, 1
6       2     slot count, 1 (the program store)
8       4     slot length N in bytes (0: erased)
12      4     slot CRC-32 (the board's ``program_crc``: CRC-32/ISO-HDLC of the N bytes; 0 if erased)
16      N     the slot: the program's opcode bytes, as uploaded and committed
16+N    4     CRC-32 of bytes 0 .. 16+N-1 (the whole image before it)
======  ====  ==============================================================================

It is data only (no pickle, nothing executable): read back, it is checked (magic, version,
both CRCs, every opcode valid, the size within the board's ``program_capacity``) and refused
naming the file when any check fails. It is written whole to ``FILE.tmp`` and renamed over
``FILE`` (``os.replace``), so a write that is interrupted leaves the old image valid.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

from firmware_bridge.errors import BadFlashFile
from planner.files import write_atomically
from protocol.frames import crc32
from protocol.opcodes import first_invalid_command

MAGIC = b"MMEF"
FORMAT_VERSION = 1
_HEADER = struct.Struct("<4sHHII")
_TAIL = struct.Struct("<I")


@dataclass(frozen=True)
class FlashImage:
    """The program store: its bytes and CRC-32 (``b""`` and 0 when erased)."""

    program: bytes = b""
    crc: int = 0

    def to_bytes(self) -> bytes:
        body = _HEADER.pack(MAGIC, FORMAT_VERSION, 1, len(self.program), self.crc) + self.program
        return body + _TAIL.pack(crc32(body))

    @classmethod
    def from_bytes(cls, data: bytes, *, path: str = "<flash>", capacity: int | None = None) -> "FlashImage":
        """The image in ``data``, checked (raises BadFlashFile naming ``path``)."""
        def bad(why: str) -> BadFlashFile:
            return BadFlashFile(f"{path}: not an emulator flash file ({why})", path=path)

        if len(data) < _HEADER.size + _TAIL.size:
            raise bad(f"{len(data)} bytes, shorter than a header")
        magic, version, slots, length, crc = _HEADER.unpack_from(data)
        if magic != MAGIC:
            raise bad(f"starts {magic!r}, not {MAGIC!r}")
        if version != FORMAT_VERSION or slots != 1:
            raise bad(f"format {version} with {slots} slots; this version reads format {FORMAT_VERSION}, 1 slot")
        if len(data) != _HEADER.size + length + _TAIL.size:
            raise bad(f"{len(data)} bytes where its header says {_HEADER.size + length + _TAIL.size}: truncated?")
        end = _HEADER.size + length
        (stored,) = _TAIL.unpack_from(data, end)
        if crc32(data[:end]) != stored:
            raise bad("its CRC does not match: damaged")
        program = bytes(data[_HEADER.size:end])
        if (crc32(program) if program else 0) != crc:
            raise bad("the program's CRC does not match: damaged")
        invalid = first_invalid_command(program) if program else None
        if invalid is not None:
            raise bad(f"byte {invalid} of the program is not a valid command")
        if capacity is not None and length > capacity:
            raise BadFlashFile(f"{path}: holds a {length}-byte program; this board's program store "
                               f"holds {capacity} (program_capacity)", path=path)
        return cls(program, crc)


def load_flash(path: str | os.PathLike[str], *, capacity: int | None = None) -> FlashImage:
    """The image at ``path``; an erased store when there is no file yet."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return FlashImage()
    except OSError as error:
        raise BadFlashFile(f"{path}: cannot read the flash file: {error.strerror or error}", path=str(path)) from None
    return FlashImage.from_bytes(data, path=str(path), capacity=capacity)


def save_flash(path: str | os.PathLike[str], image: FlashImage) -> None:
    """Write ``image`` to ``path`` atomically (``path.tmp``, then renamed over ``path``);
    the folder is created when missing."""
    try:
        write_atomically(path, image.to_bytes(), durable=True)
    except OSError as error:
        raise BadFlashFile(f"{path}: cannot write the flash file: {error.strerror or error}", path=str(path)) from None
