"""The timing model: presets, the straight formulas, turns, context, TOML round trips."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.commands import Command, Op, parse_program
from planner.errors import TimingModelError
from planner.timing.program import time_program
from planner.timing import (MotionContext, dumps_timing, duration, load_timing, loads_timing,
                            preset_names, replace_params, save_timing, straight_time)


def test_presets_exist_and_load():
    assert set(preset_names()) >= {"stuart", "kerikun-halfsize", "classic"}
    for name in preset_names():
        model = load_timing(name)
        assert model.name == name


def test_stuart_reproduces_both_seed_runs():
    model = load_timing("stuart")
    # 13 cells, 11 quarter turns; 21 cells, 3 quarter turns (how they split into straights
    # does not matter for a model at rest between commands)
    slow = parse_program("F1 R F1 L F1 R F1 L F1 R F1 L F1 R F1 L F1 R F1 L F3 R")
    fast = parse_program("F7 R F7 L F6 R F1")
    assert sum(c.count for c in slow if c.op == Op.FORWARD) == 13
    assert time_program(slow, model).time_s == pytest.approx(30.264, abs=1e-9)
    assert time_program(fast, model).time_s == pytest.approx(21.788, abs=1e-9)
    assert duration(Command(Op.PIVOT_AROUND), MotionContext(), model) == pytest.approx(2 * 1.8348958, abs=1e-6)


def _kerikun_ms(n: int, seg: float, am: float, vs: float, vm: float) -> float:
    """kerikun11's calcStraightCost, in its own units (mm, ms)."""
    d = seg * n
    if d < (vm * vm - vs * vs) / am:
        return 2 * (math.sqrt(vs * vs + am * d) - vs) / am * 1000
    return (am * d + (vm - vs) ** 2) / (am * vm) * 1000


@pytest.mark.parametrize("n", range(1, 64))
def test_kerikun_straights_match_the_library_formula(n):
    model = replace_params(load_timing("kerikun-halfsize"), quantum_s=0.0)
    ctx = MotionContext(0.42, 0.42)
    along = duration(Command(Op.FORWARD, n), ctx, model) * 1000
    diag = duration(Command(Op.DIAGONAL, n), MotionContext(0.42, 0.42, diagonal=True), model) * 1000
    assert along == pytest.approx(_kerikun_ms(n, 90.0, 4200.0, 420.0, 1500.0), rel=1e-12)
    assert diag == pytest.approx(_kerikun_ms(n, 45.0 * math.sqrt(2), 3600.0, 420.0, 1200.0), rel=1e-12)
    # the preset keeps the library's integer costs: each edge floored to 2 ms units
    rounded = duration(Command(Op.FORWARD, n), ctx, load_timing("kerikun-halfsize")) * 1000
    assert rounded == pytest.approx(2 * math.floor(_kerikun_ms(n, 90.0, 4200.0, 420.0, 1500.0) / 2 + 1e-9))


def test_kerikun_turn_times():
    model = replace_params(load_timing("kerikun-halfsize"), quantum_s=0.0)
    ctx = MotionContext(0.42, 0.0)
    for op, ms in ((Op.TURN45_LEFT, 257), (Op.TURN90_RIGHT, 375), (Op.TURN135_LEFT, 465),
                   (Op.TURN180_RIGHT, 563), (Op.V90_LEFT, 388)):
        assert duration(Command(op), ctx, model) * 1000 == pytest.approx(ms)
    assert duration(Command(Op.SEARCH90_LEFT), ctx, model) == pytest.approx(0.287)
    rounded = load_timing("kerikun-halfsize")
    assert duration(Command(Op.TURN45_LEFT), ctx, rounded) == pytest.approx(0.256)


def test_model_method_is_the_function():
    model = load_timing("classic")
    ctx = MotionContext(0.0, 1.4)
    assert model.duration(Command(Op.FORWARD, 3), ctx) == duration(Command(Op.FORWARD, 3), ctx, model)


def test_turn_time_scales_inversely_with_speed():
    turn = load_timing("kerikun-halfsize").turn("F90")
    assert turn.time_at(0.84) == pytest.approx(0.375 / 2)


def test_a_turn_from_a_standstill_costs_more():
    model = load_timing("classic")
    moving = duration(Command(Op.TURN90_LEFT), MotionContext(1.4, 0.0), model)
    standing = duration(Command(Op.TURN90_LEFT), MotionContext(0.0, 0.0), model)
    assert standing == pytest.approx(moving + 1.4 / 8.0)
    stop = duration(Command(Op.STOP), MotionContext(2.0, 0.0), model)
    assert stop == pytest.approx(2.0 / 8.0 + model.overhead_s)


