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
