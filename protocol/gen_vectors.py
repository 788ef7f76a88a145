"""Byte-level test vectors shared by the Python codec and the C library (protocol/vectors/).

``python -m protocol.gen_vectors`` writes ``protocol/vectors/vectors.jsonl``: one JSON object a
line (so a small C reader can take it apart), of three kinds:

* ``frame``: a message with its fields, ``seq`` and ``session``, the frame ``body`` and the
  ``wire`` bytes (hex). Both sides decode ``wire`` to ``body`` and encode ``body`` to ``wire``.
* ``decode``: a byte stream (``wire``) and what a receiver finds in it: the valid ``frames``
  (bodies, in order) and the number of ``bad`` frames (CRC, length, COBS, over-long).
* ``retained``: the retained block's 17 bytes for ``boot_count``, ``executed``, ``session``
  (SPEC.md section 3); an MCU booting from it counts one more boot, a corrupted one is a cold boot.
* ``scenario`` then ``step`` lines (``reset``: a warm reset instead of host bytes): a freshly booted MCU (cold, empty program store, the
  clock standing at 0 ms) is fed each step's ``host`` bytes; ``mcu`` is every byte it sends in
  answer (``frames`` names them, for people). Generated from protocol/mcu.py; the C library must
  send the same bytes. The scenario line describes its fake board: every command takes ``ms``
  and ends at pose ``x``, ``y``, ``heading`` sensing ``walls`` (255, 255, 255, 0: no pose
  tracked), except that a command whose first opcode byte is ``crash_opcode`` (-1: none) drives
  into a wall after ``crash_ms`` and stops at ``crash_x``, ``crash_y``, ``crash_heading`` sensing
  ``crash_walls`` (SPEC.md section 5, crash).

``--check`` exits 1 when the file is stale.
"""

from __future__ import annotations

import json
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any, Callable, Iterator

from protocol import messages as M
from protocol.config import TELEMETRY_CRASHED, LinkConfig, McuConfig, MotionOutcome
from protocol.definitions import ERROR_CODES, VERSION
from protocol.frames import Frame, FrameDecoder, crc32, encode_frame, frame_body
from protocol.mcu import McuLink, retained_image

VECTORS_PATH = Path(__file__).with_name("vectors") / "vectors.jsonl"


def _values(message: M.Message) -> list[tuple[str, Any]]:
    """(field name, value) in layout order (messages are frozen dataclasses)."""
    instance: Any = message
    return [(f.name, getattr(message, f.name)) for f in fields(instance)]


def _fields(message: M.Message) -> dict[str, Any]:
    return {name: (v.hex() if isinstance(v, bytes) else v) for name, v in _values(message)}


def message_from(name: str, values: dict[str, Any]) -> M.Message:
    """The message a vector names (bytes fields are hex strings)."""
    cls: Any = M.BY_NAME[name]
    kwargs = {f.name: (bytes.fromhex(values[f.name]) if f.type in ("bytes", bytes) else values[f.name])
              for f in fields(cls)}
    message: M.Message = cls(**kwargs)
    return message


def _frame(name: str, message: M.Message, seq: int = 0, session: int = 0) -> dict[str, Any]:
    frame = M.to_frame(message, seq=seq, session=session)
    return {"type": "frame", "name": name, "message": message.NAME, "fields": _fields(message),
            "seq": seq, "session": session, "body": frame_body(frame).hex(), "wire": encode_frame(frame).hex()}


def _wire(message: M.Message, seq: int = 0, session: int = 0) -> bytes:
    return encode_frame(M.to_frame(message, seq=seq, session=session))


BAD_PROGRAM = bytes([0x05, 0x83, 0x80])                                              # 0x83 is no opcode
PROGRAM = bytes([0xC1, 0x05, 0x81, 0xF0, 0x07, 0x00, 0x00, 0xA3, 0x02, 0xC0]) * 30   # 300 bytes


