"""``micromouse calibrate RUNS... --model MODEL -o timing.toml``: fit a timing model to telemetry.

RUNS are telemetry CSVs (or folders of them: timing_data/ROBOT/). The fit starts from MODEL
(a preset or a TOML file, which also fixes the model form: cell size, turn kinds, legs) and
reports each parameter's estimate and uncertainty, the residuals by command kind, R², a
hold-out check on whole routes not used in the fit (--holdout, else each run left out in
turn), and which parameters the data cannot determine or contradicts. -o writes the fitted
timing model, --png a picture of predicted against measured durations.

``micromouse calibrate --port P --collect``: drive the mouse (or emu://) through the calibration
run plan first (straights of 1 to 15 cells at each speed, every turn kind from a standstill
and out of a straight, diagonals, pivots), log it to timing_data/ROBOT/, then fit it. The
mouse must stand at the start of an open area (--area WxH, or the emu:// maze).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from micromouse.options import (add_json_argument, add_number_argument, add_port_arguments,
                                integer, plain)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("calibrate", help="fit a timing model to telemetry (or collect it first)",
                            description=plain(__doc__))
    parser.add_argument("runs", metavar="RUNS", nargs="*",
                        help="telemetry CSV files or folders of them (timing_data/ROBOT/)")
    parser.add_argument("--model", metavar="PRESET|FILE", default="stuart",
                        help="the model to start from, which fixes the model form: a preset "
                             "(stuart, kerikun-halfsize, classic) or a TOML file (default: stuart)")
    parser.add_argument("-o", "--output", metavar="FILE",
                        help="write the fitted timing model here (.toml)")
    parser.add_argument("--name", metavar="NAME", help="name of the fitted model (default: the robot's)")
    parser.add_argument("--holdout", metavar="CSV", nargs="+", default=[],
                        help="whole routes kept out of the fit, to check its predictions")
    parser.add_argument("--robot", metavar="NAME",
                        help="every record must be of this robot; with --collect, telemetry goes "
                             "to timing_data/NAME/ (default: emulator for emu://, else mouse)")
    parser.add_argument("--no-effects", action="store_true",
                        help="fit the planner's model form only, without the context effects "
                             "(turn entry gain, moving-pivot cost, battery sag)")
    parser.add_argument("--png", metavar="FILE", help="picture of predicted against measured durations")
    parser.add_argument("--collect", action="store_true",
                        help="drive the mouse at --port through the calibration run plan first")
    add_port_arguments(parser, required=False)
    parser.add_argument("--area", metavar="WxH", default=None,
                        help="--collect: the open area the mouse starts in, at its south-west "
                             "cell facing north (default: the emu:// maze, else 16x16)")
    # no defaults here: an option of --collect given without it is refused, not ignored
    add_number_argument(parser, "--repeats", kind=integer(1, 100), metavar="N",
                        help="--collect: rounds of every trial (default: 1)")
    add_number_argument(parser, "--seed", kind=integer(0), metavar="N",
                        help="--collect: order of the trials (default: 1)")
    parser.add_argument("--telemetry-dir", metavar="DIR",
                        help="--collect: root folder of the telemetry logs (default: timing_data)")
    parser.add_argument("--run-id", metavar="ID", help="--collect: telemetry file name (default: UTC time + random)")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def expand_runs(items: list[str]) -> list[str]:
    """Files as given; a folder stands for the CSVs in it (sorted)."""
    out: list[str] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted(str(p) for p in path.rglob("*.csv"))
            if not found:
                from planner.timing.calibrate import CalibrationError

                raise CalibrationError("folder holds no telemetry CSV", path=item)
            out += found
        else:
            out.append(item)
    return out


def _area(text: str) -> Any:
    from planner.timing.calibrate import CalibrationError
    from planner.timing.collect import open_area

    try:
        width, height = (int(v) for v in text.lower().split("x"))
        return open_area(width, height)
    except (ValueError, TypeError):
        raise CalibrationError(f"--area {text!r}: give WxH, like 16x16") from None


def _collect_robot(args: argparse.Namespace) -> str:
    """The robot --collect logs as: --robot, else emulator for emu://, else mouse."""
    return str(args.robot or ("emulator" if args.port.startswith("emu://") else "mouse"))


def _collect(args: argparse.Namespace, model: Any) -> str:
    """Run the calibration plan on --port; returns the telemetry file written."""
    from firmware_bridge.collect import collect
    from firmware_bridge.links import open_link
    from micromouse.commands._board import ProgressBar

    port = args.port
    args.telemetry_dir = args.telemetry_dir or "timing_data"
    args.seed = 1 if args.seed is None else args.seed
    args.repeats = args.repeats or 1
    if port.startswith("emu://"):
        from firmware_bridge.links.emu import parse_emu_url
        from planner.timing.calibrate import CalibrationError
        from planner.maze.formats import load_maze

        options = parse_emu_url(port)
        maze = load_maze(options["maze"])
        area = _area(args.area) if args.area else maze
        if area.width > maze.width or area.height > maze.height:   # it would drive into the outer wall
            raise CalibrationError(f"--area {args.area}: larger than the emu:// maze {options['maze']} "
                                   f"({maze.width}x{maze.height})")
    else:
        area = _area(args.area or "16x16")
    robot = _collect_robot(args)
    from micromouse.commands._board import check_run_id
    from micromouse.output import output_folder

    check_run_id(args.run_id, args.telemetry_dir, robot)
    output_folder(Path(args.telemetry_dir) / robot)  # name a folder that cannot be made first
    link = open_link(port, baud=args.baud)
    bar = ProgressBar("collect", 1)
    try:
        logged = collect(link, area, model, root=args.telemetry_dir, robot=robot, run_id=args.run_id,
                         seed=args.seed, repeats=args.repeats, on_progress=lambda d, t: bar.update(d, t))
    finally:
        bar.close()
        link.close()
    return str(logged.path)


