"""Benchmark of the bridge: streaming over a real pty, and a long fault run.

    .venv/bin/python bench/bench_bridge.py [--quick] [--json]

1. Commands per second streamed over a pty (``micromouse emulate --pty`` in its own process,
   real time) at 115200 and 921600 baud, with and without 1% byte errors, telemetry on and off,
   as a fraction of the line rate (command bytes per second over baud / 10). The emulated
   motions take 1 microsecond, so the line and the protocol are what is measured. Median of
   3 runs.
2. A 100,000-command stream (``--quick``: 20,000) through the in-process emulator in virtual
   time under 1% byte errors (flips, drops, duplicates, garbage) and random resets (mean 3 s):
   lost, duplicated and reordered commands (all must be 0) and goodput in commands per second
   of virtual time.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from export.program import Program  # noqa: E402
from firmware_bridge.links import open_link  # noqa: E402
from firmware_bridge.session import Session  # noqa: E402

MAZE = ROOT / "mazes" / "headline.txt"
INSTANT = ROOT / "firmware_bridge" / "truth" / "fast.toml"


def instant_truth(folder: Path) -> Path:
    """The fast truth with every time 1 microsecond: the mouse never holds the stream up."""
    text = INSTANT.read_text()
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        if key in ("time90_s", "time180_s", "time_s", "overhead_s", "command_overhead_s"):
            line = f"{key} = 0.000001"
        if key in ("noise", "sag_per_minute", "turn_entry_gain", "pivot_entry_s_per_mps"):
            line = f"{key} = 0.0"
        lines.append(line)
    path = folder / "instant.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def pivots(count: int) -> Program:
    pattern = ["L", "R", "U", "R", "L", "U"]
    return Program.from_text(" ".join(pattern[i % len(pattern)] for i in range(count)))


def pty_rate(baud: int, faults: float, telemetry: bool, count: int, truth: Path) -> dict[str, float]:
    argv = [sys.executable, "-m", "micromouse", "emulate", str(MAZE), "--pty", "--json", "--baud", str(baud),
            "--truth", str(truth), "--faults", str(faults), "--seed", "3"]
    if not telemetry:
        argv.append("--no-telemetry")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    server = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    try:
        port = json.loads(server.stdout.readline())["port"]  # type: ignore[union-attr]
        link = open_link(port, baud=baud)
        session = Session(link)
        session.connect()
        program = pivots(count)
        start = time.monotonic()
        stats = session.stream(program)
        elapsed = time.monotonic() - start
        link.close()
    finally:
        server.terminate()
        server.wait(timeout=10)
    rate = count / elapsed
    return {"commands_per_s": rate, "line_fraction": rate * 1.0 / (baud / 10.0),
            "retransmits": stats.retransmits, "elapsed_s": elapsed}


def fault_run(count: int) -> dict[str, float]:
    link = open_link(f"emu://?maze={MAZE}&truth={INSTANT}&speed=0&faults=0.01&resets=3&seed=17")
    program = pivots(count)
    session = Session(link)
    wall = time.monotonic()
    stats = session.stream(program)
    wall = time.monotonic() - wall
    ran = [(r.index, r.raw) for r in link.emulator.executed_log if r.source == "stream"]
    expected = list(enumerate(program.opcode_chunks()))
    seen: dict[int, int] = {}
    for index, _ in ran:
        seen[index] = seen.get(index, 0) + 1
    lost = sum(1 for i in range(count) if i not in seen)
    duplicated = sum(n - 1 for n in seen.values() if n > 1)
    indices = [i for i, _ in ran]
    reordered = sum(1 for a, b in zip(indices, indices[1:]) if b <= a)
    wrong = sum(1 for got, want in zip(ran, expected) if got != want)
    return {"commands": count, "lost": lost, "duplicated": duplicated, "reordered": reordered,
            "wrong_bytes": wrong, "resets": link.emulator.resets, "retransmits": stats.retransmits,
            "crc_errors": stats.crc_errors, "virtual_s": stats.elapsed_s,
            "goodput_commands_per_virtual_s": count / stats.elapsed_s, "wall_s": wall}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer commands, one repeat")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    repeats = 1 if args.quick else 3
    results: dict[str, object] = {"pty": []}
    with tempfile.TemporaryDirectory() as folder:
        truth = instant_truth(Path(folder))
        for baud in (115200, 921600):
            for telemetry in (False, True):
                for faults in (0.0, 0.01):
                    count = (3000 if args.quick else 10000) if not telemetry else (1000 if args.quick else 3000)
                    runs = [pty_rate(baud, faults, telemetry, count, truth) for _ in range(repeats)]
                    row = {"baud": baud, "telemetry": telemetry, "faults": faults, "commands": count,
                           **{k: statistics.median(r[k] for r in runs) for k in runs[0]}}
                    results["pty"].append(row)  # type: ignore[attr-defined]
                    if not args.json:
                        print(f"pty {baud:>6} baud telemetry={'on ' if telemetry else 'off'} faults={faults:<5} "
                              f"{row['commands_per_s']:8.0f} commands/s = {row['line_fraction']:6.1%} of the line "
                              f"({row['retransmits']:.0f} retransmits)")
    results["fault_run"] = fault_run(20_000 if args.quick else 100_000)
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        f = results["fault_run"]
        print(f"fault run: {f['commands']} commands, 1% byte errors, {f['resets']} resets: lost {f['lost']}, "  # type: ignore[index]
              f"duplicated {f['duplicated']}, reordered {f['reordered']}, wrong {f['wrong_bytes']}; "  # type: ignore[index]
              f"goodput {f['goodput_commands_per_virtual_s']:.0f} commands/s of virtual time "  # type: ignore[index]
              f"({f['virtual_s']:.1f} s virtual, {f['wall_s']:.1f} s wall)")  # type: ignore[index]
    return 0


if __name__ == "__main__":
    sys.exit(main())
