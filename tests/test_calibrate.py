"""Calibration against the emulator: known hidden truths are recovered from the calibration run,
held-out routes are predicted, an effect outside the model form is reported, and bad telemetry
gets one clear error. Everything runs in virtual time."""

from __future__ import annotations

import json
import math
import random
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from firmware_bridge.collect import collect, emulator_link, stream_logged
from firmware_bridge.emulator import Effects, Truth, load_truth
from micromouse.cli import main
from planner.timing.calibrate import (CalibrationError, ContextEffects, base_value, calibrate, parameter_names,
                               read_runs)
from planner.timing.collect import collection_program, open_area
from planner.commands import Command, Op, parse_program
from planner.maze.formats import load_maze
from planner.plan import plan
from planner.timing.telemetry import COLUMNS, TelemetryRow, dumps_telemetry
from planner.timing import MotionContext, Straight, Turn, dumps_timing, load_timing, replace_params

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = ROOT / "mazes" / "headline.txt"
STUART = ROOT / "timing_data" / "stuart"


def truth_from(model: Any, effects: Effects, name: str) -> Truth:
    return Truth(replace(model, name=name), effects, name)


def fast_robot() -> Truth:
    """A quicker robot than the default truth, with stronger effects."""
    base = load_truth("default").model
    turns = tuple((k, Turn(t.time_s * 0.62, 0.31, t.legs_m)) for k, t in base.turns)
    model = replace_params(base, orthogonal=Straight(1.7, 0.42), diagonal=Straight(1.3, 0.36),
                           turns=turns, pivot90_s=0.93, pivot180_s=1.62, overhead_s=0.018, speeds=(0.42,))
    return truth_from(model, Effects(command_overhead_s=0.006, turn_entry_gain=0.22,
                                     pivot_entry_s_per_mps=0.35, sag_per_minute=0.03, noise=0.005), "fast-robot")


def default_low_noise() -> Truth:
    truth = load_truth("default")
    return truth_from(truth.model, replace(truth.effects, noise=0.005), "default-low-noise")


def plain_robot() -> Truth:
    """No context effects at all, another cruise speed: the form's effects must come out 0."""
    base = load_truth("default").model
    turns = tuple((k, Turn(t.time_s * 1.1, 0.2, t.legs_m)) for k, t in base.turns)
    model = replace_params(base, orthogonal=Straight(0.6, 0.3), diagonal=Straight(0.5, 0.25), turns=turns,
                           pivot90_s=1.4, pivot180_s=2.5, overhead_s=0.05, speeds=(0.3,))
    return truth_from(model, Effects(noise=0.004), "plain-robot")


class SlippingTruth(Truth):
    """A truth with an effect the model form lacks: straights of 8 cells or more slip, 7% longer."""

    def duration(self, command: Command, context: MotionContext, *, driving_s: float,
                 rng: random.Random) -> float:
        t = super().duration(command, context, driving_s=driving_s, rng=rng)
        return t * 1.07 if command.op == Op.FORWARD and command.count >= 8 else t


def true_values(truth: Truth) -> dict[str, float]:
    fx = truth.effects
    effects = ContextEffects(fx.turn_entry_gain, fx.pivot_entry_s_per_mps, fx.sag_per_minute)
    values = {n: base_value(truth.model, effects, n) for n in parameter_names(truth.model)}
    values["overhead_s"] = truth.model.overhead_s + fx.command_overhead_s
    return values


NOMINAL = load_timing("stuart")
AREA = open_area(16, 16)


def logged_data(truth: Truth, root: Path, seed: int) -> tuple[list[Path], list[Path]]:
    """The collection run and four held-out routes (bfs/fastest, pivot/smooth) on the headline maze."""
    run = collect(emulator_link(AREA, truth, seed=seed), AREA, NOMINAL, root=root, robot="emulator",
                  run_id=f"collect-{truth.path}", seed=seed)
    maze = load_maze(HEADLINE)
    routes = []
    for i, (planner, profile) in enumerate((("bfs", "pivot"), ("fastest", "pivot"), ("fastest", "smooth"))):
        outcome = plan(maze, planner, timing="stuart", profile=profile)
        logged = stream_logged(emulator_link(maze, truth, seed=seed + 10 + i), outcome.program, maze=maze,
                               timing=NOMINAL, root=root, robot="emulator",
                               run_id=f"route-{truth.path}-{planner}-{profile}", profile=profile)
        routes.append(logged.path)
    return [run.path], routes


