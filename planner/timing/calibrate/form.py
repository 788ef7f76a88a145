"""The model form calibration fits: its parameters, their values in a model, and the
prediction of every record under them (the residuals the fit minimises and the diagnosis groups).

The form is the planner's :mod:`planner.timing` model plus three context effects the
planner's model has no slot for (:class:`ContextEffects`):

* ``turn_entry_gain``: a smooth turn entered at speed ``u`` instead of its own speed ``v``
  takes ``1 + gain * |u - v| / v`` times as long (the controller corrects the entry);
* ``pivot_entry_s_per_mps``: a pivot entered moving at ``u`` costs ``u * this`` seconds more;
* ``sag_per_minute``: every duration grows by this fraction per minute of driving since the
  run started (battery sag), so the other parameters are those of a fresh battery.

Per command, in its context (entry speed ``u`` = exit speed of the command before, as
``planner.timing.program.time_program`` runs a program)::

    straight  t = straight_time(n * segment, u, w, accel, min(cruise, top)) + overhead_s
              (a straight too short to reach ``w`` from ``u`` ramps as far as it can: w = u)
    turn K    t = (time_s + legs_m / speed + |u - speed| / accel + overhead_s)
                  * (1 + turn_entry_gain * |u - speed| / speed)
    pivot     t = time90_s (time180_s for U) + u / accel + overhead_s + pivot_entry_s_per_mps * u
    STOP      t = u / accel + overhead_s
    then      t *= 1 + sag_per_minute * driving_s / 60

Fitted parameters, named as the timing file writes them: ``orthogonal.accel``,
``orthogonal.top_speed``, ``diagonal.accel``, ``diagonal.top_speed``, ``turns.K.time_s``,
``turns.K.speed``, ``pivot.time90_s``, ``pivot.time180_s``, ``overhead_s`` and
``effects.<name>``. ``cell_m``, ``legs_m``, ``speeds``, ``start_speed``, ``end_speed`` and
``quantum_s`` come from the base model unchanged (``speeds`` entries equal to the base top
speed follow the fitted top speed). ``accel`` is fitted as its inverse, so ``inf`` (no
acceleration phase, the seed model) is an ordinary value, 0.

:class:`_Design` holds the steps of many runs as arrays and predicts every record at once from
the parameters in the fit's units (:func:`_internal`); :func:`_context_label` names the
residual group of each step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Sequence

from planner.commands import Command, Op, turn_kind
from planner.timing.calibrate.runs import CalibrationError, Run, Step
from planner.timing.model import Straight, TimingModel, Turn

if TYPE_CHECKING:
    import numpy as np


EFFECT_NAMES = ("turn_entry_gain", "pivot_entry_s_per_mps", "sag_per_minute")


@dataclass(frozen=True)
class ContextEffects:
    """The fitted effects the planner's TimingModel cannot express (module docstring)."""

    turn_entry_gain: float = 0.0
    pivot_entry_s_per_mps: float = 0.0
    sag_per_minute: float = 0.0


# The parameter vector. Each entry: (name, transform) with transform "log" (positive),
# "inv" (accel as 1/accel >= 0, inf = 0) or "lin" (bounded linear, in the ranges below; the
# ranges of the log and inv parameters are the fit's, in planner.timing.calibrate.fit).
_LIN_BOUNDS = {"overhead_s": (0.0, 2.0), "effects.turn_entry_gain": (-0.5, 5.0),
               "effects.pivot_entry_s_per_mps": (-2.0, 20.0), "effects.sag_per_minute": (-0.5, 1.0)}


def parameter_names(model: TimingModel, *, effects: bool = True) -> tuple[str, ...]:
    """Every parameter the form has for ``model``, in fitting priority order (a parameter
    that only duplicates earlier ones is the one reported aliased)."""
    names = ["orthogonal.top_speed", "pivot.time90_s", "pivot.time180_s", "diagonal.top_speed"]
    for kind, _ in model.turns:
        names.append(f"turns.{kind}.time_s")
    names += ["orthogonal.accel", "diagonal.accel"]
    for kind, _ in model.turns:
        names.append(f"turns.{kind}.speed")
    names.append("overhead_s")
    if effects:
        names += [f"effects.{name}" for name in EFFECT_NAMES]
    return tuple(names)


def _transform(name: str) -> str:
    if name.endswith(".accel"):
        return "inv"
    if name in _LIN_BOUNDS:
        return "lin"
    return "log"


def base_value(model: TimingModel, effects: ContextEffects, name: str) -> float:
    """The value of parameter ``name`` in ``model`` / ``effects``."""
    head, _, rest = name.partition(".")
    if head in ("orthogonal", "diagonal"):
        return float(getattr(getattr(model, head), rest))
    if head == "pivot":
        return model.pivot90_s if rest == "time90_s" else model.pivot180_s
    if head == "turns":
        kind, _, key = rest.partition(".")
        return float(getattr(model.turn(kind), key))
    if head == "effects":
        return float(getattr(effects, rest))
    return float(getattr(model, name))


