"""Benchmark of the UART protocol: throughput, wire efficiency, false accepts, goodput.

    .venv/bin/python bench/bench_protocol.py [--quick] [--json]

* encode / decode throughput (MB/s of wire bytes, median of 5 timed repeats);
* wire efficiency: command bytes and message payload bytes over wire bytes, typical batches;
* false accepts under exhaustive single-bit flips of real, zero-heavy command frames (each
  flipped frame followed by a good one, so the same pass counts next-frame losses), and under
  random 2..8-bit flips and structural faults (truncation, byte drop/insert, lost delimiter,
  spliced frames);
* goodput in commands per second of virtual time over the channel model, 115200 and 921600
  baud, byte error rates 0, 0.1 % and 1 %.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from protocol import messages as M  # noqa: E402
from protocol.channel import Line, Simulation  # noqa: E402
from protocol.frames import Frame, FrameDecoder, decode_frame, encode_frame  # noqa: E402
from protocol.link import HostLink, LinkConfig, McuConfig, McuLink  # noqa: E402
from protocol.opcodes import Motion, encode_motion  # noqa: E402

TYPICAL = [Motion("F", 1), Motion("F", 2), Motion("F", 3), Motion("L"), Motion("R"), Motion("FS90L"),
           Motion("FS90R"), Motion("F45L"), Motion("D", 2), Motion("F90R"), Motion("STOP")]


def command_frames(rng: random.Random, count: int) -> list[Frame]:
    """Zero-heavy frames like real traffic: stream batches with small indices, acks, statuses."""
    out = []
    for i in range(count):
        kind = i % 4
        if kind in (0, 1):
            batch = bytes(b for _ in range(rng.randint(1, 14)) for b in encode_motion(rng.choice(TYPICAL)))
            msg = M.Stream(rng.randint(0, 300), batch)
        elif kind == 2:
            msg = M.Ack(rng.randint(0, 7), rng.randint(0, 300), rng.randint(0, 300))
        else:
            msg = M.Status(2, rng.randint(0, 7), 0, 1, rng.randint(0, 300), rng.randint(0, 300),
                           rng.randint(0, 5000), 0, 0, 0)
        out.append(M.to_frame(msg, seq=rng.randint(0, 7), session=1))
    return out


def timed(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def throughput(quick: bool) -> dict:
    rng = random.Random(1)
    batch = [M.to_frame(M.Stream(i * 32, bytes(encode_motion(rng.choice(TYPICAL))[0] for _ in range(32))),
                        seq=i % 256, session=1) for i in range(2000 if quick else 10000)]
    wire = b"".join(encode_frame(f) for f in batch)
    enc = timed(lambda: [encode_frame(f) for f in batch])
    dec = timed(lambda: FrameDecoder().feed(wire))
    msgs = [M.Stream(f.payload[0], f.payload[4:]) for f in batch]
    full_enc = timed(lambda: [encode_frame(M.to_frame(m, seq=1, session=1)) for m in msgs])
    full_dec = timed(lambda: [M.from_frame(f) for f in FrameDecoder().feed(wire)])
    mb = len(wire) / 1e6
    return {"frames": len(batch), "wire_bytes": len(wire),
            "encode_frame_MBps": round(mb / enc, 1), "decode_frame_MBps": round(mb / dec, 1),
            "encode_message_MBps": round(mb / full_enc, 1), "decode_message_MBps": round(mb / full_dec, 1),
            "decode_frames_per_s": round(len(batch) / dec)}


def efficiency() -> list[dict]:
    rng = random.Random(2)
    rows = []
    for n in (1, 4, 14, 32):
        commands = b"".join(encode_motion(rng.choice(TYPICAL)) for _ in range(n))
        message = M.Stream(1000, commands)
        wire = encode_frame(M.to_frame(message, seq=5, session=1))
        payload = len(M.encode_payload(message))
        rows.append({"commands": n, "command_bytes": len(commands), "payload_bytes": payload,
                     "wire_bytes": len(wire), "command_efficiency": round(len(commands) / len(wire), 3),
                     "payload_efficiency": round(payload / len(wire), 3)})
    return rows


def single_bit_flips(target_flips: int) -> dict:
    rng = random.Random(3)
    follower = M.to_frame(M.Status(1, 0, 0, 1, 0, 0, 0, 0, 0, 0), session=1)
    follower_wire = encode_frame(follower)
    flips = accepted = next_lost = frames = 0
    start = time.perf_counter()
    while flips < target_flips:
        for frame in command_frames(rng, 200):
            wire = bytearray(encode_frame(frame))
            frames += 1
            for bit in range(len(wire) * 8):
                wire[bit >> 3] ^= 1 << (bit & 7)
                got = [x for x in FrameDecoder().feed(bytes(wire) + follower_wire) if isinstance(x, Frame)]
                wire[bit >> 3] ^= 1 << (bit & 7)
                flips += 1
                if follower not in got:
                    next_lost += 1
                if any(g != follower for g in got):
                    accepted += 1
    return {"frames": frames, "flips": flips, "false_accepts": accepted, "next_frame_lost": next_lost,
            "rate_bound_95": f"< {3.0 / flips:.1e}" if accepted == 0 else f"{accepted / flips:.1e}",
            "seconds": round(time.perf_counter() - start, 1)}


def _structural(rng: random.Random, wire: bytes, other: bytes) -> bytes:
    kind = rng.randrange(6)
    body = bytearray(wire)
    if kind == 0:                                   # truncate
        return bytes(body[:rng.randrange(1, len(body))]) + b"\x00"
    if kind == 1:                                   # drop a byte
        del body[rng.randrange(len(body))]
    elif kind == 2:                                 # insert a byte
        body.insert(rng.randrange(len(body)), rng.randrange(256))
    elif kind == 3:                                 # lose the trailing delimiter, splice the next
        return bytes(body[:-1]) + other[1:]
    elif kind == 4:                                 # splice: head of one frame, tail of another
        cut = rng.randrange(2, len(body) - 1)
        return bytes(body[:cut]) + other[min(cut, len(other) - 1):]
    else:                                           # a burst of 2..16 random bytes overwritten
        at = rng.randrange(len(body))
        for i in range(at, min(len(body), at + rng.randint(2, 16))):
            body[i] = rng.randrange(256)
    return bytes(body)


def random_faults(trials: int) -> dict:
    rng = random.Random(4)
    pool = command_frames(rng, 400)
    wires = [encode_frame(f) for f in pool]
    multi = structural = 0
    for t in range(trials):
        i = rng.randrange(len(pool))
        wire = bytearray(wires[i])
        for _ in range(rng.randint(2, 8)):
            bit = rng.randrange(len(wire) * 8)
            wire[bit >> 3] ^= 1 << (bit & 7)
        for x in FrameDecoder().feed(bytes(wire)):
            if isinstance(x, Frame) and x != pool[i]:
                multi += 1
        bad = _structural(rng, wires[i], wires[(i + 1) % len(pool)])
        for x in FrameDecoder().feed(bad):
            if isinstance(x, Frame) and x not in (pool[i], pool[(i + 1) % len(pool)]):
                structural += 1
    return {"trials_each": trials, "multi_bit_false_accepts": multi, "structural_false_accepts": structural}


def goodput(baud: int, ber: float, commands: int, latency: float = 0.0) -> dict:
    rng = random.Random(5)
    config = LinkConfig(handshake_attempts=None)
    host = HostLink(config)
    mcu = McuLink(config, McuConfig(stream_capacity=128, rx_capacity=1024, telemetry=False))
    sim = Simulation(host, mcu, Line(baud, latency, ber, random.Random(6)),
                     Line(baud, latency, ber, random.Random(7)), keep_events=False)
    host.connect()
    sim.run_until(1.0, stop_when=lambda s: host.state == "connected")
    host.stream([rng.choice(TYPICAL) for _ in range(commands)])
    t0 = sim.now
    sim.run_until(t0 + 600, stop_when=lambda s: host.executed >= commands)
    ok = [e.raw for e in mcu.log if e.source == "stream"] == [c for c in host_commands(rng, commands)]
    return {"baud": baud, "byte_error_rate": ber, "latency_ms": latency * 1000, "commands": commands,
            "executed": host.executed, "exactly_once_in_order": ok,
            "virtual_s": round(sim.now - t0, 3), "commands_per_s": round(host.executed / (sim.now - t0)),
            "retransmits": host.stats["retransmits"], "timeouts": host.stats["timeouts"]}


def host_commands(rng: random.Random, n: int) -> list[bytes]:
    again = random.Random(5)
    return [encode_motion(again.choice(TYPICAL)) for _ in range(n)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="about 30 s instead of several minutes")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--flips", type=int, metavar="N",
                        help="single-bit flips to try (default 10.5 M, 0.3 M with --quick); "
                             "31 M with no false accept bounds the rate below 1e-7 at 95%%")
    args = parser.parse_args(argv)
    q = args.quick
    report: dict = {"throughput": throughput(q), "efficiency": efficiency()}
    report["single_bit_flips"] = single_bit_flips(args.flips or (300_000 if q else 10_500_000))
    report["random_faults"] = random_faults(20_000 if q else 1_000_000)
    report["goodput"] = [goodput(baud, ber, 5000 if q else 20000, lat)
                         for baud in (115200, 921600) for ber in (0.0, 0.001, 0.01) for lat in (0.0, 0.016)]
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    t = report["throughput"]
    print(f"throughput ({t['frames']} stream frames of 32 commands, {t['wire_bytes']} wire bytes, median of 5)")
    print(f"  frame encode {t['encode_frame_MBps']} MB/s, decode {t['decode_frame_MBps']} MB/s;"
          f" message+frame encode {t['encode_message_MBps']} MB/s, decode {t['decode_message_MBps']} MB/s")
    print("wire efficiency (stream message)")
    for row in report["efficiency"]:
        print(f"  {row['commands']:>2} commands: {row['command_bytes']:>2} command bytes, {row['wire_bytes']:>2} wire"
              f" bytes: commands/wire {row['command_efficiency']:.3f}, payload/wire {row['payload_efficiency']:.3f}")
    s = report["single_bit_flips"]
    print(f"exhaustive single-bit flips: {s['flips']} flips over {s['frames']} frames: {s['false_accepts']} false"
          f" accepts (rate {s['rate_bound_95']}), next good frame lost {s['next_frame_lost']} times ({s['seconds']} s)")
    r = report["random_faults"]
    print(f"random faults, {r['trials_each']} trials each: 2..8-bit flips {r['multi_bit_false_accepts']} false accepts,"
          f" structural {r['structural_false_accepts']}")
    print("goodput (virtual time, telemetry off; stream capacity 128, rx 1024 B)")
    print("    baud   BER  lat ms  cmds/s  retx  timeouts  exactly-once")
    for g in report["goodput"]:
        print(f"  {g['baud']:>6} {g['byte_error_rate']:>5} {g['latency_ms']:>6.0f} {g['commands_per_s']:>7}"
              f" {g['retransmits']:>5} {g['timeouts']:>9}  {g['exactly_once_in_order']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