TRUTHS = {"default-low-noise": default_low_noise, "fast-robot": fast_robot, "plain-robot": plain_robot}


@pytest.fixture(scope="module", params=sorted(TRUTHS))
def fitted(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
           ) -> tuple[Truth, Any, list[Path]]:
    truth = TRUTHS[request.param]()
    root = tmp_path_factory.mktemp(request.param)
    fit_files, holdout = logged_data(truth, root, seed=len(request.param))
    calibration = calibrate(read_runs(fit_files), NOMINAL, holdout=read_runs(holdout))
    return truth, calibration, fit_files


def test_every_excited_parameter_is_recovered_within_3_percent(fitted: tuple[Truth, Any, list[Path]]) -> None:
    truth, calibration, _ = fitted
    true = true_values(truth)
    fitted_names = [e for e in calibration.parameters if e.status == "fitted"]
    assert len(fitted_names) >= 18, [e.name for e in calibration.parameters if e.status != "fitted"]
    for estimate in fitted_names:
        target = true[estimate.name]
        if target == 0.0:  # an effect the truth lacks: fitted near zero, in its own units
            assert abs(estimate.value) < 0.01, estimate
        else:
            assert estimate.value == pytest.approx(target, rel=0.03), estimate
    assert not calibration.contradictions, calibration.contradictions


def test_held_out_routes_are_predicted_within_2_percent(fitted: tuple[Truth, Any, list[Path]]) -> None:
    _, calibration, _ = fitted
    assert len(calibration.holdout) == 3
    for check in calibration.holdout:
        assert abs(check.error_pct) < 2.0, check
    assert calibration.r_squared is not None and calibration.r_squared > 0.999


def test_the_collection_run_covers_every_primitive() -> None:
    program = collection_program(AREA, NOMINAL)
    ops = {c.op for c in program}
    assert ops == set(Op), set(Op) - ops
    straights = {(c.count, c.speed) for c in program if c.op == Op.FORWARD}
    for n in range(1, 16):
        for speed in (None, round(0.6 * NOMINAL.orthogonal.top_speed, 3)):
            assert (n, speed) in straights


def test_an_effect_the_form_lacks_is_reported_by_command_kind(tmp_path: Path) -> None:
    truth = SlippingTruth(default_low_noise().model, default_low_noise().effects, "slipping")
    run = collect(emulator_link(AREA, truth, seed=5), AREA, NOMINAL, root=tmp_path, robot="emulator", seed=5)
    calibration = calibrate(read_runs([run.path]), NOMINAL, leave_one_out=False)
    flagged = {r.kind for r in calibration.contradictions}
    assert any(kind.startswith("F 8+") for kind in flagged), calibration.residuals
    assert not any(kind.startswith(("L/R", "U ", "FS90", "F90", "F180")) for kind in flagged), flagged
    assert any("contradicts the model form: F 8+" in m for m in calibration.messages)


def test_without_effects_a_turn_entry_effect_is_reported_not_absorbed(fitted: tuple[Truth, Any, list[Path]]) -> None:
    truth, _, files = fitted
    if truth.effects.turn_entry_gain == 0:
        pytest.skip("this truth has no turn entry effect")
    calibration = calibrate(read_runs(files), NOMINAL, effects=False, leave_one_out=False)
    flagged = {r.kind for r in calibration.contradictions}
    assert any(kind.endswith("from rest") for kind in flagged), calibration.residuals


# --------------------------------------------------------------------------- the seed robot