def with_values(model: TimingModel, values: dict[str, float]) -> tuple[TimingModel, ContextEffects]:
    """``model`` with the named parameters replaced, and the effects they name."""
    def get(name: str, default: float) -> float:
        return values.get(name, default)

    old_top = model.orthogonal.top_speed
    orthogonal = Straight(get("orthogonal.accel", model.orthogonal.accel),
                          get("orthogonal.top_speed", model.orthogonal.top_speed))
    diagonal = Straight(get("diagonal.accel", model.diagonal.accel),
                        get("diagonal.top_speed", model.diagonal.top_speed))
    turns = tuple((kind, Turn(get(f"turns.{kind}.time_s", t.time_s), get(f"turns.{kind}.speed", t.speed),
                              t.legs_m)) for kind, t in model.turns)
    speeds = tuple(orthogonal.top_speed if math.isclose(v, old_top, rel_tol=1e-12) else v
                   for v in model.speeds)
    fitted = replace(model, orthogonal=orthogonal, diagonal=diagonal, turns=turns, speeds=speeds,
                     pivot90_s=get("pivot.time90_s", model.pivot90_s),
                     pivot180_s=get("pivot.time180_s", model.pivot180_s),
                     overhead_s=max(0.0, get("overhead_s", model.overhead_s)))
    effects = ContextEffects(*(values.get(f"effects.{n}", 0.0) for n in EFFECT_NAMES))
    return fitted, effects


def _internal(model: TimingModel, effects: ContextEffects, names: Sequence[str]) -> dict[str, float]:
    """Every parameter in the fit's units: accelerations as inverses (inf -> 0)."""
    values = {}
    for name in parameter_names(model, effects=True):
        value = base_value(model, effects, name)
        values[name] = (0.0 if math.isinf(value) else 1.0 / value) if name.endswith(".accel") else value
    return values


# --------------------------------------------------------------------------- vectorised form

_STRAIGHT_O, _STRAIGHT_D, _PIVOT90, _PIVOT180, _STOP = -1, -2, -3, -4, -5
_REST, _START, _END = -1, -2, -3


