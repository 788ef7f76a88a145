"""Benchmark of the UART protocol: throughput, wire efficiency, false accepts, goodput.

    .venv/bin/python bench/bench_protocol.py [--quick] [--json]

* encode / decode throughput (MB/s of wire bytes, median of 5 timed repeats);
* wire efficiency: command bytes and message payload bytes over wire bytes, typical batches;
* false accepts under exhaustive single-bit flips of real, zero-heavy command frames (each
  flipped frame followed by a good one, so the same pass counts next-frame losses), and under
  random 2..8-bit flips and structural faults (truncation, byte drop/insert, lost delimiter,
  spliced frames);
* goodput in commands per second of virtual time over the channel model (protocol/channel.py):
  115200 baud, 1 ms latency, byte error rates 0, 0.1, 1 and 2 % (faulty bytes 60 % bit flips,
  20 % dropped, 20 % inserted), exactly-once checked in every run, with the longest pause and
  link-lost events; and with telemetry on;
* stop latency (p50/p99/max) from ``stop()`` to the MCU acting on it, while streaming, at the
  same error rates.

``--link-only`` runs just the last two (about a minute).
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
from protocol.events import Executed, LinkLost  # noqa: E402
from protocol.host import HostLink  # noqa: E402
from protocol.config import LinkConfig, McuConfig  # noqa: E402
from protocol.mcu import McuLink  # noqa: E402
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
            msg = M.Ack(rng.randint(0, 7), rng.randint(0, 300), rng.randint(0, 300), 0)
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


FAULT_MIX = (0.6, 0.2, 0.2)      # of the faulty bytes: bit flips, dropped bytes, inserted bytes
BAUD, LATENCY = 115200, 0.001
BERS = (0.0, 0.001, 0.01, 0.02)


def _link(ber: float, seed: int, *, telemetry: bool = False) -> tuple[HostLink, McuLink, Simulation]:
    rate = BAUD / 10
    config = LinkConfig(handshake_attempts=None, tx_rate=rate)
    host = HostLink(config)
    mcu = McuLink(config, McuConfig(stream_capacity=128, rx_capacity=1024, telemetry=telemetry, tx_rate=rate))
    sim = Simulation(host, mcu, Line(BAUD, LATENCY, ber, random.Random(seed), FAULT_MIX),
                     Line(BAUD, LATENCY, ber, random.Random(seed + 1), FAULT_MIX), keep_events=False)
    host.connect()
    sim.run_until(30.0, stop_when=lambda s: host.state == "connected")
    return host, mcu, sim


def goodput(ber: float, commands: int, *, telemetry: bool = False, seed: int = 6) -> dict:
    """Stream ``commands`` through the noisy line; exactly-once checked; the longest pause is
    the longest virtual time with no command reported executed."""
    rng = random.Random(5)
    sent = [encode_motion(rng.choice(TYPICAL)) for _ in range(commands)]
    host, mcu, sim = _link(ber, seed, telemetry=telemetry)
    progress: list[float] = []
    link_lost = [0]

    def watch(events, now):
        for e in events:
            if isinstance(e, Executed):
                progress.append(now)
            elif isinstance(e, LinkLost):
                link_lost[0] += 1
    sim.on_events = watch
    host.stream(sent)
    t0 = sim.now
    sim.run_until(t0 + 600, stop_when=lambda s: host.executed >= commands)
    log = [(e.index, e.raw) for e in mcu.log if e.source == "stream"]
    marks = [t0] + progress + [sim.now]
    elapsed = sim.now - t0
    return {"byte_error_rate": ber, "telemetry": telemetry, "commands": commands, "executed": host.executed,
            "exactly_once_in_order": log == list(enumerate(sent)),
            "virtual_s": round(elapsed, 3), "commands_per_s": round(host.executed / elapsed),
            "longest_pause_s": round(max(b - a for a, b in zip(marks, marks[1:])), 3),
            "link_lost": link_lost[0], "retransmits": host.stats["retransmits"],
            "timeouts": host.stats["timeouts"], "naks": host.stats["naks"],
            "telemetry_dropped": mcu.telemetry_dropped}


def stop_latency(ber: float, trials: int, seed: int = 11) -> dict:
    """From ``stop()`` to the MCU acting on it (its handler ran), while a stream is flowing;
    each trial then waits for Stopped and streams again (a new session, with RESUME)."""
    rng = random.Random(seed)
    host, mcu, sim = _link(ber, seed)
    latencies: list[float] = []
    ran: dict[int, bytes] = {}
    for _ in range(trials):
        batch = [encode_motion(rng.choice(TYPICAL)) for _ in range(3000)]
        for index, raw in zip(host.stream(batch), batch):
            ran[index] = raw
        sim.run_until(sim.now + rng.uniform(0.02, 0.2))
        before = mcu.last_stop_id, len(mcu.log)
        host.stop()
        asked = sim.now
        sim.run_until(asked + 30, stop_when=lambda s: mcu.last_stop_id == host._stop_wire
                      and mcu.last_stop_id != before[0])
        latencies.append(sim.now - asked)
        sim.run_until(sim.now + 30, stop_when=lambda s: not host.stop_pending)
    log = [(e.index, e.raw) for e in mcu.log if e.source == "stream"]
    ok = [i for i, _ in log] == list(range(len(log))) and all(ran[i] == raw for i, raw in log)
    latencies.sort()

    def pct(q: float) -> float:
        return round(1000 * latencies[min(len(latencies) - 1, int(q * len(latencies)))], 1)
    return {"byte_error_rate": ber, "trials": trials, "p50_ms": pct(0.5), "p99_ms": pct(0.99),
            "max_ms": round(1000 * latencies[-1], 1), "exactly_once_in_order": ok,
            "executed": host.executed}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="about 30 s instead of several minutes")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--flips", type=int, metavar="N",
                        help="single-bit flips to try (default 10.5 M, 0.3 M with --quick); "
                             "31 M with no false accept bounds the rate below 1e-7 at 95%%")
    parser.add_argument("--link-only", action="store_true", help="only goodput and stop latency")
    args = parser.parse_args(argv)
    q = args.quick
    report: dict = {}
    if not args.link_only:
        report = {"throughput": throughput(q), "efficiency": efficiency()}
        report["single_bit_flips"] = single_bit_flips(args.flips or (300_000 if q else 10_500_000))
        report["random_faults"] = random_faults(20_000 if q else 1_000_000)
    n = 5000 if q else 20000
    report["goodput"] = [goodput(ber, n) for ber in BERS] + [goodput(ber, n, telemetry=True) for ber in (0.0, 0.01)]
    report["stop_latency"] = [stop_latency(ber, 50 if q else 200) for ber in BERS]
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    if not args.link_only:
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
    print(f"goodput ({BAUD} baud, {LATENCY * 1000:.0f} ms latency, faulty bytes {FAULT_MIX[0]:.0%} flips /"
          f" {FAULT_MIX[1]:.0%} drops / {FAULT_MIX[2]:.0%} inserts; virtual time; stream capacity 128, rx 1024 B)")
    clean = report["goodput"][0]["commands_per_s"]
    print("    BER  telemetry  cmds/s  of clean  longest pause s  link lost  retx  timeouts  exactly-once")
    for g in report["goodput"]:
        print(f"  {g['byte_error_rate']:>5} {str(g['telemetry']):>10} {g['commands_per_s']:>7} {g['commands_per_s'] / clean:>9.0%}"
              f" {g['longest_pause_s']:>16} {g['link_lost']:>10} {g['retransmits']:>5} {g['timeouts']:>9}"
              f"  {g['exactly_once_in_order']}")
    print("stop latency, stop() to the MCU acting, while streaming")
    print("    BER  trials  p50 ms  p99 ms  max ms  exactly-once")
    for g in report["stop_latency"]:
        print(f"  {g['byte_error_rate']:>5} {g['trials']:>7} {g['p50_ms']:>7} {g['p99_ms']:>7} {g['max_ms']:>7}"
              f"  {g['exactly_once_in_order']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