def test_the_stuart_preset_is_fitted_from_its_two_route_records(tmp_path: Path) -> None:
    start = replace_params(NOMINAL, orthogonal=Straight(math.inf, 0.5), pivot90_s=0.8, speeds=())
    model_file = tmp_path / "start.toml"
    model_file.write_text(dumps_timing(start))
    runs = read_runs(sorted(STUART.glob("*.csv")))
    assert [r.source for r in runs] == ["route", "route"]
    calibration = calibrate(runs, start)
    model = calibration.model
    assert model.cell_m / model.orthogonal.top_speed == pytest.approx(0.7753958333, rel=1e-7)
    assert model.pivot90_s == pytest.approx(1.8348958333, rel=1e-7)
    statuses = {e.name: e.status for e in calibration.parameters}
    assert statuses["overhead_s"] == "aliased" and statuses["turns.F90.time_s"] == "not excited"
    out = tmp_path / "stuart.toml"
    assert main(["calibrate", str(STUART), "--model", str(model_file), "-o", str(out)]) == 0
    again = load_timing(str(out))
    preset = load_timing("stuart")
    assert again.orthogonal.top_speed == pytest.approx(preset.orthogonal.top_speed, rel=1e-7)
    assert again.pivot90_s == pytest.approx(preset.pivot90_s, rel=1e-7)


def test_calibrate_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "fit.png"
    assert main(["calibrate", str(STUART), "--model", "stuart", "--json", "--png", str(png)]) == 0
    result = json.loads(capsys.readouterr().out)
    names = {p["name"]: p for p in result["parameters"]}
    assert names["pivot.time90_s"]["value"] == pytest.approx(1.8348958333)
    assert result["r_squared"] == pytest.approx(1.0)
    assert png.stat().st_size > 1000


# --------------------------------------------------------------------------- bad telemetry

def row(**changes: Any) -> TelemetryRow:
    values: dict[str, Any] = dict(run_id="r1", robot="bot", source="stream", index=0, opcode="0x02",
                                  command="F2", measured_s=1.2)
    values.update(changes)
    return TelemetryRow(**values)


def good_rows() -> list[TelemetryRow]:
    return [row(index=i, command=c, previous=p, next=n, measured_s=1.0 + i / 10)
            for i, (p, c, n) in enumerate((("", "F2", "R"), ("F2", "R", "F1"), ("R", "F1", "")))]


def calibrate_cli(path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, str]:
    status = main(["calibrate", str(path), "--model", "stuart", "--json", *extra])
    out = capsys.readouterr().out
    return status, json.loads(out)["error"] if status else out