def frame_vectors() -> Iterator[dict[str, Any]]:
    yield _frame("hello", M.Hello(VERSION, 1, 1, 0))
    yield _frame("hello resume", M.Hello(VERSION, 1, 200, 1))
    yield _frame("ping", M.Ping(0x01020304), session=3)
    yield _frame("stop", M.Stop(7), session=1)
    yield _frame("upload_begin", M.UploadBegin(len(PROGRAM), crc32(PROGRAM)), seq=0, session=2)
    yield _frame("upload_chunk full", M.UploadChunk(0, PROGRAM[:M.max_tail(M.UploadChunk)]), seq=1, session=2)
    yield _frame("upload_commit", M.UploadCommit(crc32(PROGRAM)), seq=3, session=2)
    yield _frame("run", M.Run(crc32(PROGRAM), 1), seq=4, session=2)
    yield _frame("stream", M.Stream(0, bytes([0x05, 0x80, 0x03])), seq=3, session=1)
    yield _frame("stream extended", M.Stream(300, bytes([0xF0, 0x10, 0xDC, 0x05, 0xA6, 0x44, 0xA9])), seq=255, session=9)
    yield _frame("identify", M.Identify(VERSION, 1, 1, 1, 1, 64, 512, 4096, 1000, 0, 1), session=1)
    yield _frame("ack", M.Ack(4, 3, 1, 0), session=1)
    yield _frame("ack held", M.Ack(10, 40, 20, 0b0101), session=1)
    yield _frame("nak bad_frame", M.Nak(4, 1, 0), session=1)
    yield _frame("nak held", M.Nak(250, 2, 0b1110), session=1)
    yield _frame("status", M.Status(2, 7, 3, 9, 100, 90, 123456, 0xDEADBEEF, crc32(PROGRAM), 2), session=1)
    yield _frame("telemetry", M.Telemetry(12, 0x81, 0, 5000, 375, -420, -3, 1, 11, 0, 0xBA, 0), session=1)
    yield _frame("telemetry pose unknown", M.Telemetry(3, 0x80, 1, 70, 250, 0, 0, 255, 255, 255, 0, 0), session=1)
    yield _frame("telemetry crashed", M.Telemetry(5, 0x04, 0, 2960, 130, 0, 0, 3, 5, 2, 0x72, TELEMETRY_CRASHED),
                 session=1)
    yield _frame("reset_notice", M.ResetNotice(8, 1, 1234, 3))
    yield _frame("error", M.Error(9, 0x14, 77), session=1)
    yield _frame("error crash", M.Error(ERROR_CODES["crash"], M.Stream.ID, 5), session=1)
    yield _frame("program_stored", M.ProgramStored(len(PROGRAM), crc32(PROGRAM)), session=2)


def decode_vectors() -> Iterator[dict[str, Any]]:
    good = _wire(M.Stream(0, bytes([0x05, 0x80, 0x03])), seq=3, session=1)
    other = _wire(M.Ping(99), session=1)
    flipped = bytearray(good)
    flipped[-3] ^= 0x10                                 # a CRC byte
    long_len = bytearray(frame_body(M.to_frame(M.Ping(99), session=1)))
    long_len[0] = 5                                     # LEN says 5, the payload is 4
    long_len[-4:] = crc32(bytes(long_len[:-4])).to_bytes(4, "little")
    from cobs import cobs
    cases = [
        ("two frames back to back", good + other),
        ("empty pieces are ignored", b"\x00\x00\x00" + good + b"\x00\x00" + other),
        ("a flipped CRC byte, then a good frame", bytes(flipped) + other),
        ("LEN disagrees with the length (CRC good)", b"\x00" + cobs.encode(bytes(long_len)) + b"\x00" + other),
        ("a COBS code past the end", b"\x00\x09\x01\x02\x00" + other),
        ("too short for a header and CRC", b"\x00\x03\x01\x02\x00" + other),
        ("over-long run: exactly one bad frame at the delimiter", b"\x00" + bytes([0x11]) * 300 + b"\x00" + other),
        ("a lost delimiter joins two frames into one bad one", good[:-1] + other[1:] + other),
        ("garbage before the first delimiter", b"\x37\x42" + good),
    ]
    for name, wire in cases:
        found = FrameDecoder().feed(wire)
        bodies = [frame_body(f).hex() for f in found if isinstance(f, Frame)]
        yield {"type": "decode", "name": name, "wire": wire.hex(), "frames": bodies,
               "bad": sum(1 for f in found if not isinstance(f, Frame))}


def _names(data: bytes) -> list[str]:
    out = []
    for item in FrameDecoder().feed(data):
        if isinstance(item, Frame):
            message = M.from_frame(item)
            shown = tuple(v for _, v in _values(message))
            out.append(f"{type(message).__name__}{shown} ses={item.session}")
    return out


RESET = b"reset"
"""A step's host bytes that stand for a warm reset instead (RAM lost, retained block kept)."""


PLAIN_BOARD: dict[str, int] = {"ms": 1000, "x": 255, "y": 255, "heading": 255, "walls": 0, "crash_opcode": -1,
                               "crash_ms": 0, "crash_x": 255, "crash_y": 255, "crash_heading": 255, "crash_walls": 0}
"""The scenarios' fake board: 1000 ms a command, no pose tracked, never a crash."""


