"""Seeds for the fuzz target (corpus/ beside this file), from the shared vectors' scenarios:
each scenario's host bytes as raw UART chunks with clock steps between them, and the same
exchanges as well-formed-frame operations (see fuzz.c).
Run from the repository: python firmware_bridge/c/tools/fuzz/make_corpus.py"""

import hashlib
import json
from pathlib import Path

HERE = Path(__file__).parent
ROOT = HERE.parents[3]                                 # the repository, above firmware_bridge/c/tools/fuzz
VECTORS = ROOT / "protocol" / "vectors" / "vectors.jsonl"


def ops_raw(host: bytes) -> bytes:
    out = bytearray()
    for at in range(0, len(host), 255):
        piece = host[at:at + 255]
        out += bytes([0, len(piece)]) + piece
    return bytes(out + bytes([2, 1]))                  # then 8 ms pass


def ops_framed(host: bytes) -> bytes:
    from protocol.frames import Frame, FrameDecoder
    out = bytearray()
    for frame in FrameDecoder().feed(host):
        if isinstance(frame, Frame):
            chunk = bytes([frame.msg, frame.seq, frame.session]) + frame.payload
            out += bytes([1, len(chunk)]) + chunk
    return bytes(out + bytes([2, 30]))


def op_frame(message, seq: int = 0, session: int = 5) -> bytes:
    from protocol import messages as M
    frame = M.to_frame(message, seq=seq, session=session)
    chunk = bytes([frame.msg, frame.seq, frame.session]) + frame.payload
    return bytes([1, len(chunk)]) + chunk


def long_run_seed() -> bytes:
    """Upload, overflow the stream buffer, a run refused busy, an unattended run to its end,
    and the receive ring overrun (raw bytes with no main loop between them)."""
    from protocol import messages as M
    from protocol.definitions import VERSION
    from protocol.frames import crc32
    program = bytes([0xC1, 0x05, 0x81, 0xA3, 0x02, 0xC0]) * 4
    out = bytearray(op_frame(M.Hello(VERSION, 1, 5, 0), session=0))
    out += op_frame(M.UploadBegin(len(program), crc32(program)), 0)
    out += op_frame(M.UploadChunk(0, program), 1)
    out += op_frame(M.UploadCommit(crc32(program)), 2)
    for batch in range(3):                              # 96 commands for 64 slots
        out += op_frame(M.Stream(32 * batch, bytes([0x81]) * 32), 3 + batch)
    out += op_frame(M.Run(crc32(program), 1), 6)        # busy: stream commands wait
    for stamp in range(2, 6):                           # they run; pings keep the host alive
        out += bytes([2, 30]) + op_frame(M.Ping(stamp))
    out += op_frame(M.Run(crc32(program), 1), 7)        # unattended
    out += bytes([2, 120])                              # to its end
    noise = bytes(range(1, 200))
    for _ in range(4):                                  # 796 bytes into a 512-byte ring
        out += bytes([0x40, len(noise)]) + noise
    out += bytes([2, 1]) + op_frame(M.Ping(1)) + bytes([2, 1])   # the ring drains; resync
    return bytes(out)


def crash_seed() -> bytes:
    """A stream command that crashes as it starts (fuzz.c: opcodes ending in 0xD), a resume
    after it, and a crash found during a motion (mm_motion_fault(MM_ERR_CRASH))."""
    from protocol import messages as M
    from protocol.definitions import VERSION
    out = bytearray(op_frame(M.Hello(VERSION, 1, 5, 0), session=0))
    out += op_frame(M.Stream(0, bytes([0x0D, 0x80, 0x81])), 0)       # F13 crashes at once
    out += bytes([2, 4])
    out += op_frame(M.Hello(VERSION, 1, 6, 1), session=0)            # resume from executed 1
    out += op_frame(M.Stream(1, bytes([0x05, 0x80])), 0, session=6)
    out += bytes([4, 4])                                             # the motion hits a wall
    out += bytes([2, 10])
    return bytes(out)


def main() -> None:
    seeds: dict[str, bytearray] = {}
    name = ""
    for line in VECTORS.read_text().splitlines():
        v = json.loads(line)
        if v["type"] == "scenario":
            name = v["name"]
            seeds[name + " raw"] = bytearray()
            seeds[name + " framed"] = bytearray()
        elif v["type"] == "step" and v["host"]:
            host = bytes.fromhex(v["host"])
            seeds[name + " raw"] += ops_raw(host)
            seeds[name + " framed"] += ops_framed(host)
        elif v["type"] == "decode":
            seeds[f"decode {v['name']}"] = bytearray(ops_raw(bytes.fromhex(v["wire"])))
    seeds["long run"] = bytearray(long_run_seed())
    seeds["crash"] = bytearray(crash_seed())
    out = HERE / "corpus"
    out.mkdir(exist_ok=True)
    for old in out.iterdir():                           # seeds of older vectors go
        old.unlink()
    for data in seeds.values():
        (out / hashlib.sha1(data).hexdigest()[:16]).write_bytes(bytes(data))
    print(f"{len(seeds)} seeds in {out}")


if __name__ == "__main__":
    main()
