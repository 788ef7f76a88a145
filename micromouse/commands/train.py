"""micromouse train: train a masked-PPO maze policy (needs the rl extra).

With MAZE files it trains on those (the seed's setting: one explored contest maze);
otherwise on a generated set (--maze-set) with a curriculum, evaluating on a held-apart
generated set (--eval-set) or on --eval-maze files. Writes into --out: the best
policy (policy.pt + policy.json), the last one, the optimizer state for
--resume, log.csv, metrics.json, curve.png (success, time ratio, entropy,
value loss against steps) and TensorBoard scalars when tensorboard is installed. Every
training option is a flag below (defaults: planner.rl.ppo.Args).

Ctrl-C stops the run and keeps it: the weights as they are go to last.pt (with the optimizer
state, so --resume OUT goes on from there) and metrics.json says interrupted: true; the exit
status is 130.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from typing import TYPE_CHECKING

from micromouse.exit_codes import EXIT_OK
from micromouse.options import (add_json_argument, add_number_argument, add_profile_argument,
                                add_timing_argument, integer, number, plain)

if TYPE_CHECKING:
    from planner.rl.ppo import TrainResult

_SHARED = {"timing", "profile", "reproduce", "tensorboard"}

_HELP = {
    "out": "folder for checkpoints, log.csv, metrics.json, curve.png",
    "seed": "seed of the maze set, the sim and torch",
    "maze_set": "generated training set: kind[:fraction]@WxH*count parts joined by +",
    "disagree_share": "share of each part redrawn until the fastest route beats the BFS route",
    "eval_set": "generated held-apart evaluation set (same syntax as --maze-set)",
    "eval_seed": "first seed of the evaluation set",
    "curriculum": "sample the easiest mazes first, widening to the whole set",
    "timing_spread": "domain randomisation: scale accelerations, speeds, pivot times by 1 +- this",
    "total_steps": "environment steps to train for",
    "num_envs": "mazes stepped together", "num_steps": "steps per env per rollout",
    "max_steps": "commands before an episode is truncated",
    "learning_rate": "Adam learning rate", "gamma": "discount", "gae_lambda": "GAE lambda",
    "update_epochs": "passes over each rollout", "minibatch_mazes": "mazes per minibatch",
    "clip_coef": "PPO clip range", "ent_coef": "entropy bonus (over valid actions)",
    "vf_coef": "value loss weight", "max_grad_norm": "gradient norm clip",
    "architecture": "policy network: vin (value-iteration network) or mlp (the seed's design: an MLP "
                    "over cell, heading, feasibility, lookahead and the flat wall map)",
    "hidden": "units per hidden layer of the mlp architecture",
    "num_minibatches": "minibatches per epoch of the mlp architecture's update",
    "iterations": "value-iteration backups in the network",
    "grad_iterations": "backups the gradient flows through",
    "goal_reward": "reward on reaching the goal", "time_weight": "reward per second: minus this",
    "turn_cost": "penalty per pivot", "progress_weight": "reward per BFS cell gained (at most 2)",
    "stall": "penalty for a pivot right after a pivot",
    "wrong_way": "penalty for ending farther from the goal",
    "eval_every": "updates between evaluations and checkpoints",
    "patience": "stop after this many evaluations without improvement (0: never)",
    "threads": "torch threads", "resume": "folder of a run to continue",
    "max_minutes": "stop after this much wall time (0: no limit)",
    "max_updates": "stop after this many updates, keeping the schedule of --total-steps",
}


#: the range of every numeric training option (a value outside is refused before training)
_RANGES = {
    "seed": integer(0), "eval_seed": integer(0), "disagree_share": number(0, 1),
    "timing_spread": number(0, 0.9), "total_steps": integer(1), "num_envs": integer(1, 65536),
    "num_steps": integer(1, 65536), "max_steps": integer(1, 1_000_000),
    "learning_rate": number(1e-9, 10), "gamma": number(0, 1), "gae_lambda": number(0, 1),
    "update_epochs": integer(1, 1000), "minibatch_mazes": integer(1, 65536),
    "clip_coef": number(0, 10), "ent_coef": number(0, 10), "vf_coef": number(0, 100),
    "max_grad_norm": number(0, 1e6), "hidden": integer(1, 65536),
    "num_minibatches": integer(1, 65536), "iterations": integer(1, 10_000),
    "grad_iterations": integer(1, 10_000), "goal_reward": number(-1e6, 1e6),
    "time_weight": number(0, 1e6), "turn_cost": number(0, 1e6), "progress_weight": number(0, 1e6),
    "stall": number(0, 1e6), "wrong_way": number(0, 1e6), "eval_every": integer(1, 1_000_000),
    "patience": integer(0), "threads": integer(1, 256), "max_minutes": number(0),
    "max_updates": integer(0),
}


def _ppo_fields() -> list[dataclasses.Field]:
    # planner.rl.ppo imports torch only inside train(): its Args is light.
    from planner.rl.ppo import Args
    return [f for f in dataclasses.fields(Args) if f.name not in _SHARED]


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("train", help="train a maze policy with masked PPO (rl extra)",
                            description=plain(__doc__))
    parser.add_argument("mazes", metavar="MAZE", nargs="*",
                        help="train on these maze files instead of a generated set")
    parser.add_argument("--eval-maze", metavar="MAZE", action="append", default=[],
                        help="evaluate on this maze file (repeatable) instead of --eval-set")
    add_timing_argument(parser, default="classic", purpose="the sim's timing and the reward")
    add_profile_argument(parser, default="pivot", purpose="only pivot is supported by the sim")
    parser.add_argument("--no-tensorboard", action="store_true", help="do not write TensorBoard scalars")
    for f in _ppo_fields():
        flag = "--" + f.name.replace("_", "-")
        kind = type(f.default)
        if kind is bool:
            parser.add_argument(flag, type=_boolean, default=f.default, metavar="BOOL",
                                help=f"{_HELP.get(f.name, f.name)}: true or false (default: {f.default})")
        elif kind in (int, float):
            add_number_argument(parser, flag, kind=_RANGES[f.name], default=f.default,
                                metavar="N" if kind is int else "X", help=_HELP.get(f.name, f.name))
        else:
            choices = ("vin", "mlp") if f.name == "architecture" else None
            parser.add_argument(flag, default=f.default, metavar="TEXT", choices=choices,
                                help=f"{_HELP.get(f.name, f.name)} (default: {f.default!r})")
    add_json_argument(parser)
    parser.set_defaults(func=run)


_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def _boolean(text: str) -> bool:
    """An argparse ``type`` for a yes/no option: ``--curriculum maybe`` is refused in one line
    rather than read as false."""
    word = text.strip().lower()
    if word in _TRUE:
        return True
    if word in _FALSE:
        return False
    raise argparse.ArgumentTypeError(f"{text!r} is not true or false (say true, false, yes, no, 1 or 0)")


def _reproduce(args: argparse.Namespace) -> str:
    """The command line that repeats this training: every option that differs from its default."""
    import shlex
    from planner.rl.ppo import Args
    defaults = Args()
    words = ["micromouse", "train", *args.mazes]
    for path in args.eval_maze:
        words += ["--eval-maze", path]
    if args.timing != "classic":
        words += ["--timing", args.timing]
    if args.no_tensorboard:
        words.append("--no-tensorboard")
    for f in _ppo_fields():
        value = getattr(args, f.name)
        if value != getattr(defaults, f.name):
            words += ["--" + f.name.replace("_", "-"), str(value)]
    return " ".join(shlex.quote(w) for w in words)


def _check_early(args: argparse.Namespace) -> None:
    """Refuse what would fail later, before the minutes of generating sets and loading torch:
    an --out folder that cannot be made, a bad --maze-set or --eval-set, a --resume folder
    that is not a run's."""
    from micromouse.output import output_folder
    from planner.rl.mazesets import MazeSetSpecError, check_spec
    from planner.rl.ppo import resume_files

    if args.profile != "pivot":
        from planner.errors import PlanOptionError
        raise PlanOptionError(f"--profile {args.profile}: the RL sim runs the pivot profile only "
                              "(every command from rest to rest; docs/rl.md)")
    output_folder(args.out)
    for flag, spec in (("--maze-set", args.maze_set), ("--eval-set", args.eval_set)):
        try:
            check_spec(spec)
        except MazeSetSpecError as error:
            where = f"part {error.part!r}: " if error.part not in (None, spec.strip()) else ""
            raise MazeSetSpecError(f"{flag} {spec!r}: {where}{error.reason}") from None
    if args.resume:
        resume_files(args.resume)


