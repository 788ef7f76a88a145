"""Train-on-class / test-on-class table for the RL policy (issue 10, item 2).

Rows: the maze class a value-iteration-network policy was trained on (one fresh policy per
class, same seed, same budget), plus reference rows that need no training: a random valid
action, the BFS-greedy floor, the shipped ``general`` policy (trained on a mix) and the
oracle (exact value iteration: the planner's answer, an upper reference). Columns: the class
tested on, held-apart mazes drawn with other seeds. Cell: success rate / median time ratio
to the fastest-time planner over the successes (``-`` when none succeeded).

Classes (:mod:`planner.rl.mazesets` spec kinds, 16x16, contest rules): ``perfect``,
``braid``, ``partial-braid:0.5``, ``labyrinth`` and ``contest-like`` = ``open:0.2`` (a braid
with a fifth of its inner walls knocked out: long straights and open areas). Training sets
are the class as generated (``disagree_share`` 0: the class itself, not its time/distance
disagreeing share). Timing ``classic``, profile ``pivot``.

    .venv/bin/python bench/bench_rl_classes.py --train-mazes 200 --test-mazes 30 \\
        --max-updates 12 --out bench/results/rl_classes.md

The budget (updates x envs x steps per update) is printed in the result; the numbers are
small-budget numbers on a shared 2-core machine, not converged ones.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CLASSES = {"perfect": "perfect", "braid": "braid", "partial-braid": "partial-braid:0.5",
           "labyrinth": "labyrinth", "contest-like": "open:0.2"}


def contest_mazes(count: int) -> list:
    """The first ``count`` 16x16 contest mazes (name order) with a route through their known walls."""
    from planner.errors import NoRouteError
    from planner.maze.formats import load_maze
    from planner.route.search import bfs
    folder = ROOT.parent / "shared" / "mazes" / "micromouseonline-mazefiles" / "classic"
    out = []
    for path in sorted(folder.glob("*.txt")):
        maze = load_maze(path).known()
        if maze.size != (16, 16):
            continue
        try:
            bfs(maze)
        except NoRouteError:
            continue
        out.append(maze)
        if len(out) == count:
            break
    return out


def cell_text(summary: dict) -> str:
    rate = summary["success_rate"]
    ratio = summary["median_ratio_fastest"]
    return f"{100 * rate:.0f}% / {ratio:.3f}" if ratio is not None else f"{100 * rate:.0f}% / -"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=16)
    parser.add_argument("--train-mazes", type=int, default=200)
    parser.add_argument("--test-mazes", type=int, default=30)
    parser.add_argument("--max-updates", type=int, default=12)
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--num-steps", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--classes", default=",".join(CLASSES))
    parser.add_argument("--runs", default="runs/rl_classes", help="folder for the per-class checkpoints")
    parser.add_argument("--out", default="bench/results/rl_classes.md")
    parser.add_argument("--contest", type=int, default=0, metavar="N",
                        help="add a column: the first N 16x16 contest mazes of ../shared/mazes (classic) "
                             "that have a route")
    parser.add_argument("--reuse", action="store_true",
                        help="load the per-class checkpoints of an earlier run from --runs instead of training")
    args = parser.parse_args()

    import torch
    from planner.rl.evaluate import (BfsGreedyAgent, NetworkAgent, OracleAgent, RandomAgent, evaluate_agent,
                                     reference_times)
    from planner.rl.mazesets import generate_set
    from planner.rl.policy import load_policy
    from planner.rl.ppo import Args, train
    from planner.timing import load_timing

    torch.set_num_threads(1)
    model = load_timing("classic")
    n = args.size
    classes = [c for c in args.classes.split(",") if c]
    tests = {c: generate_set(f"{CLASSES[c]}@{n}x{n}*{args.test_mazes}", seed=5_000_000 + 100_000 * i)
             for i, c in enumerate(classes)}
    if args.contest and n == 16:
        tests["contest (corpus)"] = contest_mazes(args.contest)
    refs = {c: [reference_times(m, model) for m in ms] for c, ms in tests.items()}
    columns = list(tests)

    def row_of(make_agent) -> dict[str, dict]:
        out = {}
        for c in columns:
            names = [f"{c}{i}" for i in range(len(tests[c]))]
            out[c] = evaluate_agent(make_agent(), tests[c], names, model, max_steps=256,
                                    references=refs[c])["summary"]
        return out

    rows: list[tuple[str, dict[str, dict], str]] = []
    rows.append(("random valid action", row_of(lambda: RandomAgent(seed=args.seed)), "-"))
    rows.append(("BFS-greedy (floor)", row_of(BfsGreedyAgent), "-"))
    budget = args.max_updates * args.num_envs * args.num_steps
    previous = {}
    if args.reuse and Path(args.out).with_suffix(".json").is_file():
        previous = json.loads(Path(args.out).with_suffix(".json").read_text(encoding="utf-8"))
    for i, c in enumerate(classes):
        name = f"VIN trained on {c}"
        if args.reuse:
            policy, _ = load_policy(f"{args.runs}/{c}/policy.pt")
            rows.append((name, row_of(lambda: NetworkAgent(policy)), previous.get(name, {}).get("train_wall", "?")))
            continue
        started = time.monotonic()
        targs = Args(out=f"{args.runs}/{c}", seed=args.seed, maze_set=f"{CLASSES[c]}@{n}x{n}*{args.train_mazes}",
                     eval_set=f"{CLASSES[c]}@{n}x{n}*10", eval_seed=9_000_000 + i, disagree_share=0.0,
                     total_steps=budget, num_envs=args.num_envs, num_steps=args.num_steps,
                     max_updates=args.max_updates, eval_every=max(1, args.max_updates // 3),
                     tensorboard=False)
        result = train(targs)
        minutes = (time.monotonic() - started) / 60
        policy, _ = load_policy(result.checkpoint)
        rows.append((name, row_of(lambda: NetworkAgent(policy)),
                     f"{minutes:.1f} min"))
        print(f"trained on {c}: {minutes:.1f} min", file=sys.stderr, flush=True)
    if n == 16:
        general, _ = load_policy("general")
        rows.append(("shipped general (mixed set)", row_of(lambda: NetworkAgent(general)), "(30 min, shipped)"))
    rows.append(("oracle (planner's answer, upper ref.)", row_of(lambda: OracleAgent(model)), "-"))

    lines = [f"# Train-on-class / test-on-class ({n}x{n}, timing classic, profile pivot)", "",
             f"Cell: success rate / median time ratio to the fastest-time planner (successes only). "
             f"Test: {args.test_mazes} held-apart mazes per class. Training per class: "
             f"{args.train_mazes} mazes, {args.max_updates} PPO updates x {args.num_envs} envs x "
             f"{args.num_steps} steps = {budget:,} env steps, seed {args.seed}, one torch thread, "
             f"on a shared 2-core machine.", "",
             "Command: `.venv/bin/python bench/bench_rl_classes.py " + " ".join(a for a in sys.argv[1:] if a != "--reuse") + "`", "",
             "| trained on \\ tested on | " + " | ".join(columns) + " | train wall |",
             "|---|" + "---|" * len(columns) + "---|"]
    for name, cells, wall in rows:
        lines.append(f"| {name} | " + " | ".join(cell_text(cells[c]) for c in columns) + f" | {wall} |")
    text = "\n".join(lines) + "\n"
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    out.with_suffix(".json").write_text(json.dumps({name: {"cells": cells, "train_wall": wall}
                                                    for name, cells, wall in rows}, indent=1, default=str) + "\n",
                                        encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
