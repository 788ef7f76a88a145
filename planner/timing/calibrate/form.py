"""Calibration: fit a TimingModel's parameters to measured telemetry (``planner.timing.telemetry``).

The *model form* fitted is the planner's :mod:`planner.timing` model plus three context
effects the planner's model has no slot for (:class:`ContextEffects`):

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

The fit is ``scipy.optimize.least_squares`` on relative residuals (predicted / measured - 1)
with the ``soft_l1`` robust loss; uncertainties are one standard deviation from the Jacobian
at the solution (``s^2 (J^T J)^-1``). A parameter the data does not move is *not excited* and
keeps the base value; one the data cannot tell apart from others already fitted is *aliased*
and keeps the base value; both are reported by name. Residuals are grouped by command kind and
context; a group whose mean residual is far outside its noise is reported as data that
contradicts the model form.

Records: one row per executed command (``source`` ``stream`` or ``program``), or one row per
whole route (``source`` ``route``: ``command`` holds the route's program text, ``measured_s``
its total time; see ``timing_data/README.md``). Consecutive command rows of one file form a
run; a run restarts where the index stops increasing.

``import planner.timing.calibrate`` is light: numpy and scipy load inside :func:`calibrate`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Sequence

from planner.commands import TURN_KINDS, Command, Op, ProgramSyntaxError, parse_program, turn_kind
from planner.errors import PlannerError
from planner.timing.telemetry import SCHEMA_VERSION, TelemetryFormatError, TelemetryRow, read_telemetry
from planner.timing.model import Straight, TimingModel, Turn

if TYPE_CHECKING:
    import numpy as np

ROUTE_SOURCE = "route"
"""``source`` of a whole-route summary record (one row = one route's total time)."""

EFFECT_NAMES = ("turn_entry_gain", "pivot_entry_s_per_mps", "sag_per_minute")

POORLY_DETERMINED = 0.02
"""A fitted parameter whose one-sigma uncertainty exceeds this fraction of its value is
reported as poorly determined."""

CONTRADICTION_PCT = 1.5
"""A residual group whose mean is beyond this many percent (and 4 standard errors) is
reported as contradicting the model form."""


class CalibrationError(PlannerError, ValueError):
    """Telemetry that cannot be calibrated from: names the file (and line) when known."""

    def __init__(self, message: str, *, path: str | None = None, line: int | None = None) -> None:
        self.reason = message
        self.path = path
        self.line = line
        where = "" if path is None else path + (f":{line}" if line is not None else "") + ": "
        super().__init__(where + message)


@dataclass(frozen=True)
class ContextEffects:
    """The fitted effects the planner's TimingModel cannot express (module docstring)."""

    turn_entry_gain: float = 0.0
    pivot_entry_s_per_mps: float = 0.0
    sag_per_minute: float = 0.0


# --------------------------------------------------------------------------- runs

@dataclass(frozen=True)
class Step:
    """One command of a run, in its context (texts as the telemetry writes them)."""

    command: Command
    previous: Command | None
    next: Command | None
    diagonal: bool
    driving_s: float


@dataclass(frozen=True)
class Run:
    """Consecutive records of one run: its steps and what was measured.

    Command runs: one measured duration per step. Route records: ``total_s`` only."""

    path: str
    run_id: str
    robot: str
    source: str
    steps: tuple[Step, ...]
    measured: tuple[float, ...] = ()
    lines: tuple[int, ...] = ()
    total_s: float | None = None

    @property
    def key(self) -> str:
        """``run_id`` plus the first line, unique across the files read."""
        return f"{self.run_id}@{Path(self.path).name}:{self.lines[0] if self.lines else 0}"

    @property
    def measured_total(self) -> float:
        return self.total_s if self.total_s is not None else float(sum(self.measured))

    @property
    def is_route(self) -> bool:
        return self.source == ROUTE_SOURCE


def _parse_one(text: str, where: tuple[str, int], column: str) -> Command | None:
    if not text:
        return None
    try:
        commands = parse_program(text)
    except ProgramSyntaxError as error:
        raise CalibrationError(f"column {column!r}: {error}", path=where[0], line=where[1]) from None
    if len(commands) != 1:
        raise CalibrationError(f"column {column!r}: {text!r} is not one command",
                               path=where[0], line=where[1])
    return commands[0]


def route_steps(program: Sequence[Command]) -> tuple[Step, ...]:
    """The steps of a whole program run from rest, as ``time_program`` runs it."""
    steps = []
    eighths = 0
    for i, command in enumerate(program):
        steps.append(Step(command, program[i - 1] if i else None,
                          program[i + 1] if i + 1 < len(program) else None, eighths % 2 == 1, 0.0))
        eighths += command.op.eighths
    return tuple(steps)


def runs_from_rows(rows: Sequence[TelemetryRow], path: str, *, first_line: int = 2) -> list[Run]:
    """Split one file's rows into runs (checked: schema, positive durations, commands)."""
    runs: list[Run] = []
    current: list[tuple[int, TelemetryRow]] = []

    def close() -> None:
        if current:
            runs.append(_command_run(current, path))
            current.clear()

    for offset, row in enumerate(rows):
        line = first_line + offset
        if row.schema != SCHEMA_VERSION:
            raise CalibrationError(f"telemetry schema {row.schema} is not {SCHEMA_VERSION} (this "
                                   "program reads schema 1 only)", path=path, line=line)
        if not (row.measured_s >= 0) or math.isinf(row.measured_s):
            raise CalibrationError(f"measured_s {row.measured_s!r} is not a duration >= 0",
                                   path=path, line=line)
        if row.source == ROUTE_SOURCE:
            close()
            try:
                program = parse_program(row.command)
            except ProgramSyntaxError as error:
                raise CalibrationError(f"route record: {error}", path=path, line=line) from None
            if not program or row.measured_s <= 0:
                raise CalibrationError("route record needs a program and a total measured_s > 0",
                                       path=path, line=line)
            runs.append(Run(path, row.run_id, row.robot, row.source, route_steps(program),
                            lines=(line,), total_s=row.measured_s))
            continue
        if row.source not in ("stream", "program"):
            raise CalibrationError(f"source {row.source!r} is not stream, program or route",
                                   path=path, line=line)
        last = current[-1][1] if current else None
        if last is not None and (row.index <= last.index or row.source != last.source
                                 or row.run_id != last.run_id):
            close()
        current.append((line, row))
    close()
    return runs


def _command_run(items: Sequence[tuple[int, TelemetryRow]], path: str) -> Run:
    steps: list[Step] = []
    measured: list[float] = []
    lines: list[int] = []
    driving = 0.0
    eighths = 0
    for line, row in items:
        where = (path, line)
        command = _parse_one(row.command, where, "command")
        assert command is not None  # required column, never empty
        if row.crashed:  # partial motion into a wall: nothing after it is a clean measurement
            break
        previous = _parse_one(row.previous, where, "previous")
        following = _parse_one(row.next, where, "next")
        diagonal = bool(row.diagonal) if row.diagonal is not None else eighths % 2 == 1
        steps.append(Step(command, previous, following, diagonal, driving))
        measured.append(row.measured_s)
        lines.append(line)
        driving += row.measured_s
        eighths += command.op.eighths
    first = items[0][1]
    return Run(path, first.run_id, first.robot, first.source, tuple(steps), tuple(measured), tuple(lines))


def read_runs(paths: Iterable[str | os.PathLike[str]], *, robot: str | None = None) -> list[Run]:
    """The runs of telemetry CSVs; errors name the file and line. Every record must be of one
    robot: ``robot`` when given, else the first file's."""
    runs: list[Run] = []
    seen_robot = robot
    for raw in paths:
        path = str(raw)
        try:
            rows = read_telemetry(path)
        except FileNotFoundError:
            raise CalibrationError("no such telemetry file", path=path) from None
        except IsADirectoryError:
            raise CalibrationError("is a folder; give the CSV files in it", path=path) from None
        except (PermissionError, OSError) as error:
            raise CalibrationError(f"cannot read: {error.strerror or error}", path=path) from None
        except UnicodeDecodeError:
            raise CalibrationError("not UTF-8 text (is it a telemetry CSV?)", path=path) from None
        except TelemetryFormatError as error:
            located = CalibrationError(_located(str(error), path))
            located.path = path
            raise located from None
        if not rows:
            raise CalibrationError("no telemetry records (empty file, or a header only)", path=path)
        for offset, row in enumerate(rows):
            if seen_robot is None:
                seen_robot = row.robot
            elif row.robot != seen_robot:
                raise CalibrationError(
                    f"record of robot {row.robot!r}, not {seen_robot!r}: calibrate one robot at a time",
                    path=path, line=offset + 2)
        runs += runs_from_rows(rows, path)
    return runs


def _located(message: str, path: str) -> str:
    return message if message.startswith(path) else f"{path}: {message}"


# --------------------------------------------------------------------------- parameters

@dataclass(frozen=True)
class Estimate:
    """One parameter: its fitted (or kept) value, one-sigma uncertainty, base value, status.

    ``status``: ``fitted``; ``not excited`` (no record depends on it); ``aliased`` (the records
    cannot tell it apart from the fitted ones); ``at bound`` (fitted, but pushed to the edge of
    its allowed range)."""

    name: str
    value: float
    sigma: float | None
    base: float
    status: str
    note: str = ""

    @property
    def relative_sigma(self) -> float | None:
        if self.sigma is None or not self.value or math.isinf(self.value):
            return None
        return abs(self.sigma / self.value)

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, "value": self.value, "sigma": self.sigma, "base": self.base,
                "status": self.status, "note": self.note}