class _Design:
    """The steps of many runs as arrays, so one parameter vector predicts them all at once."""

    def __init__(self, runs: Sequence[Run], model: TimingModel) -> None:
        import numpy as np

        kinds = [kind for kind, _ in model.turns]
        self.kinds = kinds
        index = {kind: i for i, kind in enumerate(kinds)}
        code: list[int] = []
        count: list[int] = []
        cruise: list[float] = []
        entry: list[int] = []
        exit_: list[int] = []
        diag: list[bool] = []
        driving: list[float] = []
        group: list[int] = []
        labels: list[str] = []
        measured: list[float] = []
        self.run_of_obs: list[int] = []
        self.run_steps: list[tuple[int, int]] = []  # step index range per run

        def speed_ref(command: Command | None, *, end: int) -> int:
            if command is None:
                return end
            kind = turn_kind(command.op)
            return index[kind] if kind is not None else _REST

        obs = 0
        for r, run in enumerate(runs):
            start = len(code)
            for s, step in enumerate(run.steps):
                op = step.command.op
                kind = turn_kind(op)
                if kind is not None and kind not in index:
                    raise CalibrationError(
                        f"the records have {kind} turns ({step.command.text}) but the model "
                        f"{model.name!r} has no {kind} turn to fit: give a --model with one",
                        path=run.path, line=run.lines[s] if s < len(run.lines) else None)
                if op.is_straight:
                    code.append(_STRAIGHT_D if op == Op.DIAGONAL else _STRAIGHT_O)
                elif kind is not None:
                    code.append(index[kind])
                elif op == Op.STOP:
                    code.append(_STOP)
                else:
                    code.append(_PIVOT180 if op == Op.PIVOT_AROUND else _PIVOT90)
                count.append(step.command.count)
                cruise.append(np.nan if step.command.speed is None else step.command.speed)
                prev = step.previous
                if prev is None:
                    entry.append(_START)
                elif prev.op.is_straight:  # it left at the speed this command wants
                    entry.append(speed_ref(step.command, end=_END) if kind is not None else _REST)
                else:
                    entry.append(speed_ref(prev, end=_REST))
                exit_.append(speed_ref(step.next, end=_END) if op.is_straight else _REST)
                diag.append(step.diagonal)
                driving.append(step.driving_s)
                group.append(obs if not run.is_route else obs)
                if not run.is_route:
                    labels.append(_context_label(step, model))
                    measured.append(run.measured[s])
                    self.run_of_obs.append(r)
                    obs += 1
            if run.is_route:
                labels.append("route")
                measured.append(run.measured_total)
                self.run_of_obs.append(r)
                obs += 1
            self.run_steps.append((start, len(code)))
        self.code = np.array(code, dtype=int)
        self.count = np.array(count, dtype=float)
        self.cruise = np.array(cruise, dtype=float)
        self.entry = np.array(entry, dtype=int)
        self.exit = np.array(exit_, dtype=int)
        self.diag = np.array(diag, dtype=bool)
        self.driving = np.array(driving, dtype=float)
        self.group = np.array(group, dtype=int)
        self.observations = obs
        self.labels = labels
        self.measured = np.array(measured, dtype=float)
        self.legs = np.array([model.turn(k).legs_m for k in kinds] or [0.0])
        self.cell_m = model.cell_m
        self.start_speed = model.start_speed
        self.end_speed = model.end_speed

    def step_times(self, v: dict[str, float]) -> "np.ndarray":
        import numpy as np

        kinds = self.kinds
        inv_o, inv_d = v["orthogonal.accel"], v["diagonal.accel"]     # inverse accelerations
        top_o, top_d = v["orthogonal.top_speed"], v["diagonal.top_speed"]
        speed = np.array([v[f"turns.{k}.speed"] for k in kinds] or [1.0])
        ttime = np.array([v[f"turns.{k}.time_s"] for k in kinds] or [0.0])
        oh = v["overhead_s"]

        def ref_speed(ref: np.ndarray) -> np.ndarray:
            out = np.where(ref == _START, self.start_speed, 0.0)
            out = np.where(ref == _END, self.end_speed, out)
            return np.where(ref >= 0, speed[np.clip(ref, 0, None)], out)

        u = ref_speed(self.entry)
        w = ref_speed(self.exit)
        code = self.code
        t = np.zeros(len(code))
        # straights
        st = code <= _STRAIGHT_O
        st &= code >= _STRAIGHT_D
        if st.any():
            is_d = code[st] == _STRAIGHT_D
            inv = np.where(is_d, inv_d, inv_o)
            top = np.where(is_d, top_d, top_o)
            cruise = self.cruise[st]
            top = np.where(np.isnan(cruise), top, np.minimum(cruise, top))
            seg = np.where(is_d, self.cell_m / math.sqrt(2.0), self.cell_m)
            d = self.count[st] * seg
            us, ws = u[st], w[st]
            short = 2.0 * d < np.abs(ws * ws - us * us) * inv * (1 - 1e-12)
            ws = np.where(short, us, ws)
            top = np.maximum(top, np.maximum(us, ws))
            peak2 = d / np.maximum(inv, 1e-300) + (us * us + ws * ws) / 2.0
            tri = (peak2 <= top * top) & (inv > 0)
            peak = np.sqrt(np.maximum(np.maximum(peak2, us * us), ws * ws))
            t_tri = (2.0 * peak - us - ws) * inv
            ramps = (2.0 * top * top - us * us - ws * ws) / 2.0 * inv
            t_trap = (2.0 * top - us - ws) * inv + (d - ramps) / top
            t[st] = np.where(tri, t_tri, t_trap) + oh
        inv_ctx = np.where(self.diag, inv_d, inv_o)
        tu = code >= 0
        if tu.any():
            k = code[tu]
            vk = speed[k]
            dv = np.abs(u[tu] - vk)
            base = ttime[k] + self.legs[k] / vk + dv * inv_ctx[tu] + oh
            t[tu] = base * (1.0 + v["effects.turn_entry_gain"] * dv / vk)
        pv = (code == _PIVOT90) | (code == _PIVOT180)
        if pv.any():
            p = np.where(code[pv] == _PIVOT180, v["pivot.time180_s"], v["pivot.time90_s"])
            t[pv] = p + u[pv] * inv_ctx[pv] + oh + v["effects.pivot_entry_s_per_mps"] * u[pv]
        sp = code == _STOP
        if sp.any():
            t[sp] = u[sp] * inv_ctx[sp] + oh
        return t * (1.0 + v["effects.sag_per_minute"] * self.driving / 60.0)

    def predict(self, v: dict[str, float]) -> "np.ndarray":
        import numpy as np

        return np.bincount(self.group, weights=self.step_times(v), minlength=self.observations)


def _context_label(step: Step, model: TimingModel) -> str:
    """The residual group of a step: its kind and the context that matters for it."""
    op = step.command.op
    kind = turn_kind(op)
    prev = step.previous
    moving_in = prev is not None and (turn_kind(prev.op) is not None or
                                      (prev.op.is_straight and kind is not None))
    if op.is_straight:
        name = "D" if op == Op.DIAGONAL else "F"
        length = "1-2" if step.command.count <= 2 else ("3-7" if step.command.count <= 7 else "8+")
        into = "into turn" if step.next is not None and turn_kind(step.next.op) else "to rest"
        speed = "" if step.command.speed is None else " cruise"
        return f"{name} {length}{speed} {into}"
    if kind is not None:
        if not moving_in:
            return f"{kind} from rest"
        if prev is not None and prev.op.is_straight:
            return f"{kind} out of straight"
        same = turn_kind(prev.op) if prev is not None else None
        if same is not None and math.isclose(model.turn(same).speed, model.turn(kind).speed):
            return f"{kind} after turn"
        return f"{kind} after turn (other speed)"
    if op == Op.STOP:
        return "STOP moving" if moving_in else "STOP at rest"
    name = "U" if op == Op.PIVOT_AROUND else "L/R"
    return f"{name} moving" if (prev is not None and turn_kind(prev.op)) else f"{name} at rest"
