"""The mock MCU's hidden truth and its board behaviour beyond the link suite."""

from __future__ import annotations

import random
from dataclasses import replace

import pytest

from export.program import Program
from firmware_bridge.emulator import DEFAULT_TRUTH, Effects, Truth, Wire, load_truth
from firmware_bridge.errors import TruthError
from firmware_bridge.links import open_link
from firmware_bridge.session import Session
from planner.commands import Command, Op
from planner.timing import MotionContext, load_timing, preset_names, to_dict

from .conftest import MAZE


def test_the_default_truth_differs_from_every_planner_preset():
    truth = load_truth()
    assert truth.path == str(DEFAULT_TRUTH)
    for name in preset_names():
        preset = to_dict(load_timing(name))
        mine = to_dict(truth.model)
        assert {k: v for k, v in mine.items() if k not in ("name", "description")} != {
            k: v for k, v in preset.items() if k not in ("name", "description")}, name
    fx = truth.effects
    assert fx.command_overhead_s > 0 and fx.turn_entry_gain > 0 and fx.sag_per_minute > 0 and fx.noise > 0


def test_each_effect_changes_the_true_duration():
    model = load_truth().model
    plain = Truth(model, Effects())
    f90 = Command(Op.TURN90_RIGHT)
    rest, moving = MotionContext(0.0, 0.0), MotionContext(model.turn("F90").speed, 0.0)
    rng = random.Random(0)
    base = plain.duration(f90, moving, driving_s=0, rng=rng)
    assert Truth(model, Effects(command_overhead_s=0.1)).duration(f90, moving, driving_s=0, rng=rng) == pytest.approx(base + 0.1)
    gain = Truth(model, Effects(turn_entry_gain=0.5))
    assert gain.duration(f90, rest, driving_s=0, rng=rng) > plain.duration(f90, rest, driving_s=0, rng=rng)
    assert gain.duration(f90, moving, driving_s=0, rng=rng) == pytest.approx(base)
    sag = Truth(model, Effects(sag_per_minute=0.1))
    assert sag.duration(f90, moving, driving_s=120, rng=rng) == pytest.approx(base * 1.2)
    noisy = Truth(model, Effects(noise=0.05))
    draws = {noisy.duration(f90, moving, driving_s=0, rng=random.Random(s)) for s in range(5)}
    assert len(draws) == 5
    assert noisy.duration(f90, moving, driving_s=0, rng=random.Random(1)) == noisy.duration(
        f90, moving, driving_s=0, rng=random.Random(1))


def test_a_bad_truth_file_is_one_line(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text(DEFAULT_TRUTH.read_text().replace("noise = 0.02", "nois = 0.02"))
    with pytest.raises(TruthError, match="unknown key effects.nois"):
        load_truth(path)
    with pytest.raises(TruthError, match="cannot read"):
        load_truth(tmp_path / "missing.toml")


def test_the_stored_program_survives_a_reset_and_telemetry_measures_the_truth():
    link = open_link(f"emu://?maze={MAZE}&speed=0")          # the default (slow) truth
    program = Program.from_text("F9 R F8 R F2 R F2")
    session = Session(link)
    session.flash(program)
    link.emulator.reset(link.time())
    again = Session(link)
    again.run_stored(program)
    records = [r for r in link.emulator.executed_log if r.source == "program"]
    assert [r.raw for r in records] == list(program.opcode_chunks())
    assert again.stats.measured_s > 20          # about 0.7 s a cell, 1.7 s a pivot: the truth's pace


def test_the_wire_paces_bytes_at_the_baud_and_injects_each_fault_kind():
    wire = Wire(115200, latency=0.0)
    wire.send(b"x" * 1152, 0.0)
    assert wire.next_arrival() == pytest.approx(1152 * 10 / 115200)
    noisy = Wire(115200, error_rate=0.2, rng=random.Random(3))
    sent = bytes(range(1, 200)) * 20
    noisy.send(sent, 0.0)
    got = b"".join(c for _, c in noisy.receive(1e9))
    assert got != sent and noisy.faults > 500 and len(got) != len(sent)


def test_the_rx_ring_is_finite_and_drops_what_overflows_it():
    # a pty buffers ~20 KB and never drops; the emulated UART ring does, when its main loop is
    # slower than the line and a host ignores the byte window
    link = open_link(f"emu://?maze={MAZE}&speed=0&rx_rate=500&rx_capacity=256")
    from protocol import messages as M
    from protocol.frames import encode_frame

    flood = b"".join(encode_frame(M.to_frame(M.Ping(i + 1), session=9)) for i in range(200))
    link.write(flood)
    link.wait(2.0)
    mcu = link.emulator.mcu
    assert mcu.rx_dropped > 0 and mcu.rx_peak <= 256
    assert Session(link).connect() is not None      # and a well-behaved host still gets through