def board_motion(board: dict[str, int]) -> Callable[[bytes], MotionOutcome]:
    """The ``duration`` hook of a scenario's fake board (see the module docstring)."""
    def motion(raw: bytes) -> MotionOutcome:
        if raw[0] == board["crash_opcode"]:
            return MotionOutcome(board["crash_ms"] / 1000.0, board["crash_x"], board["crash_y"],
                                 board["crash_heading"], board["crash_walls"], crashed=True)
        return MotionOutcome(board["ms"] / 1000.0, board["x"], board["y"], board["heading"], board["walls"])
    return motion


def scenario(name: str, steps: list[tuple[str, bytes]],
             board: dict[str, int] = PLAIN_BOARD) -> Iterator[dict[str, Any]]:
    """Run ``steps`` (comment, host bytes or RESET) through a freshly booted protocol.mcu at 0 ms."""
    mcu = McuLink(LinkConfig(), McuConfig(duration=board_motion(board)))
    booted = mcu.reset(0.0, cold=True) + mcu.poll(0.0)
    yield {"type": "scenario", "name": name, **board}
    yield {"type": "step", "name": "boot", "host": "", "mcu": booted.hex(), "frames": _names(booted)}
    for comment, data in steps:
        if data is RESET:
            out = mcu.reset(0.0) + mcu.poll(0.0)
            yield {"type": "step", "name": comment, "reset": 1, "host": "", "mcu": out.hex(), "frames": _names(out)}
            continue
        out = mcu.feed(data, 0.0)
        yield {"type": "step", "name": comment, "host": data.hex(), "mcu": out.hex(), "frames": _names(out)}