@dataclass(frozen=True)
class KindResidual:
    """Relative residuals (predicted / measured - 1) of one command kind in one context."""

    kind: str
    count: int
    mean_pct: float
    rms_pct: float
    stderr_pct: float
    contradicts: bool

    def as_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "count": self.count, "mean_pct": round(self.mean_pct, 4),
                "rms_pct": round(self.rms_pct, 4), "stderr_pct": round(self.stderr_pct, 4),
                "contradicts": self.contradicts}


@dataclass(frozen=True)
class RouteCheck:
    """A whole run predicted by the fitted model against its measured time."""

    run: str
    path: str
    commands: int
    predicted_s: float
    measured_s: float

    @property
    def error_pct(self) -> float:
        return 100.0 * (self.predicted_s / self.measured_s - 1.0)

    def as_json(self) -> dict[str, Any]:
        return {"run": self.run, "file": self.path, "commands": self.commands,
                "predicted_s": round(self.predicted_s, 6), "measured_s": round(self.measured_s, 6),
                "error_pct": round(self.error_pct, 4)}


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`calibrate`."""

    model: TimingModel
    effects: ContextEffects
    parameters: tuple[Estimate, ...]
    residuals: tuple[KindResidual, ...]
    r_squared: float | None
    rms_pct: float
    observations: int
    runs: int
    holdout: tuple[RouteCheck, ...]
    messages: tuple[str, ...]
    points: tuple[tuple[str, float, float], ...] = field(repr=False, default=())
    """(kind, predicted_s, measured_s) of every fitted record, for a picture."""

    @property
    def contradictions(self) -> tuple[KindResidual, ...]:
        return tuple(r for r in self.residuals if r.contradicts)

    @property
    def holdout_error_pct(self) -> float | None:
        """The largest absolute hold-out route error, percent (None without a hold-out)."""
        return max((abs(c.error_pct) for c in self.holdout), default=None)

    def parameter(self, name: str) -> Estimate:
        for estimate in self.parameters:
            if estimate.name == name:
                return estimate
        raise KeyError(name)

    def as_json(self) -> dict[str, Any]:
        return {"parameters": [p.as_json() for p in self.parameters],
                "effects": {k: getattr(self.effects, k) for k in EFFECT_NAMES},
                "residuals": [r.as_json() for r in self.residuals],
                "r_squared": self.r_squared, "rms_pct": round(self.rms_pct, 4),
                "observations": self.observations, "runs": self.runs,
                "holdout": [c.as_json() for c in self.holdout],
                "holdout_error_pct": self.holdout_error_pct,
                "messages": list(self.messages)}


# The parameter vector. Each entry: (name, transform) with transform "log" (positive),
# "inv" (accel as 1/accel >= 0, inf = 0) or "lin" (bounded linear).
_LIN_BOUNDS = {"overhead_s": (0.0, 2.0), "effects.turn_entry_gain": (-0.5, 5.0),
               "effects.pivot_entry_s_per_mps": (-2.0, 20.0), "effects.sag_per_minute": (-0.5, 1.0)}
_LOG_RANGE = math.log(20.0)
_INV_MAX = 1.0 / 0.02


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


# --------------------------------------------------------------------------- the fit

@dataclass(frozen=True)
class _Fit:
    names: tuple[str, ...]
    x: Any
    jac: Any
    residuals: Any
    active: Any


def _values(names: Sequence[str], x: Any, fixed: dict[str, float]) -> dict[str, float]:
    values = dict(fixed)
    for name, xi in zip(names, x):
        kind = _transform(name)
        values[name] = math.exp(xi) if kind == "log" else float(xi)
    return values


def _x0(names: Sequence[str], internal: dict[str, float]) -> list[float]:
    out = []
    for name in names:
        value = internal[name]
        out.append(math.log(value) if _transform(name) == "log" else value)
    return out


def _bounds(names: Sequence[str], x0: Sequence[float]) -> tuple[list[float], list[float]]:
    lo, hi = [], []
    for name, xi in zip(names, x0):
        kind = _transform(name)
        if kind == "log":
            lo.append(xi - _LOG_RANGE)
            hi.append(xi + _LOG_RANGE)
        elif kind == "inv":
            lo.append(0.0)
            hi.append(_INV_MAX)
        else:
            lo.append(_LIN_BOUNDS[name][0])
            hi.append(_LIN_BOUNDS[name][1])
    return lo, hi


def _internal(model: TimingModel, effects: ContextEffects, names: Sequence[str]) -> dict[str, float]:
    """Every parameter in the fit's units: accelerations as inverses (inf -> 0)."""
    values = {}
    for name in parameter_names(model, effects=True):
        value = base_value(model, effects, name)
        values[name] = (0.0 if math.isinf(value) else 1.0 / value) if name.endswith(".accel") else value
    return values