def report_lines(calibration: Any, *, seed_terms: bool = True) -> list[str]:
    """The text report of a calibration (the parameters, residuals, R², hold-out, messages)."""
    import math

    lines = [f"  {'parameter':32s} {'value':>11s} {'sigma':>10s} {'base':>11s}  status"]
    for e in calibration.parameters:
        sigma = "-" if e.sigma is None else f"{e.sigma:.3g}"
        lines.append(f"  {e.name:32s} {e.value:11.6g} {sigma:>10s} {e.base:11.6g}  {e.status}")
    model = calibration.model
    if seed_terms and math.isinf(model.orthogonal.accel):
        lines.append(f"  seed-model terms: {model.cell_m / model.orthogonal.top_speed:.4f} s a cell, "
                     f"{model.pivot90_s:.4f} s a quarter turn")
    lines.append("  residuals by command kind (predicted / measured - 1):")
    for r in calibration.residuals:
        flag = "  <- contradicts the model form" if r.contradicts else ""
        lines.append(f"    {r.kind:34s} n={r.count:<4d} mean {r.mean_pct:+6.2f}%  rms {r.rms_pct:5.2f}%{flag}")
    r2 = "n/a (too few records)" if calibration.r_squared is None else f"{calibration.r_squared:.5f}"
    from planner.words import plural

    lines.append(f"  R² {r2}, rms residual {calibration.rms_pct:.2f}% over "
                 f"{plural(calibration.observations, 'record')} in {plural(calibration.runs, 'run')}")
    for check in calibration.holdout:
        lines.append(f"  hold-out {check.run}: predicted {check.predicted_s:.3f} s, measured "
                     f"{check.measured_s:.3f} s, error {check.error_pct:+.2f}%")
    for message in calibration.messages:
        lines.append(f"  note: {message}")
    return lines


def fitted_name(args: argparse.Namespace, runs: list[Any]) -> str:
    return args.name or (runs[0].robot if runs else "calibrated")


def run(args: argparse.Namespace) -> int:
    from micromouse.output import output_path, print_json, write_failed
    from planner.timing.calibrate import (CalibrationError, calibrate, calibrated_description, effects_comment,
                                   read_runs)
    from planner.timing import dumps_timing, load_timing

    if args.output:
        output_path(args.output, suffixes=(".toml",))
    if args.png:
        output_path(args.png, suffixes=(".png",))
    model = load_timing(args.model)
    files = expand_runs(args.runs)
    collected = None
    if args.collect:
        if not args.port:
            raise CalibrationError("--collect needs --port (a serial device or emu://?maze=FILE)")
        if files:   # a robot mismatch found after the drive would waste it
            robot = read_runs(files, robot=args.robot)[0].robot
            if robot != _collect_robot(args):
                raise CalibrationError(f"runs of robot {robot!r}, but --collect logs robot "
                                       f"{_collect_robot(args)!r}: calibrate one robot at a time "
                                       "(--robot NAME names the mouse)", path=files[0])
        collected = _collect(args, model)
        files.append(collected)
    else:
        collect_only = (("--port", args.port), ("--area", args.area), ("--repeats", args.repeats),
                        ("--seed", args.seed), ("--telemetry-dir", args.telemetry_dir),
                        ("--run-id", args.run_id), ("--baud", args.baud))
        only_collect = [flag for flag, value in collect_only if value is not None]
        if only_collect:
            raise CalibrationError(f"{only_collect[0]} is for --collect; to fit logged runs, name their CSV files")
    if not files:
        raise CalibrationError("no telemetry given: name CSV files or folders, or --collect with --port")
    runs = read_runs(files, robot=args.robot)
    held = read_runs(args.holdout, robot=runs[0].robot) if args.holdout else []
    calibration = calibrate(runs, model, effects=not args.no_effects, holdout=held)
    from dataclasses import replace

    fitted = replace(calibration.model, name=fitted_name(args, runs),
                     description=calibrated_description(calibration, files))
    if args.output:
        text = f"# fitted by: micromouse calibrate {' '.join(args.runs) or '--collect'} --model {args.model}\n"
        text += effects_comment(calibration.effects) + dumps_timing(fitted)
        try:
            Path(args.output).write_text(text, encoding="utf-8")
        except OSError as error:
            raise write_failed(args.output, error) from None
    if args.png:
        from micromouse.calibration_plot import write_calibration_png

        write_calibration_png(calibration, args.png, title=f"calibration of {fitted.name} from {args.model}")
    if args.json:
        result = {"timing": args.model, "telemetry": files, "collected": collected,
                  "output": args.output, "png": args.png}
        result.update(calibration.as_json())
        print_json(result)
        return 0
    shown = files if len(files) <= 3 else files[:3] + [f"... ({len(files)} files)"]
    print(f"calibrated {fitted.name} from {args.model}: {', '.join(os.path.relpath(f) for f in shown)}")
    if collected:
        print(f"  collected {collected}")
    for line in report_lines(calibration):
        print(line)
    for path in (args.output, args.png):
        if path:
            print(f"wrote {path}")
    return 0
