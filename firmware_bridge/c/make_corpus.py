"""Seeds for the fuzz target (fuzz_corpus/), from the shared vectors' scenarios: each scenario's
host bytes as raw UART chunks with clock steps between them, and the same exchanges as
well-formed-frame operations (see fuzz.c). Run: python firmware_bridge/c/make_corpus.py"""

import hashlib
import json
from pathlib import Path

HERE = Path(__file__).parent
VECTORS = HERE.parents[1] / "protocol" / "vectors" / "vectors.jsonl"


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
    out = HERE / "fuzz_corpus"
    out.mkdir(exist_ok=True)
    for data in seeds.values():
        (out / hashlib.sha1(data).hexdigest()[:16]).write_bytes(bytes(data))
    print(f"{len(seeds)} seeds in {out}")


if __name__ == "__main__":
    main()
