"""The protocol's definitions, loaded from ``messages.toml`` and ``opcodes.toml``.

Everything else (the frame constants, the message codec, the opcode codec, the C header) reads
its numbers from here, so the data files are the single source of truth. ``VERSION`` is the
protocol version exchanged at connect: the first four bytes (big-endian) of the SHA-256 of
both files' canonical JSON without their ``doc`` strings, so a comment edit is not a new
protocol but any change of a name, id, type or constant is.
"""

from __future__ import annotations

import hashlib
import json
import struct
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from protocol.errors import DefinitionError

HERE = Path(__file__).resolve().parent
MESSAGES_PATH = HERE / "messages.toml"
OPCODES_PATH = HERE / "opcodes.toml"

#: struct codes of the fixed-size field types (all little-endian on the wire).
FIELD_TYPES: Mapping[str, str] = {"u8": "B", "u16": "H", "u32": "I", "i8": "b", "i16": "h", "i32": "i"}
C_TYPES: Mapping[str, str] = {"u8": "uint8_t", "u16": "uint16_t", "u32": "uint32_t",
                              "i8": "int8_t", "i16": "int16_t", "i32": "int32_t"}


@dataclass(frozen=True, slots=True)
class FieldDef:
    """One message field; ``type`` is a key of FIELD_TYPES or ``"bytes"`` (the rest)."""

    name: str
    type: str
    offset: int
    doc: str = ""

    @property
    def size(self) -> int:
        """Bytes on the wire; 0 for the variable ``bytes`` tail."""
        return 0 if self.type == "bytes" else struct.calcsize("<" + FIELD_TYPES[self.type])


@dataclass(frozen=True, slots=True)
class MessageDef:
    """One message: its id, who sends it, whether it is sequenced, and its fields in order."""

    name: str
    id: int
    direction: str
    sequenced: bool
    fields: tuple[FieldDef, ...]
    doc: str = ""

    @property
    def fixed_size(self) -> int:
        """Bytes of the fixed-size fields (the whole payload unless there is a bytes tail)."""
        return sum(field.size for field in self.fields)

    @property
    def has_tail(self) -> bool:
        return bool(self.fields) and self.fields[-1].type == "bytes"

    @property
    def struct_format(self) -> str:
        return "<" + "".join(FIELD_TYPES[f.type] for f in self.fields if f.type != "bytes")


@dataclass(frozen=True, slots=True)
class OpcodeDef:
    """One opcode entry; ``code`` is the base for ``run`` forms (code | count)."""

    mnemonic: str
    form: str
    code: int
    doc: str = ""

    @property
    def size(self) -> int:
        return 4 if self.form == "extended" else 1


@dataclass(frozen=True, slots=True)
class Definitions:
    constants: Mapping[str, int]
    messages: tuple[MessageDef, ...]
    error_codes: Mapping[str, int]
    states: Mapping[str, int]
    opcodes: tuple[OpcodeDef, ...]
    version: int


def _strip_docs(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _strip_docs(v) for k, v in value.items() if k != "doc"}
    if isinstance(value, list):
        return [_strip_docs(v) for v in value]
    return value


def definitions_hash(messages: Mapping[str, Any], opcodes: Mapping[str, Any]) -> int:
    """The protocol version of two parsed data files (see the module docstring)."""
    canon = json.dumps({"messages": _strip_docs(messages), "opcodes": _strip_docs(opcodes)},
                       sort_keys=True, separators=(",", ":"))
    return int.from_bytes(hashlib.sha256(canon.encode()).digest()[:4], "big")


def _named_values(raw: list[dict[str, Any]], what: str) -> dict[str, int]:
    out: dict[str, int] = {}
    for entry in raw:
        name, value = entry["name"], int(entry["value"])
        if name in out or value in out.values():
            raise DefinitionError(f"{what} {name!r}: duplicate name or value {value}")
        out[name] = value
    return out


def parse(messages: Mapping[str, Any], opcodes: Mapping[str, Any]) -> Definitions:
    """Validate two parsed data files and build the definitions."""
    constants = {k: int(v) for k, v in messages["constants"].items()}
    max_payload = constants["max_payload"]
    if not 1 <= constants["seq_bits"] <= 8:
        raise DefinitionError("seq_bits must be 1..8 (one header byte)")
    if constants["max_window"] >= 1 << constants["seq_bits"]:
        raise DefinitionError("max_window must be below 2**seq_bits (go-back-N)")
    defs: list[MessageDef] = []
    for raw in messages["message"]:
        fields, offset = [], 0
        for i, f in enumerate(raw.get("fields", [])):
            if f["type"] != "bytes" and f["type"] not in FIELD_TYPES:
                raise DefinitionError(f"{raw['name']}.{f['name']}: unknown type {f['type']!r}")
            if f["type"] == "bytes" and i != len(raw["fields"]) - 1:
                raise DefinitionError(f"{raw['name']}.{f['name']}: bytes must be the last field")
            field = FieldDef(f["name"], f["type"], offset, f.get("doc", ""))
            fields.append(field)
            offset += field.size
        if raw["direction"] not in ("host", "mcu"):
            raise DefinitionError(f"{raw['name']}: direction must be host or mcu")
        if offset > max_payload:
            raise DefinitionError(f"{raw['name']}: {offset} bytes exceed max_payload")
        defs.append(MessageDef(raw["name"], int(raw["id"]), raw["direction"], bool(raw["sequenced"]),
                               tuple(fields), raw.get("doc", "")))
    if len({d.id for d in defs}) != len(defs) or len({d.name for d in defs}) != len(defs):
        raise DefinitionError("message ids and names must be unique")
    if any(not 1 <= d.id <= 255 for d in defs):
        raise DefinitionError("message ids must be 1..255")
    ops = tuple(OpcodeDef(o["mnemonic"], o["form"], int(o.get("code", o.get("base", -1))), o.get("doc", ""))
                for o in opcodes["opcode"])
    covered: set[int] = set()
    for op in ops:
        codes = set(range(op.code + 1, op.code + 64)) if op.form == "run" else {op.code}
        if op.form not in ("run", "fixed", "extended") or covered & codes or not 0 <= op.code <= 255:
            raise DefinitionError(f"opcode {op.mnemonic} ({op.form}): bad form or overlapping code")
        covered |= codes
    return Definitions(constants, tuple(defs), _named_values(messages["error_code"], "error code"),
                       _named_values(messages["state"], "state"), ops, definitions_hash(messages, opcodes))


def load(messages_path: Path = MESSAGES_PATH, opcodes_path: Path = OPCODES_PATH) -> Definitions:
    """Read and validate the two data files."""
    with open(messages_path, "rb") as m, open(opcodes_path, "rb") as o:
        return parse(tomllib.load(m), tomllib.load(o))


DEFINITIONS = load()
VERSION = DEFINITIONS.version
CONSTANTS = DEFINITIONS.constants
ERROR_CODES = DEFINITIONS.error_codes
STATES = DEFINITIONS.states
