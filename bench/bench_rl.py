"""Benchmark the RL sim and training.

Sim: steps per second of ``BatchSim.step`` plus ``action_mask`` (what a rollout needs per
step; the flat observation is built separately) on 16x16 contest braids at B = 1, 256 and
4096, with random valid actions drawn outside the timed region; the median of ``--repeats``
one-second windows, per wall second and per CPU second of the process (the per-core
figure on a shared machine). Target: at least 1 million steps/s per core at B = 4096 (run with one
thread: OMP/MKL threads do not matter to numpy's elementwise work).

Training: environment steps per second of masked PPO (``planner.rl.ppo.train``) on 200
generated 16x16 mazes, ``--train-steps`` steps, one torch thread.

    .venv/bin/python bench/bench_rl.py [--repeats 5] [--train-steps 40960] [--json]

Not a timed test: run it by hand on a quiet machine and report medians.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.maze.generate import generate  # noqa: E402
from planner.rl.sim import BatchSim, MazePool, action_table, action_times  # noqa: E402
from planner.timing import load_timing  # noqa: E402


def sim_rate(batch: int, pool: MazePool, times: np.ndarray, window_s: float) -> tuple[float, float]:
    """(steps per wall second, steps per CPU second of this process): on a shared machine
    the second is the per-core figure."""
    sim = BatchSim(pool, times, batch, seed=1)
    rng = np.random.default_rng(0)
    noise = rng.random((64, batch, times.shape[0]))
    steps, elapsed, cpu, i = 0, 0.0, 0.0, 0
    while elapsed < window_s:
        t0, c0 = time.perf_counter(), time.process_time()
        mask = sim.action_mask()
        t1, c1 = time.perf_counter(), time.process_time()
        actions = np.argmax(noise[i % 64] * mask, axis=1)  # the agent: not timed
        t2, c2 = time.perf_counter(), time.process_time()
        sim.step(actions)
        t3, c3 = time.perf_counter(), time.process_time()
        elapsed += (t1 - t0) + (t3 - t2)
        cpu += (c1 - c0) + (c3 - c2)
        steps += batch
        i += 1
    return steps / elapsed, steps / max(cpu, 1e-9)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--window", type=float, default=1.0, help="seconds per measurement")
    parser.add_argument("--train-steps", type=int, default=40960)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    model = load_timing("classic")
    pool = MazePool.of([generate("braid", 16, 16, seed=i, contest=True) for i in range(64)])
    times = action_times(action_table(16), model)
    results: dict[str, float] = {}
    for batch in (1, 256, 4096):
        rates = [sim_rate(batch, pool, times, args.window) for _ in range(args.repeats)]
        results[f"sim_steps_per_s_B{batch}"] = statistics.median(r[0] for r in rates)
        results[f"sim_steps_per_cpu_s_B{batch}"] = statistics.median(r[1] for r in rates)

    from planner.rl.ppo import Args, train
    with tempfile.TemporaryDirectory() as out:
        t0, c0 = time.perf_counter(), time.process_time()
        result = train(Args(out=out, maze_set="braid@16x16*100+partial-braid:0.5@16x16*100",
                            disagree_share=0.0, eval_set="braid@16x16*10", total_steps=args.train_steps,
                            eval_every=10 ** 9, tensorboard=False))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    results["train_steps_per_s"] = result.metrics["steps_per_s"]
    results["train_steps_per_cpu_s"] = args.train_steps / cpu
    results["train_wall_s"] = wall
    if args.json:
        print(json.dumps(results, indent=1))
    else:
        for key, value in results.items():
            print(f"{key:28s} {value:14,.0f}")


if __name__ == "__main__":
    main()
