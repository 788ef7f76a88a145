"""SPEC.md agrees with the data files and the codec: every message, field, error code and
constant is documented, and every worked example re-encodes to the bytes the spec shows."""

import re

from protocol import messages as M
from protocol.definitions import DEFINITIONS, HERE
from protocol.frames import encode_frame, frame_body

SPEC = (HERE / "SPEC.md").read_text()


def test_every_message_and_field_is_specified():
    for m in DEFINITIONS.messages:
        heading = f"#### `{m.name}` (0x{m.id:02X},"
        assert heading in SPEC, heading
        section = SPEC.split(heading, 1)[1].split("####", 1)[0]
        for f in m.fields:
            assert f"| {f.offset} | `{f.name}` |" in section, (m.name, f.name)


def test_every_error_code_state_and_constant_is_specified():
    for name, value in DEFINITIONS.error_codes.items():
        assert f"| {value} | `{name}` |" in SPEC
    for name, value in DEFINITIONS.states.items():
        assert f"| {value} | `{name}` |" in SPEC
    for name, value in DEFINITIONS.constants.items():
        assert f"| `{name}` | {value} |" in SPEC


def test_worked_examples_encode_as_shown():
    blocks = re.findall(r"```example\n(.*?) seq=(\d+) session=(\d+)\nbody: (.*?)\nwire: (.*?)\n```", SPEC)
    assert len(blocks) >= 5
    for expr, seq, session, body, wire in blocks:
        frame = M.to_frame(eval(expr, {"M": M}), seq=int(seq), session=int(session))
        assert frame_body(frame).hex(" ") == body, expr
        assert encode_frame(frame).hex(" ") == wire, expr


def _spec_version(messages, opcodes):
    """SPEC.md section 9, written out independently of protocol.definitions."""
    import hashlib
    import json

    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k != "doc"}
        return [strip(v) for v in value] if isinstance(value, list) else value
    canon = json.dumps({"messages": strip(messages), "opcodes": strip(opcodes)}, sort_keys=True,
                       separators=(",", ":"))
    return canon, int.from_bytes(hashlib.sha256(canon.encode()).digest()[:4], "big")


def test_the_version_hash_worked_example_and_the_real_version():
    import tomllib
    section = SPEC.split("## 9. The version hash", 1)[1]
    files = re.search(r"messages.toml:(.*?)\n    opcodes.toml:(.*?)\n\n", section, re.S)
    unindent = lambda text: "\n".join(line.strip() for line in text.splitlines())  # noqa: E731
    messages, opcodes = tomllib.loads(unindent(files.group(1))), tomllib.loads(unindent(files.group(2)))
    canon, version = _spec_version(messages, opcodes)
    block = re.search(r"```version-example\ncanonical: (.*?)\nsha256: ([0-9a-f]+)\.\.\.\nversion: 0x([0-9A-F]{8})\n```",
                      section)
    assert block.group(1) == canon and int(block.group(3), 16) == version
    assert f"{version:08x}" == block.group(2)[:8]
    with open(HERE / "messages.toml", "rb") as m, open(HERE / "opcodes.toml", "rb") as o:
        assert _spec_version(tomllib.load(m), tomllib.load(o))[1] == DEFINITIONS.version