def _jacobian(design: _Design, names: Sequence[str], x0: Sequence[float], fixed: dict[str, float]) -> "np.ndarray":
    """d(relative residual)/dx by central differences (the design is cheap to evaluate)."""
    import numpy as np

    x = np.asarray(x0, dtype=float)
    columns = []
    for j in range(len(x)):
        h = 1e-6 * max(1.0, abs(x[j]))
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        if _transform(names[j]) == "inv":
            down[j] = max(down[j], 0.0)
        f_up = design.predict(_values(names, up, fixed)) / design.measured
        f_down = design.predict(_values(names, down, fixed)) / design.measured
        columns.append((f_up - f_down) / (up[j] - down[j]))
    return np.column_stack(columns) if columns else np.zeros((design.observations, 0))


def _select(design: _Design, names: Sequence[str], internal: dict[str, float]
            ) -> tuple[list[str], dict[str, str]]:
    """The parameters the data determines, in priority order, and why each other one is not.

    Excitation and rank are judged at the base values, and again with the accelerations
    finite (an infinite base acceleration hides how the data would move it)."""
    import numpy as np

    probe = dict(internal)
    for name in names:
        if name.endswith(".accel") and probe[name] == 0.0:
            top = probe[name.replace("accel", "top_speed")]
            probe[name] = 1.0 / max(top * 4.0, 1e-3)   # a plausible finite acceleration
    x = _x0(names, probe)
    jac = _jacobian(design, names, x, probe)
    norms = np.linalg.norm(jac, axis=0) if jac.size else np.zeros(len(names))
    reasons: dict[str, str] = {}
    chosen: list[int] = []
    scale = max(float(norms.max()) if norms.size else 0.0, 1e-300)
    for j, name in enumerate(names):
        if norms[j] <= 1e-9 * scale or norms[j] == 0.0:
            reasons[name] = "not excited: no record depends on it"
            continue
        trial = chosen + [j]
        if len(trial) > design.observations:
            reasons[name] = (f"aliased: {design.observations} record(s) cannot determine more than "
                             f"{len(chosen)} parameter(s)")
            continue
        block = jac[:, trial] / norms[trial]
        singular = np.linalg.svd(block, compute_uv=False)
        if singular[-1] < 1e-6 * singular[0]:
            # which fitted parameters it duplicates: the largest weights of the null vector
            _, _, vt = np.linalg.svd(block)
            null = vt[-1]
            partners = [names[trial[i]] for i in np.argsort(-np.abs(null[:-1]))[:3]
                        if abs(null[i]) > 0.05]
            reasons[name] = "aliased: the records cannot tell it apart from " + (", ".join(partners) or "the others")
            continue
        chosen.append(j)
    return [names[j] for j in chosen], reasons