def _check_sizes(mazes: list, paths: list[str], eval_mazes: list, eval_paths: list[str], args: argparse.Namespace) -> None:
    """One maze size for the whole run (the sim and the network hold one size)."""
    from planner.rl.mazesets import MazeSetSpecError, parse_spec

    if mazes:
        size, about = mazes[0].size, paths[0]
    else:
        part = parse_spec(args.maze_set)[0]
        size, about = (part.width, part.height), f"--maze-set {args.maze_set!r}"
    if not eval_mazes and not mazes:  # evaluated on the generated --eval-set
        part = parse_spec(args.eval_set)[0]
        if (part.width, part.height) != size:
            raise MazeSetSpecError(f"--eval-set {args.eval_set!r} is {part.width}x{part.height}, but {about} is "
                                   f"{size[0]}x{size[1]}: a run trains and evaluates on mazes of one size "
                                   "(give an --eval-set of that size)")
    for maze, path in [*zip(mazes, paths), *zip(eval_mazes, eval_paths)]:
        if maze.size != size:
            raise MazeSetSpecError(f"{path} is {maze.width}x{maze.height}, but {about} is {size[0]}x{size[1]}: "
                                   "a run trains and evaluates on mazes of one size", path=path)


def _check_routes(mazes: list, paths: list[str]) -> None:
    """A training maze must have a route: on one without, every episode times out and
    nothing is learnt (an evaluation maze without one is reported as no_route instead)."""
    from planner.errors import NoRouteError
    from planner.route.search import bfs

    for maze, path in zip(mazes, paths):
        try:
            bfs(maze)
        except NoRouteError:
            raise NoRouteError("no route from the start to the goal through its known walls: "
                               "nothing to train on", path=path) from None