@pytest.mark.parametrize("case, text, expected", [
    ("empty", "", "no telemetry records"),
    ("header only", ",".join(COLUMNS) + "\n", "no telemetry records"),
    ("truncated", None, "values for 25 columns"),
    ("corrupted number", None, "is not a number"),
    ("bad command", None, "unknown command"),
    ("newer schema", None, "newer than 1"),
    ("older schema", None, "schema 0 is not 1"),
    ("not csv", "\x00\x01binary", "lacks column"),
    ("negative duration", None, "not a duration"),
])
def test_bad_telemetry_gets_one_clear_error(case: str, text: str | None, expected: str, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    good = dumps_telemetry(good_rows())
    if text is None:
        lines = good.splitlines()
        if case == "truncated":
            text = good[: len(good) - 25]
        elif case == "corrupted number":
            text = good.replace(",1.1,", ",1.x1,")
        elif case == "bad command":
            text = good.replace(",F1,", ",Q1,", 1)
        elif case == "newer schema":
            text = "\n".join([lines[0], "2" + lines[1][1:]] + lines[2:]) + "\n"
        elif case == "older schema":
            text = "\n".join([lines[0], "0" + lines[1][1:]] + lines[2:]) + "\n"
        elif case == "negative duration":
            text = good.replace(",1.1,", ",-1.1,")
    path = tmp_path / "run.csv"
    path.write_text(text or "")
    status, error = calibrate_cli(path, capsys)
    assert status == 2
    assert expected in error and str(path) in error, error
    assert "\n" not in error


def test_telemetry_of_another_robot_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text(dumps_telemetry(good_rows()))
    b.write_text(dumps_telemetry([replace(r, robot="other") for r in good_rows()]))
    status = main(["calibrate", str(a), str(b), "--model", "stuart", "--json"])
    error = json.loads(capsys.readouterr().out)["error"]
    assert status == 2 and "robot 'other', not 'bot'" in error and str(b) in error
    status = main(["calibrate", str(a), "--robot", "stuart", "--model", "stuart", "--json"])
    assert status == 2 and "not 'stuart'" in json.loads(capsys.readouterr().out)["error"]


def test_missing_file_and_too_little_data(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, error = calibrate_cli(tmp_path / "nope.csv", capsys)
    assert status == 2 and "no such telemetry file" in error
    path = tmp_path / "short.csv"
    path.write_text(dumps_telemetry(good_rows()))
    status, out = calibrate_cli(path, capsys)
    assert status == 0
    messages = json.loads(out)["messages"]
    assert any("too little data for" in m and "turns.F90.time_s" in m for m in messages), messages


def test_route_records_parse_and_time_like_the_planner() -> None:
    runs = read_runs(sorted(STUART.glob("*.csv")))
    programs = {r.run_id: " ".join(s.command.text for s in r.steps) for r in runs}
    assert programs["seed-fastest-21moves"] == "F9 R F8 R F2 R F2"
    assert len(parse_program(programs["seed-shortest-13moves"])) == 23


# --------------------------------------------------------------------------- the closed loop

def test_the_loop_closes_route_time_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    from test_json_vocabulary import documented_names, keys

    monkeypatch.chdir(tmp_path)
    assert main(["loop", "--json", "--out", "loop"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(keys(result)) <= documented_names(), set(keys(result)) - documented_names()
    routes = {(r["stage"], r["planner"]): r for r in result["routes"]}
    assert len(routes) == 4
    nominal = max(abs(routes["nominal", p]["error_pct"]) for p in ("bfs", "fastest"))
    calibrated = max(abs(routes["calibrated", p]["error_pct"]) for p in ("bfs", "fastest"))
    assert nominal > 5.0 and calibrated < 2.0, (nominal, calibrated)
    assert all(abs(c["error_pct"]) < 2.0 for c in result["holdout"])
    for picture in result["pictures"]:
        assert (tmp_path / picture).stat().st_size > 1000
    assert load_timing(str(tmp_path / result["output"])).orthogonal.top_speed == pytest.approx(0.26, rel=0.03)


def test_collect_refuses_an_area_without_room_and_a_port_without_collect(
        capsys: pytest.CaptureFixture[str]) -> None:
    port = f"emu://?maze={HEADLINE}"
    assert main(["calibrate", "--port", port, "--collect", "--json"]) == 2
    assert "no room for" in json.loads(capsys.readouterr().out)["error"]
    assert main(["calibrate", str(STUART), "--port", port, "--json"]) == 2
    assert "--port is for --collect" in json.loads(capsys.readouterr().out)["error"]


CALIBRATE_MODULES = ("runs", "form", "fit", "diagnose", "report")
"""planner/timing/calibrate/'s modules, lowest first: each imports only those before it."""


def test_calibration_modules_import_only_those_before_them() -> None:
    from test_import_graph import import_graph

    package = "planner.timing.calibrate"
    graph = import_graph(packages=("planner",))
    found = sorted(m.removeprefix(package + ".") for m in graph if m.startswith(package + "."))
    assert found == sorted(CALIBRATE_MODULES)
    bad = []
    for rank, name in enumerate(CALIBRATE_MODULES):
        for target in sorted(graph[f"{package}.{name}"]):
            inside = target.removeprefix(package + ".")
            if target == package or (inside in CALIBRATE_MODULES and CALIBRATE_MODULES.index(inside) >= rank):
                bad.append(f"{name} imports {inside}")
    assert not bad, " < ".join(CALIBRATE_MODULES) + ":\n" + "\n".join(bad)