def _fit(design: _Design, names: Sequence[str], internal: dict[str, float]) -> _Fit:
    """The robust fit, with BLAS on one thread: its small SVDs only slow down when threaded."""
    import scipy.optimize  # noqa: F401 - loaded first: the limit applies to loaded BLAS only
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _fit_unthreaded(design, names, internal)


def _fit_unthreaded(design: _Design, names: Sequence[str], internal: dict[str, float]) -> _Fit:
    import numpy as np
    from scipy.optimize import least_squares

    fixed = {k: v for k, v in internal.items() if k not in names}
    x0 = _x0(names, internal)
    lo, hi = _bounds(names, x0)
    x0 = [min(max(xi, l), h) for xi, l, h in zip(x0, lo, hi)]

    def residual(x: np.ndarray) -> np.ndarray:
        return design.predict(_values(names, x, fixed)) / design.measured - 1.0

    if not names:
        r = residual(np.array([]))
        return _Fit((), np.array([]), np.zeros((len(r), 0)), r, np.array([], dtype=bool))
    # a first plain least-squares pass finds the basin; the robust pass then down-weights outliers
    first = least_squares(residual, x0, bounds=(lo, hi), x_scale="jac", method="trf",
                          ftol=1e-12, xtol=1e-10, gtol=1e-12, max_nfev=200)
    scale = max(1.4826 * float(np.median(np.abs(first.fun - np.median(first.fun)))), 1e-4)
    result = least_squares(residual, first.x, bounds=(lo, hi), x_scale="jac", method="trf",
                           loss="soft_l1", f_scale=2.0 * scale, ftol=1e-12, xtol=1e-10, gtol=1e-12, max_nfev=200)
    x = result.x
    active = (np.isclose(x, lo, atol=1e-9) & (np.array([_transform(n) for n in names]) != "inv")) | \
        np.isclose(x, hi, atol=1e-9)
    return _Fit(tuple(names), x, _jacobian(design, names, x, fixed), residual(x), active)


