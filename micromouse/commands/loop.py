"""``micromouse loop``: the closed loop on the bundled maze, no hardware needed.

Plan the shortest (bfs) and the fastest route with a nominal timing model, stream both to the
emulator (whose hidden true motion model differs: --truth), log their telemetry, drive the
calibration run plan in an open area, fit the timing model to it, re-plan with the fitted
model and stream again. Prints predicted against measured route times before and after
calibration (the first routes are the fit's hold-out: not used in it), the fitted parameters
against the emulator's truth, and writes pictures: the calibration fit, the route times and
the routes on the maze. Everything lands under --out (default out/loop/).

With --rl, a value-iteration-network policy is also trained on the maze in the RL sim with
the fitted model's step times (a fresh per-maze policy: the shipped general one is for
16x16 mazes only), and its greedy route is streamed like the others, with the calibrated
fastest route's emulator seed (so that the same program measures the same): one more row,
stage calibrated, planner rl.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from micromouse.options import (add_json_argument, add_number_argument, add_profile_argument,
                                add_timing_argument, integer, plain)

BUNDLED_MAZE = Path(__file__).resolve().parents[2] / "mazes" / "headline.txt"
OPEN_AREA = Path(__file__).resolve().parents[2] / "mazes" / "open16.txt"


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("loop", help="plan, run on the emulator, calibrate, re-plan, run again",
                            description=plain(__doc__))
    parser.add_argument("--maze", default=None, metavar="FILE",
                        help="maze the routes are run in (default: the bundled headline maze)")
    add_timing_argument(parser, default="stuart", purpose="the nominal model planned with first")
    add_profile_argument(parser, default="pivot", purpose="every route is run with it")
    parser.add_argument("--truth", metavar="FILE", default="default",
                        help="the emulator's hidden true motion model: default, or a truth TOML "
                             "(firmware_bridge/truth/*.toml; not fast, whose millisecond commands "
                             "the telemetry cannot time) (default: default)")
    parser.add_argument("--area", metavar="FILE", default=None,
                        help="open area for the calibration run (default: mazes/open16.txt)")
    add_number_argument(parser, "--repeats", kind=integer(1, 100), default=1, metavar="N",
                        help="rounds of the calibration run plan")
    add_number_argument(parser, "--seed", kind=integer(0), default=1, metavar="N",
                        help="seeds the emulator's noise and the trial order")
    parser.add_argument("--out", metavar="DIR", default="out/loop",
                        help="folder for telemetry, the fitted model and pictures (default: out/loop)")
    parser.add_argument("--rl", action="store_true",
                        help="also train an RL policy on the maze with the fitted model and run its route")
    add_number_argument(parser, "--rl-updates", kind=integer(1, 100_000), default=20, metavar="N",
                        help="PPO updates of the --rl training (20 take well under a minute)")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def _shown(path: str | Path) -> str:
    import os

    relative = os.path.relpath(path)
    return str(path) if relative.startswith("..") else relative


def truth_parameters(truth: Any) -> dict[str, float]:
    """The emulator truth in calibration's parameter names (the two overheads add up)."""
    from planner.timing.calibrate import ContextEffects, base_value, parameter_names

    fx = truth.effects
    effects = ContextEffects(fx.turn_entry_gain, fx.pivot_entry_s_per_mps, fx.sag_per_minute)
    values = {name: base_value(truth.model, effects, name) for name in parameter_names(truth.model)}
    values["overhead_s"] = truth.model.overhead_s + fx.command_overhead_s
    return values


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from firmware_bridge.collect import collect, emulator_link, stream_logged
    from firmware_bridge.emulator import load_truth
    from micromouse.calibration_plot import write_calibration_png, write_loop_png
    from micromouse.commands.calibrate import report_lines
    from micromouse.inputs import about_maze, read_maze
    from micromouse.output import print_json, progress, write_failed
    from micromouse.render import write_png
    from micromouse.render_route import outcome_line
    from planner.timing.calibrate import CalibrationError, calibrate, calibrated_description, effects_comment, read_runs
    from planner.commands import format_program
    from planner.maze.formats import load_maze
    from planner.plan import plan
    from planner.timing import dumps_timing, load_timing

    from micromouse.commands.demo import shown_path
    from micromouse.output import output_folder

    args.maze = shown_path(args.maze, BUNDLED_MAZE)
    args.area = shown_path(args.area, OPEN_AREA)
    truth = load_truth(args.truth)
    if truth.model.pivot90_s < 0.02:   # telemetry counts 1 ms ticks: such commands measure 0 or 1 ms
        from firmware_bridge.errors import TruthError

        raise TruthError(f"{truth.path}: a quarter turn takes {truth.model.pivot90_s * 1000:g} ms under this "
                         "truth, too fast for the telemetry's 1 ms clock to calibrate (the fast truth is for "
                         "tests): use default or a truth with realistic times", path=str(truth.path))
    out = output_folder(args.out)
    maze = read_maze(args.maze).maze
    area = load_maze(args.area)
    nominal = load_timing(args.timing)
    telemetry = out / "timing_data"
    robot = "emulator"
    rows: list[dict[str, Any]] = []
    seed = args.seed

    def fresh(run_id: str) -> str:
        """A run id whose log this loop owns: an earlier loop's file of that name is replaced."""
        from planner.timing.telemetry import telemetry_path

        telemetry_path(telemetry, robot, run_id).unlink(missing_ok=True)
        return run_id

    def run_routes(stage: str, model: Any, timing_name: str) -> list[Any]:
        nonlocal seed
        logged = []
        with about_maze(args.maze):
            outcomes = [plan(maze, planner, timing=timing_name, profile=args.profile)
                        for planner in ("bfs", "fastest")]
        for outcome in outcomes:
            seed += 1
            link = emulator_link(maze, truth, seed=seed, label=_shown(args.maze))
            run_id = fresh(f"{stage}-{outcome.planner}-seed{seed}")
            run = stream_logged(link, outcome.program, maze=maze, timing=model, root=telemetry, robot=robot,
                                run_id=run_id, timing_name=timing_name,
                                profile=args.profile)
            measured = run.stats.measured_s
            predicted = float(outcome.time_s or 0.0)
            rows.append({"stage": stage, "planner": outcome.planner, "program": format_program(outcome.program),
                         "moves": outcome.moves, "turns": outcome.turns, "predicted_s": predicted,
                         "measured_s": measured, "error_pct": 100.0 * (predicted / measured - 1.0),
                         "telemetry": _shown(run.path)})
            logged.append((outcome, run))
        return logged

    def run_policy(maze: Any, model: Any, timing_name: str) -> tuple[Any, Any]:
        """Train a per-maze policy with ``model``'s step times, stream its greedy route."""
        from planner.rl.plan import plan_trained

        outcome = plan_trained(maze, timing_name, out=out / "rl", updates=args.rl_updates, seed=args.seed)
        # The calibrated fastest route's emulator seed: the same program measures the same.
        link = emulator_link(maze, truth, seed=seed, label=_shown(args.maze))
        run = stream_logged(link, outcome.program, maze=maze, timing=model, root=telemetry, robot=robot,
                            run_id=fresh(f"calibrated-rl-seed{seed}"), timing_name=timing_name,
                            profile=args.profile)
        predicted = float(outcome.time_s or 0.0)
        rows.append({"stage": "calibrated", "planner": "rl", "program": format_program(outcome.program),
                     "moves": outcome.moves, "turns": outcome.turns, "predicted_s": predicted,
                     "measured_s": run.stats.measured_s,
                     "error_pct": 100.0 * (predicted / run.stats.measured_s - 1.0), "telemetry": _shown(run.path)})
        return outcome, run

    steps = progress(range(4), label="loop")
    next(steps, None)
    before = run_routes("nominal", nominal, args.timing)
    next(steps, None)
    seed += 1
    collection = collect(emulator_link(area, truth, seed=seed, label=_shown(args.area)), area, nominal,
                         root=telemetry, robot=robot, run_id=fresh(f"collect-seed{seed}"), seed=args.seed,
                         repeats=args.repeats)
    next(steps, None)
    runs = read_runs([collection.path])
    holdout = read_runs([run.path for _, run in before])
    calibration = calibrate(runs, nominal, holdout=holdout)
    fitted = replace(calibration.model, name="emulator-calibrated",
                     description=calibrated_description(calibration, [_shown(collection.path)]))
    timing_path = out / "timing.toml"
    try:
        timing_path.write_text(effects_comment(calibration.effects) + dumps_timing(fitted), encoding="utf-8")
    except OSError as error:
        raise write_failed(timing_path, error) from None
    after = run_routes("calibrated", fitted, str(timing_path))
    if args.rl:
        after.append(run_policy(maze, fitted, str(timing_path)))
    for _ in steps:
        pass
    write_calibration_png(calibration, out / "calibration.png",
                          title=f"calibration from {args.timing} against truth {Path(truth.path).stem}")
    write_loop_png(rows, out / "loop.png", title=f"{Path(args.maze).name}: route times before and after calibration")
    write_png(maze, out / "routes.png", [outcome_line(o, f"{r['stage']} {r['planner']}: {r['predicted_s']:.2f} s "
                                                      f"predicted, {r['measured_s']:.2f} s measured")
                                         for r, (o, _) in zip(rows, before + after)],
              title=f"{Path(args.maze).name}: nominal ({args.timing}) and calibrated routes")
    truth_values = truth_parameters(truth)
    comparison: list[dict[str, Any]] = []
    for e in calibration.parameters:
        true = truth_values.get(e.name)
        error_pct = None
        if true is not None and e.status == "fitted" and true and math.isfinite(e.value) and math.isfinite(true):
            error_pct = 100.0 * (e.value / true - 1.0)
        comparison.append({"name": e.name, "value": e.value, "sigma": e.sigma, "truth": true,
                           "error_pct": error_pct, "status": e.status})
    pictures = [_shown(out / name) for name in ("calibration.png", "loop.png", "routes.png")]
    if args.json:
        print_json({"maze": args.maze, "timing": args.timing, "profile": args.profile, "truth": truth.path,
                    "routes": rows, "parameters": comparison, "holdout": [c.as_json() for c in calibration.holdout],
                    "r_squared": calibration.r_squared, "rms_pct": calibration.rms_pct,
                    "messages": list(calibration.messages), "output": _shown(timing_path),
                    "collected": _shown(collection.path), "png": pictures[1], "pictures": pictures})
        return 0
    print(f"{_shown(args.maze)}: nominal model {args.timing}, emulator truth {_shown(truth.path)}, "
          f"profile {args.profile}")
    print(f"  {'stage':11s} {'planner':8s} {'predicted':>10s} {'measured':>10s} {'error':>8s}   program")
    for r in rows:
        print(f"  {r['stage']:11s} {r['planner']:8s} {r['predicted_s']:9.3f}s {r['measured_s']:9.3f}s "
              f"{r['error_pct']:+7.2f}%   {r['program']}")
    print(f"calibration run: {len(collection.program)} commands, {collection.stats.measured_s:.0f} s "
          f"of driving ({_shown(collection.path)})")
    print(f"  {'parameter':32s} {'fitted':>10s} {'sigma':>9s} {'truth':>10s} {'error':>8s}")
    for c in comparison:
        sigma_text = "-" if c["sigma"] is None else f"{c['sigma']:.3g}"
        error_text = f"{c['error_pct']:+.2f}%" if c["error_pct"] is not None else str(c["status"])
        true_text = "-" if c["truth"] is None else f"{c['truth']:.5g}"
        print(f"  {c['name']:32s} {c['value']:10.5g} {sigma_text:>9s} {true_text:>10s} {error_text:>8s}")
    for line in report_lines(calibration, seed_terms=False):
        if "hold-out" in line or "note:" in line or line.startswith("  R²"):
            print(line)
    for written in [_shown(timing_path), *pictures]:
        print(f"wrote {written}")
    return 0
