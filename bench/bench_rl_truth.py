"""Where RL can beat the planner: train against the emulator's hidden truth, compare measured times
(issue 10, last result).

For each maze: a value-iteration-network policy is trained on that one maze in the sim with the
step times of the emulator's hidden truth (``firmware_bridge/truth/default.toml``: its motion
model with the per-command overhead of its ``[effects]`` added, i.e. every effect the pivot
profile can excite except battery sag and per-command noise, which the sim cannot express).
Then every program is streamed to the emulator (virtual time, the same truth, ``--runs``
emulator seeds) and the MEASURED route time is reported, mean over the seeds, for:

* ``bfs (nominal)``: the shortest route, planned with the nominal model (``--nominal``);
* ``fastest (nominal)``: the fastest-time planner with the nominal model;
* ``fastest (calibrated)``: the fastest-time planner with the model that
  :func:`planner.timing.calibrate.calibrate` fits from an emulator collection run on ``mazes/open16.txt``
  (as ``micromouse loop`` does);
* ``fastest (truth model)``: the fastest-time planner given the truth model itself (an upper
  reference: no planner has it);
* ``rl (trained on truth)``: the policy's greedy rollout;
* ``rl (nominal, spread S)``: a policy trained without the truth, on the nominal model with
  domain-randomised timing (``timing_spread`` S: accelerations, top speeds and pivot times
  each scaled by a factor drawn from [1 - S, 1 + S] per episode), the other way to get
  robustness to dynamics the nominal model lacks;
* ``rl (nominal, no spread)``: the same without randomisation (the ablation: what the
  policy's own learned costs give with the nominal model's rewards).

    .venv/bin/python bench/bench_rl_truth.py --out bench/results/rl_truth.md

Defaults: the headline maze plus the first three 16x16 contest mazes of
``../shared/mazes/micromouseonline-mazefiles/classic`` in name order that have a route through
their known walls (not chosen by result).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
CLASSIC = ROOT.parent / "shared" / "mazes" / "micromouseonline-mazefiles" / "classic"


def default_mazes() -> list[str]:
    from planner.maze.formats import load_maze
    out = [str(ROOT / "mazes" / "headline.txt")]
    if CLASSIC.is_dir():
        from planner.errors import NoRouteError
        from planner.route.search import bfs
        for p in sorted(CLASSIC.glob("*.txt")):
            maze = load_maze(p)
            if maze.size != (16, 16):
                continue
            try:
                bfs(maze.known())
            except NoRouteError:
                continue  # a file whose known walls close the goal off: nothing to run
            out.append(str(p))
            if len(out) == 4:
                break
    return out


def truth_as_model(truth):
    """The truth's TimingModel with its extra per-command overhead folded in: the step times
    the sim can take from the truth (sag and noise are route-level / random)."""
    return dataclasses.replace(truth.model, overhead_s=truth.model.overhead_s + truth.effects.command_overhead_s,
                               name="emulator-truth-as-model")


def calibrated_model(truth, nominal_name: str, work: Path, seed: int):
    from firmware_bridge.collect import collect, emulator_link
    from planner.timing.calibrate import calibrate, read_runs
    from planner.maze.formats import load_maze
    from planner.timing import load_timing
    area = load_maze(ROOT / "mazes" / "open16.txt")
    nominal = load_timing(nominal_name)
    collection = collect(emulator_link(area, truth, seed=seed), area, nominal, root=work / "telemetry",
                         robot="emulator", run_id=f"collect-seed{seed}", seed=seed)
    return dataclasses.replace(calibrate(read_runs([collection.path]), nominal).model, name="emulator-calibrated")


def measured(maze, program, truth, model, work: Path, seeds: list[int]) -> float:
    from firmware_bridge.collect import emulator_link, stream_logged
    times = []
    for seed in seeds:
        run = stream_logged(emulator_link(maze, truth, seed=seed), program, maze=maze, timing=model,
                            root=work / "telemetry", robot="emulator", run_id=f"r{time.monotonic_ns()}")
        times.append(run.stats.measured_s)
    return statistics.fmean(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mazes", nargs="*")
    parser.add_argument("--nominal", default="stuart", help="the nominal timing preset planned with")
    parser.add_argument("--truth", default="default")
    parser.add_argument("--runs", type=int, default=5, help="emulator seeds per program")
    parser.add_argument("--max-updates", type=int, default=30)
    parser.add_argument("--num-envs", type=int, default=32)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--spread", type=float, default=0.3, help="timing spread of the randomised policy")
    parser.add_argument("--work", default="runs/rl_truth")
    parser.add_argument("--out", default="bench/results/rl_truth.md")
    args = parser.parse_args()

    import torch
    from firmware_bridge.emulator import load_truth
    from planner.maze.formats import load_maze
    from planner.plan import plan
    from planner.rl.evaluate import NetworkAgent, rollout
    from planner.rl.policy import load_policy
    from planner.rl.ppo import Args, train
    from planner.timing.program import time_program
    from planner.timing import dumps_timing, load_timing

    torch.set_num_threads(1)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    truth = load_truth(args.truth)
    truth_model = truth_as_model(truth)
    truth_path = work / "truth-as-model.toml"
    truth_path.write_text(dumps_timing(truth_model), encoding="utf-8")
    fitted = calibrated_model(truth, args.nominal, work, seed=args.seed + 1)
    fitted_path = work / "calibrated.toml"
    fitted_path.write_text(dumps_timing(fitted), encoding="utf-8")
    nominal = load_timing(args.nominal)
    seeds = [100 + i for i in range(args.runs)]
    results = []
    for path in args.mazes or default_mazes():
        maze = load_maze(path).known()
        name = Path(path).name
        entries = []
        for label, planner_name, timing_path, model in (
                ("bfs (nominal)", "bfs", args.nominal, nominal),
                ("fastest (nominal)", "fastest", args.nominal, nominal),
                ("fastest (calibrated)", "fastest", str(fitted_path), fitted),
                ("fastest (truth model)", "fastest", str(truth_path), truth_model)):
            outcome = plan(maze, planner_name, timing=timing_path, profile="pivot")
            entries.append((label, outcome.program, time_program(outcome.program, truth_model).time_s, None))
        for label, timing, spread, suffix in (
                ("rl (trained on truth)", str(truth_path), 0.0, ""),
                ("rl (nominal, no spread)", args.nominal, 0.0, "-nominal"),
                (f"rl (nominal, spread {args.spread:g})", args.nominal, args.spread, f"-spread{args.spread:g}")):
            started = time.monotonic()
            targs = Args(out=str(work / (Path(path).stem + suffix)), seed=args.seed, timing=timing,
                         timing_spread=spread, total_steps=args.max_updates * args.num_envs * 64,
                         num_envs=args.num_envs, num_steps=64, max_steps=256, max_updates=args.max_updates,
                         eval_every=5, tensorboard=False)
            result = train(targs, mazes=[maze])
            minutes = (time.monotonic() - started) / 60
            policy, _ = load_policy(result.checkpoint)
            run = rollout(NetworkAgent(policy), [maze], truth_model, max_steps=256)[0]
            program = run.program if run.success else None
            entries.append((label, program, time_program(program, truth_model).time_s if program else None,
                            minutes))
        rows = []
        for label, program, sim_s, train_min in entries:
            m = measured(maze, program, truth, truth_model, work, seeds) if program else None
            rows.append({"maze": name, "route": label, "sim_truth_s": sim_s, "measured_s": m,
                         "moves": sum(1 for c in program if c.op.is_straight) if program else None,
                         "train_min": train_min})
            print(name, label, sim_s, m, file=sys.stderr, flush=True)
        results.extend(rows)

    lines = [f"# RL trained on the emulator's truth vs the planners (profile pivot, truth {args.truth}, "
             f"nominal {args.nominal})", "",
             f"measured_s: mean over {args.runs} emulator seeds of the streamed route's measured time "
             f"(truth with sag and 2% noise); sim_truth_s: the same program timed by the truth-as-model "
             f"(no sag, no noise). Each RL policy: {args.max_updates} PPO updates x {args.num_envs} envs x 64 steps "
             f"on the one maze, seed {args.seed}.", "",
             "Command: `.venv/bin/python bench/bench_rl_truth.py " + " ".join(sys.argv[1:]) + "`", "",
             "| maze | route | sim truth s | measured s | vs fastest (nominal) | straights | train |",
             "|---|---|---|---|---|---|---|"]
    by_maze: dict[str, float] = {r["maze"]: r["measured_s"] for r in results if r["route"] == "fastest (nominal)"}
    for r in results:
        rel = (f"{100 * (r['measured_s'] / by_maze[r['maze']] - 1):+.2f}%"
               if r["measured_s"] is not None else "failed")
        sim_text = f"{r['sim_truth_s']:.3f}" if r["sim_truth_s"] is not None else "-"
        m_text = f"{r['measured_s']:.3f}" if r["measured_s"] is not None else "-"
        train_text = f"{r['train_min']:.1f} min" if r["train_min"] is not None else ""
        lines.append(f"| {r['maze']} | {r['route']} | {sim_text} | {m_text} | {rel} | {r['moves'] or '-'} "
                     f"| {train_text} |")
    text = "\n".join(lines) + "\n"
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    out.with_suffix(".json").write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