def _flat_at_solution(fit: _Fit) -> list[str]:
    import numpy as np

    if not fit.names:
        return []
    norms = np.linalg.norm(fit.jac, axis=0)
    scale = float(norms.max()) or 1.0
    return [name for name, norm in zip(fit.names, norms) if norm <= 1e-7 * scale]


def _estimates(fit: _Fit, names_all: Sequence[str], reasons: dict[str, str], internal: dict[str, float],
               model: TimingModel, base_effects: ContextEffects, dof: int) -> tuple[list[Estimate], dict[str, float]]:
    import numpy as np

    values = _values(fit.names, fit.x, {})
    sigmas: dict[str, float | None] = {n: None for n in fit.names}
    if fit.names and dof > 0:
        s2 = float(np.sum(fit.residuals ** 2)) / dof
        try:
            cov = np.linalg.pinv(fit.jac.T @ fit.jac) * s2
            for j, name in enumerate(fit.names):
                sx = math.sqrt(max(cov[j, j], 0.0))
                kind = _transform(name)
                sigmas[name] = values[name] * sx if kind == "log" else sx
        except np.linalg.LinAlgError:
            pass
    out: list[Estimate] = []
    public: dict[str, float] = {}
    for name in names_all:
        base = base_value(model, base_effects, name)
        if name in fit.names:
            value, sigma = values[name], sigmas[name]
            if name.endswith(".accel"):  # back from the inverse
                inv = value
                value = math.inf if inv <= 1e-9 else 1.0 / inv
                sigma = None if sigma is None or inv <= 0 else sigma / (inv * inv)
            j = fit.names.index(name)
            status, note = "fitted", ""
            if fit.active[j]:
                status, note = "at bound", "pushed to the edge of its range: the model form may not fit the data"
            elif sigma is None and dof <= 0:
                note = "exact fit: as many parameters as records, no uncertainty"
        else:
            value, sigma = base, None
            status, note = reasons[name].split(":", 1)[0], reasons[name].split(":", 1)[1].strip()
            note += "; kept at the base model's value"
        out.append(Estimate(name, value, sigma, base, status, note))
        public[name] = value
    return out, public


def _group_residuals(design: _Design, rel: "np.ndarray") -> list[KindResidual]:
    import numpy as np

    out = []
    labels = np.array(design.labels)
    # the noise of one record: robust spread of all residuals (a few groups off the form do
    # not inflate it), a floor under each group's own spread, which is unreliable when small
    noise = 1.4826 * float(np.median(np.abs(rel - np.median(rel)))) * 100.0
    for label in sorted(set(design.labels)):
        r = rel[labels == label] * 100.0
        n = len(r)
        mean = float(r.mean())
        rms = float(np.sqrt(np.mean(r * r)))
        own = float(r.std(ddof=1)) if n > 1 else math.inf
        se = max(own, noise) / math.sqrt(n)
        contradicts = n >= 5 and abs(mean) > max(4.0 * se, CONTRADICTION_PCT)
        out.append(KindResidual(label, n, mean, rms, se, contradicts))
    return out


