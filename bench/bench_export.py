"""Benchmark the exported forms of a policy.

* ONNX: onnxruntime latency per decision (one thread) at batch 1 and batch 1024, median of
  ``--repeats`` calls, on recorded states of generated 16x16 mazes;
* lookup tables: entry bytes and file bytes per maze size (6x6 .. 32x32);
* int8: the int8 network's agreement with the float policy over every (cell, heading) of
  ``--mazes`` generated mazes (and of the corpus's contest 16x16 mazes with ``--routes``);
* C: flash (text + rodata, ``gcc -Os``, this host's x86-64; an MCU build differs) and RAM
  (``sizeof(mm_plan_t)`` + ``sizeof(mm_maze_t)`` + the deepest stack frame) of the
  integer-only routine for the policy's maze size;
* ``--routes``: the done-when check over every contest 16x16 maze of ``../shared/mazes``
  (readable, with a route, once per layout): the ONNX graph, the lookup table and the C
  header's replay each against the torch policy's route.

    .venv/bin/python bench/bench_export.py [--policy general|FILE.pt] [--repeats 5] [--routes] [--json]

Without ``--policy`` (and no shipped ``general``) a seeded untrained policy stands in: the
timings and sizes do not depend on the weights; the agreement rate does. Run by hand on a
quiet machine and report medians; not a timed test.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from export.record import contest_mazes, record_states  # noqa: E402
from planner.maze.generate import generate  # noqa: E402


def seeded(size: int, seed: int = 16) -> tuple[Any, Any]:
    from planner.rl import observation
    from planner.rl.policy import MazePolicy, PolicyMeta
    from planner.rl.sim import N_TURNS, action_table
    actions = tuple(c.text for c in action_table(size))
    g = torch.Generator().manual_seed(seed)
    policy = MazePolicy(size, size, len(actions)).eval()
    with torch.no_grad():
        policy.raw_turn_cost.add_(0.3 * torch.randn(N_TURNS, generator=g))
        policy.raw_step_cost.add_(0.3 * torch.randn(len(actions) - N_TURNS, generator=g))
    meta = PolicyMeta(size, size, actions, "classic", "pivot", {"iterations": 64, "grad_iterations": 4},
                      tuple(observation.layout(size, size, len(actions))), reproduce="bench/bench_export.py")
    return policy, meta


def load(name: str | None) -> tuple[Any, Any, str]:
    from planner.rl.policy import load_policy, policy_path
    if name is None and policy_path("general").is_file():
        name = "general"
    if name is None:
        policy, meta = seeded(16)
        return policy, meta, "seeded (untrained)"
    policy, meta = load_policy(name)
    return policy, meta, name


def mazes(size: int, count: int, seed: int) -> list:
    return [generate("braid", size, size, seed=seed + i, contest=True) for i in range(count)]


def onnx_latency(policy: Any, meta: Any, folder: Path, repeats: int) -> dict[str, Any]:
    from export.onnx import export_onnx, load_onnx
    path = folder / "policy.onnx"
    t0 = time.perf_counter()
    export_onnx(policy, meta, path)
    export_s = time.perf_counter() - t0
    graph = load_onnx(path)
    states = record_states(mazes(meta.width, 64, 500), 1024, seed=5)
    out: dict[str, Any] = {"file_bytes": path.stat().st_size, "export_s": round(export_s, 1)}
    for batch in (1, 1024):
        times = []
        for r in range(repeats if batch == 1 else max(2, repeats // 2)):
            rows = states.observations[r:r + 1] if batch == 1 else states.observations
            t = time.perf_counter()
            graph.run(rows)
            times.append((time.perf_counter() - t) / batch)
        out[f"batch{batch}_ms_per_decision"] = round(1000 * statistics.median(times), 3)
    return out


def table_sizes() -> list[dict[str, Any]]:
    from export.table import table_from_policy
    rows = []
    for size in (6, 8, 16, 32):
        policy, meta = seeded(size)
        table = table_from_policy(policy, meta, mazes(size, 1, 700)[0])
        rows.append({"size": f"{size}x{size}", "actions": len(meta.actions), "table_bytes": table.table_bytes,
                     "file_bytes": len(table.to_bytes())})
    return rows


def int8_agreement(policy: Any, meta: Any, maze_list: list) -> dict[str, Any]:
    from export.quantise import agreement, quantise
    int8 = quantise(policy, tuple(meta.actions))
    return agreement(int8, policy, maze_list)


def c_footprint(policy: Any, meta: Any, folder: Path) -> dict[str, Any]:
    from export.c import header
    from export.quantise import quantise
    gcc = shutil.which("gcc")
    if gcc is None:
        return {"error": "gcc not installed"}
    int8 = quantise(policy, tuple(meta.actions))
    (folder / "policy.h").write_text(header(actions=tuple(meta.actions), width=meta.width, height=meta.height,
                                            int8=int8), encoding="ascii")
    (folder / "impl.c").write_text('#define MM_POLICY_IMPLEMENTATION\n#include "policy.h"\n', encoding="ascii")
    (folder / "sizes.c").write_text('#include <stdio.h>\n#include "policy.h"\nint main(void) { printf("%u %u\\n", '
                                    "(unsigned)sizeof(mm_plan_t), (unsigned)sizeof(mm_maze_t)); return 0; }\n",
                                    encoding="ascii")
    subprocess.run([gcc, "-std=c99", "-Os", "-fstack-usage", "-c", "impl.c", "-o", "impl.o"], cwd=folder, check=True)
    size = subprocess.run(["size", "-A", "impl.o"], cwd=folder, capture_output=True, text=True, check=True).stdout
    sections = {line.split()[0]: int(line.split()[1]) for line in size.splitlines()
                if line.startswith(".") and len(line.split()) >= 2 and line.split()[1].isdigit()}
    flash = sum(v for k, v in sections.items() if k.startswith((".text", ".rodata", ".data")))
    stack = max(int(line.split()[-2]) for line in (folder / "impl.su").read_text().splitlines())
    subprocess.run([gcc, "-std=c99", "sizes.c", "-o", "sizes"], cwd=folder, check=True)
    plan, maze = (int(v) for v in subprocess.run(["./sizes"], cwd=folder, capture_output=True, text=True,
                                                  check=True).stdout.split())
    return {"flash_bytes": flash, "ram_plan_bytes": plan, "ram_maze_bytes": maze, "max_stack_bytes": stack,
            "ram_bytes": plan + maze + stack, "sections": sections}


def routes(policy: Any, meta: Any, folder: Path, corpus: Path) -> dict[str, Any]:
    """The done-when check on every contest 16x16 maze."""
    from export.c import header
    from export.onnx import export_onnx, load_onnx
    from export.table import load_table, save_table, table_from_policy, table_program
    from planner.rl.evaluate import NetworkAgent, rollout
    from planner.timing import load_timing
    model = load_timing(meta.timing)
    listed = contest_mazes(corpus)
    known = [m.known() for _, m in listed]
    onnx_path = folder / "routes.onnx"
    export_onnx(policy, meta, onnx_path)
    graph = load_onnx(onnx_path, size=(16, 16), actions=meta.actions)
    torch_runs = rollout(NetworkAgent(policy), known, model)
    gcc = shutil.which("gcc")
    driver = ROOT / "tests" / "c" / "replay_table.c"
    same = {"onnx": 0, "table": 0, "c": 0}
    for i, maze in enumerate(known):
        reference = torch_runs[i]
        if rollout(graph, [maze], model)[0] == reference:
            same["onnx"] += 1
        path = folder / "t.mmlt"
        table_ = table_from_policy(policy, meta, maze)
        save_table(table_, path)
        table = load_table(path, maze=maze, actions=meta.actions)
        if rollout(table, [maze], model)[0] == reference:
            same["table"] += 1
        if gcc is not None:
            (folder / "policy.h").write_text(header(actions=tuple(meta.actions), width=16, height=16, table=table,
                                                    maze=maze), encoding="ascii")
            subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", f"-I{folder}", str(driver), "-o",
                            str(folder / "replay")], check=True)
            printed = subprocess.run([str(folder / "replay")], capture_output=True, text=True,
                                     check=True).stdout.split()
            actions, outcome = table_program(table, maze)
            if printed == [*actions, outcome] and tuple(actions) == tuple(c.text for c in reference.program):
                same["c"] += 1
    return {"mazes": len(known), "torch_success": sum(r.success for r in torch_runs), "same_route": same}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", help="general or a policy .pt file (default: general if shipped, else seeded)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--mazes", type=int, default=50, help="generated 16x16 mazes for the int8 agreement")
    parser.add_argument("--routes", action="store_true", help="the done-when check over the contest mazes")
    parser.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "mazes")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    logging.disable(logging.WARNING)
    policy, meta, name = load(args.policy)
    result: dict[str, Any] = {"policy": name}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        result["onnx"] = onnx_latency(policy, meta, folder, args.repeats)
        result["tables"] = table_sizes()
        result["int8_generated"] = int8_agreement(policy, meta, mazes(meta.width, args.mazes, 900))
        result["c"] = c_footprint(policy, meta, folder)
        if args.routes and args.corpus.is_dir():
            result["int8_contest"] = int8_agreement(policy, meta, [m for _, m in contest_mazes(args.corpus)])
            result["routes"] = routes(policy, meta, folder, args.corpus)
    if args.json:
        print(json.dumps(result, indent=1))
        return
    o = result["onnx"]
    print(f"policy: {name}")
    print(f"onnx: {o['file_bytes']} bytes, export {o['export_s']} s; per decision "
          f"{o['batch1_ms_per_decision']} ms at batch 1, {o['batch1024_ms_per_decision']} ms at batch 1024")
    for row in result["tables"]:
        print(f"table {row['size']}: {row['table_bytes']} bytes of entries, {row['file_bytes']} bytes on file "
              f"({row['actions']} actions)")
    for key in ("int8_generated", "int8_contest"):
        if key in result:
            a = result[key]
            print(f"{key}: {a['agree']}/{a['states']} states agree ({100 * a['rate']:.2f}%)")
    c = result["c"]
    if "error" not in c:
        print(f"C routine: flash {c['flash_bytes']} bytes, RAM {c['ram_bytes']} bytes "
              f"(plan {c['ram_plan_bytes']}, maze {c['ram_maze_bytes']}, stack {c['max_stack_bytes']})")
    if "routes" in result:
        r = result["routes"]
        print(f"routes over {r['mazes']} contest 16x16 mazes (torch reaches the goal on {r['torch_success']}): "
              f"same route as torch: onnx {r['same_route']['onnx']}, table {r['same_route']['table']}, "
              f"C replay {r['same_route']['c']}")


if __name__ == "__main__":
    main()