def scenario_vectors() -> Iterator[dict[str, Any]]:
    S = 5
    hello = _wire(M.Hello(VERSION, 1, S, 0))
    stream = lambda seq, first, cmds: _wire(M.Stream(first, bytes(cmds)), seq=seq, session=S)  # noqa: E731
    yield from scenario("handshake, stream, duplicate, selective repeat", [
        ("hello", hello),
        ("hello again (its identify was lost)", hello),
        ("stream seq 0: F5 L F3", stream(0, 0, [0x05, 0x80, 0x03])),
        ("seq 0 again (its ack was lost)", stream(0, 0, [0x05, 0x80, 0x03])),
        ("seq 2 after a gap: held, nak", stream(2, 5, [0x81, 0x81])),
        ("seq 3 within the nak holdoff: held, ack", stream(3, 7, [0x82])),
        ("seq 1 fills the gap: 1, 2, 3 acted on", stream(1, 3, [0x80, 0x80])),
        ("ping", _wire(M.Ping(4242), session=S)),
    ])
    yield from scenario("warm reset and resume", [
        ("hello", hello),
        ("stream seq 0: L R U (L starts)", stream(0, 0, [0x80, 0x81, 0x82])),
        ("a warm reset: reset_notice with executed 1 for session 5", RESET),
        ("stream without a session: nak no_session", stream(1, 3, [0x80])),
        ("hello session 6 with RESUME: executed 1 belongs to session 5", _wire(M.Hello(VERSION, 1, 6, 1))),
        ("stream from index 1 again", _wire(M.Stream(1, bytes([0x81, 0x82])), seq=0, session=6)),
        ("a reset again, then hello without RESUME: executed restarts at 0", RESET),
        ("hello session 7", _wire(M.Hello(VERSION, 1, 7, 0))),
    ])
    chunk = 200
    upload = [("upload_begin", _wire(M.UploadBegin(len(PROGRAM), crc32(PROGRAM)), seq=0, session=S))]
    for i, at in enumerate(range(0, len(PROGRAM), chunk)):
        upload.append((f"upload_chunk {at}", _wire(M.UploadChunk(at, PROGRAM[at:at + chunk]), seq=1 + i, session=S)))
    n = len(upload)
    yield from scenario("program upload and run", [
        ("hello", hello), *upload,
        ("upload_commit", _wire(M.UploadCommit(crc32(PROGRAM)), seq=n, session=S)),
        ("upload_commit again (program_stored was lost)", _wire(M.UploadCommit(crc32(PROGRAM)), seq=n + 1, session=S)),
        ("run", _wire(M.Run(crc32(PROGRAM), 0), seq=n + 2, session=S)),
        ("upload_begin while running: busy", _wire(M.UploadBegin(4, 0), seq=n + 3, session=S)),
        ("stop", _wire(M.Stop(9), session=S)),
    ])
    crash_board = {**PLAIN_BOARD, "x": 1, "y": 11, "heading": 0, "walls": 0xBA, "crash_opcode": 0x04,
                   "crash_ms": 130, "crash_x": 3, "crash_y": 5, "crash_heading": 2, "crash_walls": 0x72}
    yield from scenario("a crash into a wall ends the session; resume after it", [
        ("hello", hello),
        ("stream seq 0: F4 L R; F4 crashes: error(crash) first, the session ends, its telemetry",
         stream(0, 0, [0x04, 0x80, 0x81])),
        ("stream seq 1 in the ended session: nak no_session", stream(1, 3, [0x80])),
        ("upload_begin in the ended session: nak no_session",
         _wire(M.UploadBegin(4, 0), seq=1, session=S)),
        ("hello session 6 with RESUME: executed 1 (the crashed command counted)", _wire(M.Hello(VERSION, 1, 6, 1))),
        ("stream from index 1: L R (they wait for the crashed motion's 130 ms)",
         _wire(M.Stream(1, bytes([0x80, 0x81])), seq=0, session=6)),
    ], crash_board)
    crash_program = bytes([0x04, 0x80, 0x81])                  # F4 L R: F4 crashes
    yield from scenario("a program that crashes into a wall", [
        ("hello", hello),
        ("upload_begin", _wire(M.UploadBegin(len(crash_program), crc32(crash_program)), seq=0, session=S)),
        ("upload_chunk", _wire(M.UploadChunk(0, crash_program), seq=1, session=S)),
        ("upload_commit", _wire(M.UploadCommit(crc32(crash_program)), seq=2, session=S)),
        ("run: F4 crashes at once: error(crash, ref_msg = run, detail = 0), the run and session end", _wire(M.Run(crc32(crash_program), 0), seq=3, session=S)),
    ], crash_board)
    yield from scenario("refusals", [
        ("stream before any hello: nak no_session", stream(0, 0, [0x05])),
        ("hello with another version: identify session 0", _wire(M.Hello(VERSION ^ 1, 1, S, 0))),
        ("hello", hello),
        ("unknown message 0x20", encode_frame(Frame(0x20, 0, S, b"\x01"))),
        ("ping with 3 bytes: bad_payload", encode_frame(Frame(M.Ping.ID, 0, S, b"\x01\x02\x03"))),
        ("an MCU message at the MCU: ignored", _wire(M.Ack(0, 0, 0, 0), session=S)),
        ("chunk without begin", _wire(M.UploadChunk(0, b"\x01"), seq=0, session=S)),
        ("commit without begin", _wire(M.UploadCommit(1), seq=1, session=S)),
        ("run without a program", _wire(M.Run(1, 0), seq=2, session=S)),
        ("stream with a bad opcode", stream(3, 0, [0x05, 0x83])),
        ("stream with a count-0 extended F", stream(4, 0, [0xF0, 0x00, 0x00, 0x00])),
        ("stream of 33 commands", stream(5, 0, [0x80] * 33)),
        ("stream with an index gap", stream(6, 9, [0x80])),
        ("upload_begin too large", _wire(M.UploadBegin(1 << 20, 0), seq=7, session=S)),
        ("stream for another session: nak no_session", _wire(M.Stream(0, b"\x80"), seq=8, session=S + 1)),
        ("a bad frame: nak bad_frame", b"\x00\x09\x01\x02\x00"),
        ("upload_begin of a program with an invalid command", _wire(M.UploadBegin(3, crc32(BAD_PROGRAM)), seq=8, session=S)),
        ("upload_chunk", _wire(M.UploadChunk(0, BAD_PROGRAM), seq=9, session=S)),
        ("upload_commit: bad_opcode at byte 1, nothing stored", _wire(M.UploadCommit(crc32(BAD_PROGRAM)), seq=10, session=S)),
        ("run: still no program", _wire(M.Run(crc32(BAD_PROGRAM), 0), seq=11, session=S)),
    ])


def retained_vectors() -> Iterator[dict[str, Any]]:
    for boot_count, executed, session in ((7, 1234, 3), (1, 0, 0), (0xFFFFFFFF, 0x89ABCDEF, 255)):
        yield {"type": "retained", "name": f"retained {boot_count} {executed} {session}",
               "boot_count": boot_count, "executed": executed, "session": session,
               "image": retained_image(boot_count, executed, session).hex()}


def generate() -> str:
    lines = [json.dumps(v, sort_keys=False)
             for v in (*frame_vectors(), *decode_vectors(), *retained_vectors(), *scenario_vectors())]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    text = generate()
    if "--check" in args:
        current = VECTORS_PATH.read_text() if VECTORS_PATH.exists() else ""
        if current != text:
            print(f"{VECTORS_PATH} is stale: run python -m protocol.gen_vectors", file=sys.stderr)
            return 1
        return 0
    VECTORS_PATH.write_text(text)
    print(f"wrote {VECTORS_PATH}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