def calibrate(runs: Sequence[Run], model: TimingModel, *, effects: bool = True,
              holdout: Sequence[Run] = (), leave_one_out: bool = True) -> Calibration:
    """Fit ``model``'s parameters (and, with ``effects``, the context effects) to ``runs``.

    ``holdout``: whole runs kept out of the fit, predicted by the fitted model and compared
    with their measured totals. Without one and with ``leave_one_out``, each run is held out
    in turn (refitted without it) where the rest still determines the same parameters."""
    import numpy as np

    runs = [run for run in runs if run.steps]
    if not runs:
        raise CalibrationError("no usable records to fit (every run is empty or crashed at once)")
    if model.quantum_s > 0:
        raise CalibrationError(f"model {model.name!r} has quantum_s > 0 (durations floored to a grid): "
                               "the fit needs a continuous model; give a --model without quantum_s")
    base_effects = ContextEffects()
    design = _Design(runs, model)
    if np.any(design.measured <= 0):
        bad = int(np.argmax(design.measured <= 0))
        run = runs[design.run_of_obs[bad]]
        raise CalibrationError("a record measured 0 s: a telemetry glitch or a command the board "
                               "did not run; remove it", path=run.path, line=run.lines[0] if run.lines else None)
    names_all = parameter_names(model, effects=effects)
    internal = _internal(model, base_effects, names_all)
    for name in parameter_names(model, effects=True):
        if name not in names_all:
            internal[name] = 0.0
    chosen, reasons = _select(design, names_all, internal)
    fit = _fit(design, chosen, internal)
    flat = _flat_at_solution(fit)
    if flat:  # the data stops depending on these at the solution (a speed under a cap, ...)
        for name in flat:
            reasons[name] = ("not excited: at the fitted values no record depends on it "
                             "(another limit governs these records)")
        chosen = [n for n in chosen if n not in flat]
        fit = _fit(design, chosen, internal)
    dof = design.observations - len(chosen)
    estimates, public = _estimates(fit, names_all, reasons, internal, model, base_effects, dof)
    fitted, fitted_effects = with_values(model, public)
    values = _values(fit.names, fit.x, {k: v for k, v in internal.items() if k not in fit.names})
    predicted = design.predict(values)
    rel = predicted / design.measured - 1.0
    groups = _group_residuals(design, rel)
    ss_res = float(np.sum((predicted - design.measured) ** 2))
    ss_tot = float(np.sum((design.measured - design.measured.mean()) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 and design.observations > 1 else None
    messages = _messages(estimates, groups, design, rel, effects)
    checks: list[RouteCheck] = []
    if holdout:
        checks = predict_runs(holdout, model, values)
    elif leave_one_out and len(runs) > 1:
        checks, skipped = _leave_one_out(runs, model, names_all, internal, chosen)
        if skipped:
            messages.append(f"hold-out: {skipped} run(s) not held out in turn: without them the rest "
                            "does not determine the same parameters")
    if not checks and not (leave_one_out and len(runs) > 1 and not holdout):
        messages.append("hold-out: none (give whole routes kept out of the fit to check predictions)")
    points = tuple((label, float(p), float(m)) for label, p, m in zip(design.labels, predicted, design.measured))
    return Calibration(fitted, fitted_effects, tuple(estimates), tuple(groups), r2,
                       float(np.sqrt(np.mean(rel * rel)) * 100.0), design.observations, len(runs),
                       tuple(checks), tuple(messages), points)


def predict_runs(runs: Sequence[Run], model: TimingModel, values: dict[str, float] | None = None,
                 effects: ContextEffects | None = None) -> list[RouteCheck]:
    """Each run's total predicted under the form with ``values`` (internal units), or under
    ``model`` and ``effects`` when ``values`` is None."""
    runs = [run for run in runs if run.steps]
    if not runs:
        return []
    design = _Design(runs, model)
    if values is None:
        values = _internal(model, effects or ContextEffects(), ())
        for name in EFFECT_NAMES:
            values[f"effects.{name}"] = getattr(effects or ContextEffects(), name)
    times = design.step_times(values)
    return [RouteCheck(run.key, run.path, len(run.steps), float(times[a:b].sum()), run.measured_total)
            for run, (a, b) in zip(runs, design.run_steps)]


def _leave_one_out(runs: Sequence[Run], model: TimingModel, names_all: Sequence[str],
                   internal: dict[str, float], chosen: Sequence[str]) -> tuple[list[RouteCheck], int]:
    checks: list[RouteCheck] = []
    skipped = 0
    for i, run in enumerate(runs):
        rest = [r for j, r in enumerate(runs) if j != i]
        design = _Design(rest, model)
        names, _ = _select(design, names_all, internal)
        if list(names) != list(chosen) or design.observations <= len(names):
            skipped += 1
            continue
        fit = _fit(design, names, internal)
        values = _values(fit.names, fit.x, {k: v for k, v in internal.items() if k not in fit.names})
        checks += predict_runs([run], model, values)
    return checks, skipped


def _messages(estimates: Sequence[Estimate], groups: Sequence[KindResidual], design: _Design,
              rel: "np.ndarray", effects: bool) -> list[str]:
    import numpy as np

    messages = []
    unexcited = [e.name for e in estimates if e.status == "not excited"]
    if unexcited:
        messages.append(f"too little data for {', '.join(unexcited)}: no record depends on "
                        f"{'it' if len(unexcited) == 1 else 'them'}; kept at the base model's values")
    for e in estimates:
        if e.status == "aliased":
            messages.append(f"too little data for {e.name}: {e.note}")
        elif e.status == "at bound":
            messages.append(f"data contradicts the model form: {e.name} {e.note}")
        elif e.relative_sigma is not None and e.relative_sigma > POORLY_DETERMINED:
            messages.append(f"too little data for {e.name}: poorly determined, uncertainty "
                            f"{100 * e.relative_sigma:.1f}% of its value")
    for g in groups:
        if g.contradicts:
            messages.append(f"data contradicts the model form: {g.kind} measure {-g.mean_pct:+.1f}% against "
                            f"the fitted model ({g.count} records, noise +-{g.stderr_pct:.1f}%): the form "
                            "has no term for what makes these differ")
    if not effects and design.observations > 10 and np.ptp(design.driving) > 0:
        slope, se = _slope(design.driving, rel)
        span = float(np.ptp(design.driving))
        if abs(slope) > 4 * se and abs(slope * span) * 100 > CONTRADICTION_PCT:
            messages.append(f"data contradicts the model form: durations drift by {-100 * slope * 60:+.2f}% "
                            "per minute of driving (battery sag?), which the form without effects lacks")
    return messages


def _slope(x: "np.ndarray", y: "np.ndarray") -> tuple[float, float]:
    import numpy as np

    xc = x - x.mean()
    denominator = float(np.sum(xc * xc))
    slope = float(np.sum(xc * (y - y.mean())) / denominator)
    resid = y - y.mean() - slope * xc
    se = math.sqrt(float(np.sum(resid * resid)) / max(len(x) - 2, 1) / denominator)
    return slope, se


def calibrate_files(paths: Sequence[str | os.PathLike[str]], model: TimingModel, *,
                    holdout: Sequence[str | os.PathLike[str]] = (), robot: str | None = None,
                    effects: bool = True) -> Calibration:
    """:func:`calibrate` on telemetry files (hold-out files must be of the same robot)."""
    runs = read_runs(paths, robot=robot)
    held = read_runs(holdout, robot=robot or (runs[0].robot if runs else None)) if holdout else []
    return calibrate(runs, model, effects=effects, holdout=held)


def calibrated_description(calibration: Calibration, sources: Sequence[str]) -> str:
    """A description line for the fitted model's file."""
    shown = ", ".join(sources[:3]) + (f" and {len(sources) - 3} more" if len(sources) > 3 else "")
    return (f"calibrated from {calibration.observations} records in {calibration.runs} runs ({shown}); "
            f"rms residual {calibration.rms_pct:.2f}%")


def effects_comment(effects: ContextEffects) -> str:
    """TOML comment lines recording the fitted context effects (the planner cannot use them)."""
    lines = ["# context effects fitted alongside (the planner's timing model has no slot for them):"]
    lines += [f"#   {name} = {getattr(effects, name):.6g}" for name in EFFECT_NAMES]
    return "\n".join(lines) + "\n"