def run(args: argparse.Namespace) -> int:
    from micromouse.inputs import load_maze
    from micromouse.output import print_json
    from planner.rl.ppo import Args, TrainingInterrupted, train

    _check_early(args)
    values = {f.name: getattr(args, f.name) for f in _ppo_fields()}
    config = Args(**values, timing=args.timing, profile=args.profile,
                  tensorboard=not args.no_tensorboard, reproduce=_reproduce(args))
    mazes = [load_maze(p).known() for p in args.mazes]
    eval_mazes = [load_maze(p).known() for p in args.eval_maze]
    _check_sizes(mazes, args.mazes, eval_mazes, args.eval_maze, args)
    _check_routes(mazes, args.mazes)
    tty = sys.stderr.isatty()

    def show(row: dict) -> None:
        done = min(1.0, row["step"] / max(row["total_steps"], 1))
        bar = "#" * int(30 * done) + "." * (30 - int(30 * done))
        text = (f"train [{bar}] {row['step']}/{row['total_steps']} steps, eval success "
                f"{_pct(row['eval_success_rate'])}, mean time {_num(row['eval_mean_time_s'])} s, "
                f"ratio to fastest {_num(row['eval_median_ratio_fastest'])}")
        sys.stderr.write(("\r" + text) if tty else (text + "\n"))
        sys.stderr.flush()

    try:
        result = train(config, mazes=mazes or None, eval_mazes=eval_mazes or None,
                       on_progress=None if args.json else show)
    except TrainingInterrupted as stop:
        return _interrupted(args, stop.result, tty)
    if tty and not args.json:
        sys.stderr.write("\n")
    curve = _curve(result.history, config.out)
    if args.json:
        print_json({"policy": result.checkpoint, "curve": curve, "metrics": result.metrics})
    else:
        from pathlib import Path

        m = result.metrics
        print(f"steps: {m.get('step', 0)}, {m.get('steps_per_s', 0):.0f} steps/s, "
              f"{m.get('minutes', 0):.1f} min")
        print(f"last eval: success {_pct(m.get('eval_success_rate'))}, median ratio to fastest "
              f"{_num(m.get('eval_median_ratio_fastest'))}, gap closed {_pct(m.get('eval_gap_closed'))}")
        # every writer says `wrote PATH`, as the interrupted run below does
        if result.checkpoint:
            print(f"wrote {result.checkpoint} (the best policy, by evaluation)")
        print(f"wrote {Path(args.out) / 'metrics.json'}")
        if curve:
            print(f"wrote {curve} (the learning curve)")
    return EXIT_OK


def _pct(value: float | None) -> str:
    """A share as a percentage with one decimal (``-`` when there is none)."""
    return "-" if value is None or value != value else f"{100 * value:.1f}%"


def _num(value: float | None) -> str:
    """A ratio to three decimals (``-`` when there is none)."""
    return "-" if value is None or value != value else f"{value:.3f}"


def _interrupted(args: argparse.Namespace, result: "TrainResult", tty: bool) -> int:
    """Ctrl-C: say where the run's last checkpoint and metrics are; exit status 130."""
    from micromouse.exit_codes import EXIT_INTERRUPTED
    from micromouse.output import print_json
    from pathlib import Path

    if tty and not args.json:
        sys.stderr.write("\n")
    m = result.metrics
    print(f"micromouse: interrupted after {m.get('step', 0)} of {args.total_steps} steps", file=sys.stderr)
    if args.json:
        print_json({"policy": result.checkpoint or None, "curve": None, "metrics": m})
        return EXIT_INTERRUPTED
    metrics = Path(args.out) / "metrics.json"
    if result.last_checkpoint:
        print(f"wrote {result.last_checkpoint} (the last checkpoint: --resume {args.out} goes on from it)")
    else:
        print("no checkpoint yet: interrupted before the first update")
    print(f"wrote {metrics}")
    if result.checkpoint:
        print(f"best policy: {result.checkpoint}")
    return EXIT_INTERRUPTED


def _curve(history: list[dict], out: str) -> str:
    """The learning-curve PNG (success, time ratio, entropy, value loss against steps)."""
    if not history:
        return ""
    from pathlib import Path

    from micromouse.render import write_curve_png

    path = Path(out) / "curve.png"
    write_curve_png(history, path)
    return str(path)