@settings(max_examples=200, deadline=None)
@given(d=st.floats(0.01, 5.0), u=st.floats(0.0, 2.0), w=st.floats(0.0, 2.0),
       a=st.floats(1.0, 20.0), top=st.floats(0.5, 5.0))
def test_straight_time_is_physical(d, u, w, a, top):
    t = straight_time(d, u, w, a, top)
    if 2 * a * d < abs(u * u - w * w) * (1 - 1e-9):
        assert t == math.inf
        return
    if 2 * a * d < abs(u * u - w * w) * (1 + 1e-9):
        return  # on the edge of feasible
    cap = max(top, u, w)
    assert t >= d / cap - 1e-9                       # never faster than the cap allows
    assert t <= straight_time(d * 1.1, u, w, a, top) + 1e-12  # longer takes longer
    assert straight_time(d, u, w, a, top * 2) <= t + 1e-12     # a higher cap never hurts
    # symmetric under reversal
    assert straight_time(d, w, u, a, top) == pytest.approx(t, rel=1e-9)


def test_straight_formula_is_continuous_at_the_trapezoid_threshold():
    vs, vm, a = 0.42, 1.5, 4.2
    d = (vm * vm - vs * vs) / a
    assert straight_time(d * (1 - 1e-9), vs, vs, a, vm) == pytest.approx(straight_time(d, vs, vs, a, vm))


def test_infeasible_straight_raises():
    model = load_timing("classic")
    with pytest.raises(TimingModelError):
        duration(Command(Op.DIAGONAL, 1), MotionContext(0.0, 1.4, diagonal=True), model)


def test_lower_cruise_speed_is_slower():
    model = load_timing("classic")
    fast = duration(Command(Op.FORWARD, 10), MotionContext(), model)
    slow = duration(Command(Op.FORWARD, 10, 2.0), MotionContext(), model)
    assert slow > fast


@pytest.mark.parametrize("name", ["stuart", "kerikun-halfsize", "classic"])
def test_toml_round_trip(name, tmp_path):
    model = load_timing(name)
    assert loads_timing(dumps_timing(model)) == model
    path = tmp_path / "model.toml"
    save_timing(model, path)
    assert load_timing(str(path)) == model


def test_bad_models_are_typed_errors(tmp_path):
    with pytest.raises(TimingModelError):
        load_timing("no-such-preset")
    with pytest.raises(TimingModelError):
        loads_timing("not = [toml")
    good = dumps_timing(load_timing("classic"))
    with pytest.raises(TimingModelError):
        loads_timing(good.replace("cell_m = 0.18", "cell_m = -1.0"))
    with pytest.raises(TimingModelError):
        loads_timing(good.replace("[pivot]", "[pivot_typo]"))
    with pytest.raises(TimingModelError):
        loads_timing(good + "\n[turns.F270]\ntime_s = 1.0\nspeed = 1.0\n")
    with pytest.raises(TimingModelError):
        loads_timing(good.replace("format = 1", "format = 9"))
    directory = tmp_path / "d"
    directory.mkdir()
    with pytest.raises(TimingModelError):
        load_timing(str(directory))


@pytest.mark.parametrize("preset", ("stuart", "kerikun-halfsize", "classic"))
@pytest.mark.parametrize("profile", ("pivot", "smooth", "diagonal"))
def test_motion_tables_hold_the_model_s_own_durations(preset, profile):
    """Every number of the timing tables is try_duration of the command it names, in the
    context it names; each straight asks for the fastest of the model's cruise speeds."""
    from planner.timing import try_duration
    from planner.timing.tables import motion_tables

    model = load_timing(preset)
    tables = motion_tables(model, profile, 24)
    assert motion_tables(model, profile, 24) is tables  # asked once, cached
    for (op, u, diagonal), t in tables.moves.items():
        assert t == try_duration(Command(op), MotionContext(u, 0.0, None, diagonal), model)
        assert tables.exit_speeds[op] == model.exit_speed(Command(op), u, 0.0)
    assert {u for _, u, _ in tables.moves} == set(tables.speeds)
    for (u, w), times in tables.straights.items():
        assert u in tables.speeds and (w in tables.straight_exits or tables.collapsed)
        for row, op in enumerate((Op.FORWARD, Op.DIAGONAL)):
            if op not in tables.profile.ops:
                assert all(math.isinf(t) for t in times[row])
                continue
            for k in range(1, 25):
                context = MotionContext(u, w, None, op == Op.DIAGONAL)
                asked = Command(op, k, tables.cruise[(u, w)][row][k])
                best = min(try_duration(Command(op, k, v), context, model) for v in model.cruise_speeds(op))
                assert times[row, k] == try_duration(asked, context, model) == best
