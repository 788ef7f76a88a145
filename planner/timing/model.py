"""The timing model: how long each motion Command takes, in a plain TOML file.

One function, :func:`duration`, answers "how long does this command take here?" for the
fastest-time planner today and for the sim, the emulator and calibration later, so they
cannot disagree. *Here* is a :class:`MotionContext`: the speed the mouse enters the command
with, the speed it must leave a straight with (the entry speed of whatever comes next) and
the previous command.

The model, every part a named number that calibration can fit:

* straights (``F`` orthogonal cells, ``D`` diagonal half-cell-diagonal segments) run a
  trapezoid, or a triangle when too short, from the entry to the exit speed under one
  acceleration and a top speed per kind; a straight may ask for a lower cruise speed
  (``Command.speed``, one of the finite set ``speeds``);
* each smooth turn kind (FS90, F90, F180, F45, F135, FV90) takes ``time_s`` when run at its
  ``speed``, and ``time_s * speed / v`` at another speed ``v``, plus ``legs_m`` of straight
  line inside the command run at that speed; entering a turn at another speed (from a
  standstill, from a turn of another speed) costs the time to change speed, ``|dv| / a``;
* pivot turns take ``pivot90_s`` / ``pivot180_s`` at rest (braking first costs ``v / a``);
* ``STOP`` brakes to rest, ``v / a``;
* every command costs a fixed ``overhead_s`` on top;
* ``quantum_s`` > 0 floors each command's time to a multiple of it (kerikun11's library
  sums integer costs in 2 ms units; its preset keeps that to be comparable);
* a run starts at ``start_speed`` and ends at no more than ``end_speed`` (0 = at rest; the
  kerikun cost model starts and ends its straights at the turn speed).

Units: metres, seconds, m/s, m/s^2. Presets live in ``planner/timing/presets/*.toml``.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from planner.commands import TURN_KINDS, Command, Op, turn_kind
from planner.errors import TimingModelError

PRESET_DIR = Path(__file__).with_name("presets")
FORMAT_VERSION = 1

@dataclass(frozen=True)
class Straight:
    """One kind of straight: acceleration (= deceleration) and top speed."""

    accel: float      # m/s^2; inf = speed changes are instantaneous
    top_speed: float  # m/s


@dataclass(frozen=True)
class Turn:
    """One smooth turn kind: its time when run at ``speed``; ``legs_m`` of straight line inside
    the command (run at the same speed)."""

    time_s: float
    speed: float
    legs_m: float = 0.0

    def time_at(self, speed: float) -> float:
        """The turn's time at another speed: a fixed path, so time scales as 1 / speed."""
        return (self.time_s * self.speed + self.legs_m) / speed


@dataclass(frozen=True)
class MotionContext:
    """Where a command runs: entry speed, the exit speed asked of a straight, the previous
    command (``None`` at the start of a run), and whether the mouse is on a diagonal."""

    entry_speed: float = 0.0
    exit_speed: float = 0.0
    previous: Command | None = None
    diagonal: bool = False


@dataclass(frozen=True)
class TimingModel:
    """A complete timing model. Build from TOML with :func:`load_timing` / :func:`from_dict`."""

    name: str
    cell_m: float
    orthogonal: Straight
    diagonal: Straight
    turns: tuple[tuple[str, Turn], ...]
    pivot90_s: float
    pivot180_s: float
    start_speed: float = 0.0
    end_speed: float = 0.0
    speeds: tuple[float, ...] = ()
    overhead_s: float = 0.0
    quantum_s: float = 0.0
    description: str = ""
    _turn_map: Mapping[str, Turn] = field(init=False, repr=False, compare=False, hash=False)
    #: the TOML file it was read from, as the user gave it (None for a preset or a model
    #: built in code): errors about the model name the file a user can edit
    source: str | None = field(default=None, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "turns", tuple((str(k), t) for k, t in self.turns))
        object.__setattr__(self, "speeds", tuple(sorted(float(v) for v in self.speeds)))
        object.__setattr__(self, "_turn_map", dict(self.turns))
        _validate(self)
        object.__setattr__(self, "_hash", hash(tuple(getattr(self, f.name) for f in fields(self)
                                                       if f.compare)))

    def __hash__(self) -> int:  # cached: planner caches key on the model
        return self._hash  # type: ignore[attr-defined]

    def turn(self, kind: str) -> Turn:
        try:
            return self._turn_map[kind]
        except KeyError:
            if self.source is not None:
                raise TimingModelError("missing: the profile's commands use this turn kind "
                                       "(docs/timing.md)", key=f"turns.{kind}",
                                       path=self.source) from None
            raise TimingModelError(f"timing model {self.name!r} has no {kind} turn") from None

    def has_turn(self, kind: str) -> bool:
        return kind in self._turn_map

    def straight(self, op: Op) -> Straight:
        return self.diagonal if op == Op.DIAGONAL else self.orthogonal

    def segment_m(self, op: Op) -> float:
        """Length of one count of a straight: a cell, or half a cell diagonal (cell / sqrt 2)."""
        return self.cell_m / math.sqrt(2.0) if op == Op.DIAGONAL else self.cell_m

    def entry_speed(self, command: Command | None) -> float:
        """The speed ``command`` wants to be entered with: a turn its speed, the end of the run
        (``None``) the end speed, anything else rest. A straight before it exits at this."""
        if command is None:
            return self.end_speed
        kind = turn_kind(command.op)
        return self.turn(kind).speed if kind else 0.0

    def exit_speed(self, command: Command, entry: float, exit_: float) -> float:
        """The speed after ``command``."""
        if command.op.is_straight:
            return exit_
        kind = turn_kind(command.op)
        return self.turn(kind).speed if kind else 0.0

    def duration(self, command: Command, context: MotionContext) -> float:
        """Seconds ``command`` takes in ``context``: :func:`duration` with this model."""
        return duration(command, context, self)

    def cruise_speeds(self, op: Op) -> tuple[float | None, ...]:
        """The cruise speeds a straight may ask for: ``speeds`` or just the default (None)."""
        return self.speeds if self.speeds else (None,)


def _validate(model: TimingModel) -> None:
    """Every parameter in range; errors name the key as the TOML file writes it."""
    def fail(key: str, reason: str) -> None:
        raise TimingModelError(reason, key=key) from None

    def positive(key: str, value: float, allow_inf: bool = False) -> None:
        if not (value > 0) or (math.isinf(value) and not allow_inf) or math.isnan(value):
            fail(key, f"must be a positive number, not {value:g}")

    positive("cell_m", model.cell_m)
    for label, s in (("orthogonal", model.orthogonal), ("diagonal", model.diagonal)):
        positive(f"{label}.accel", s.accel, allow_inf=True)
        positive(f"{label}.top_speed", s.top_speed)
    positive("pivot.time90_s", model.pivot90_s)
    positive("pivot.time180_s", model.pivot180_s)
    for kind, turn in model.turns:
        if kind not in TURN_KINDS:
            fail(f"turns.{kind}", f"unknown turn kind {kind!r} (known: {', '.join(TURN_KINDS)})")
        positive(f"turns.{kind}.time_s", turn.time_s)
        positive(f"turns.{kind}.speed", turn.speed)
        if not (turn.legs_m >= 0) or math.isinf(turn.legs_m):
            fail(f"turns.{kind}.legs_m", f"must be a finite number >= 0, not {turn.legs_m:g}")
    for v in model.speeds:
        positive("speeds", v)
    for name in ("start_speed", "end_speed", "overhead_s", "quantum_s"):
        value = getattr(model, name)
        if not (value >= 0) or math.isinf(value):
            fail(name, f"must be a finite number >= 0, not {value:g}")


# --------------------------------------------------------------------------- physics

def straight_time(distance: float, entry: float, exit_: float, accel: float, top: float) -> float:
    """Minimum time over ``distance`` from speed ``entry`` to ``exit_`` with acceleration
    (and deceleration) ``accel`` and speed cap ``top`` (raised to ``entry``/``exit_`` if
    below them); ``inf`` when the distance is too short to change speed that much.

    With ``entry == exit_ == vs`` this is kerikun11's formula exactly: a triangle
    ``2 (sqrt(vs^2 + a d) - vs) / a`` below ``d = (vm^2 - vs^2) / a``, else the trapezoid
    ``(a d + (vm - vs)^2) / (a vm)``.
    """
    top = max(top, entry, exit_)
    if math.isinf(accel):
        return distance / top
    if 2.0 * accel * distance < abs(exit_ * exit_ - entry * entry) * (1 - 1e-12):
        return math.inf
    if entry == exit_:
        vs = entry
        if distance < (top * top - vs * vs) / accel:
            return 2.0 * (math.sqrt(vs * vs + accel * distance) - vs) / accel
        return (accel * distance + (top - vs) ** 2) / (accel * top)
    peak2 = (2.0 * accel * distance + entry * entry + exit_ * exit_) / 2.0
    if peak2 <= top * top:
        peak = math.sqrt(max(peak2, entry * entry, exit_ * exit_))
        return (2.0 * peak - entry - exit_) / accel
    ramps = (2.0 * top * top - entry * entry - exit_ * exit_) / (2.0 * accel)
    return (2.0 * top - entry - exit_) / accel + (distance - ramps) / top


def try_duration(command: Command, context: MotionContext, model: TimingModel) -> float:
    """:func:`duration`, but ``inf`` instead of an error for a straight too short to change
    speed as asked (the planner skips such moves)."""
    t = _raw_duration(command, context, model)
    q = model.quantum_s
    if q > 0 and math.isfinite(t):
        return math.floor(t / q + 1e-9) * q
    return t


def _raw_duration(command: Command, context: MotionContext, model: TimingModel) -> float:
    op = command.op
    u = context.entry_speed
    if op.is_straight:
        straight = model.straight(op)
        top = straight.top_speed if command.speed is None else min(command.speed, straight.top_speed)
        t = straight_time(command.count * model.segment_m(op), u, context.exit_speed,
                          straight.accel, top)
        return t + model.overhead_s
    accel = (model.diagonal if context.diagonal else model.orthogonal).accel
    kind = turn_kind(op)
    if kind is not None:
        turn = model.turn(kind)
        return turn.time_at(turn.speed) + _change(u, turn.speed, accel) + model.overhead_s
    if op == Op.STOP:
        return _change(u, 0.0, accel) + model.overhead_s
    base = model.pivot180_s if op == Op.PIVOT_AROUND else model.pivot90_s
    return base + _change(u, 0.0, accel) + model.overhead_s


def _change(u: float, v: float, accel: float) -> float:
    return 0.0 if u == v or math.isinf(accel) else abs(u - v) / accel


def duration(command: Command, context: MotionContext, model: TimingModel) -> float:
    """Seconds ``command`` takes in ``context`` under ``model``.

    Raises :class:`TimingModelError` for a straight too short for the speed change asked
    or a turn kind the model lacks."""
    t = try_duration(command, context, model)
    if math.isinf(t):
        raise TimingModelError(
            f"{command.text}: {command.count * model.segment_m(command.op):.3f} m is too short to go "
            f"from {context.entry_speed:g} to {context.exit_speed:g} m/s under {model.name!r}")
    return t


# --------------------------------------------------------------------------- files

_TOP_KEYS = {"format": False, "name": False, "description": False, "cell_m": True,
             "start_speed": False, "end_speed": False, "speeds": False, "overhead_s": False,
             "quantum_s": False, "orthogonal": True, "diagonal": True, "pivot": True,
             "turns": False}
"""Top-level keys of a timing model file, and whether each is required (docs/timing.md)."""


def _table(data: Mapping[str, Any], key: str, label: str, keys: Mapping[str, bool]) -> Mapping[str, Any]:
    """The sub-table ``data[key]`` checked against ``keys`` (name -> required)."""
    full = f"{label}.{key}" if label else key
    table = data.get(key, {})
    if not isinstance(table, Mapping):
        raise TimingModelError("must be a table", key=full)
    inside = f"{full}." if full else ""  # top-level keys are named bare (cell_m, not .cell_m)
    for extra in sorted(set(table) - set(keys)):
        raise TimingModelError(f"unknown key (known here: {', '.join(keys)})", key=f"{inside}{extra}")
    for name, required in keys.items():
        if required and name not in table:
            raise TimingModelError("missing (required)", key=f"{inside}{name}")
    return table


def _number(table: Mapping[str, Any], key: str, label: str, default: float | None = None) -> float:
    """``table[key]`` as a float; the error names the key as written in the file."""
    full = f"{label}.{key}" if label else key
    if key not in table:
        if default is None:
            raise TimingModelError("missing (required)", key=full)
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TimingModelError(f"{value!r} is not a number", key=full)
    return float(value)


def from_dict(data: Mapping[str, Any], *, name: str | None = None) -> TimingModel:
    """A model from the parsed TOML table (every key: docs/timing.md)."""
    version = data.get("format", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise TimingModelError(f"format {version!r} is not {FORMAT_VERSION}", key="format")
    _table({"": data}, "", "", _TOP_KEYS)
    straight_keys = {"accel": True, "top_speed": True}
    orthogonal = _table(data, "orthogonal", "", straight_keys)
    diagonal = _table(data, "diagonal", "", straight_keys)
    pivot = _table(data, "pivot", "", {"time90_s": True, "time180_s": True})
    turn_tables = _table(data, "turns", "", {kind: False for kind in TURN_KINDS})
    turns = []
    for kind in turn_tables:
        table = _table(turn_tables, kind, "turns", {"time_s": True, "speed": True, "legs_m": False})
        label = f"turns.{kind}"
        turns.append((kind, Turn(_number(table, "time_s", label), _number(table, "speed", label),
                                 _number(table, "legs_m", label, 0.0))))
    speeds = data.get("speeds", [])
    if not isinstance(speeds, list):
        raise TimingModelError(f"{speeds!r} is not a list of numbers", key="speeds")
    return TimingModel(
        name=str(data.get("name", name or "unnamed")),
        description=str(data.get("description", "")),
        cell_m=_number(data, "cell_m", ""),
        orthogonal=Straight(_number(orthogonal, "accel", "orthogonal"),
                            _number(orthogonal, "top_speed", "orthogonal")),
        diagonal=Straight(_number(diagonal, "accel", "diagonal"),
                          _number(diagonal, "top_speed", "diagonal")),
        turns=tuple(turns),
        pivot90_s=_number(pivot, "time90_s", "pivot"),
        pivot180_s=_number(pivot, "time180_s", "pivot"),
        start_speed=_number(data, "start_speed", "", 0.0),
        end_speed=_number(data, "end_speed", "", 0.0),
        speeds=tuple(_number({"speeds": v}, "speeds", "") for v in speeds),
        overhead_s=_number(data, "overhead_s", "", 0.0),
        quantum_s=_number(data, "quantum_s", "", 0.0),
    )


def key_line(text: str, key: str | None) -> int | None:
    """The 1-based line of the TOML file ``text`` where the dotted ``key`` is written
    (its table header for a table), or None where it is not written (a missing key)."""
    if not key:
        return None
    *tables, leaf = key.split(".")
    wanted = ".".join(tables)
    current = ""
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if line.startswith("[") and line.endswith("]"):
            current = line.strip("[] ")
            if current == key:
                return number
            continue
        if "=" in line and current == wanted and line.split("=", 1)[0].strip().strip('"') == leaf:
            return number
    return None


def to_dict(model: TimingModel) -> dict[str, Any]:
    """The TOML table of ``model`` (inverse of :func:`from_dict`)."""
    return {
        "format": FORMAT_VERSION,
        "name": model.name,
        "description": model.description,
        "cell_m": model.cell_m,
        "start_speed": model.start_speed,
        "end_speed": model.end_speed,
        "speeds": list(model.speeds),
        "overhead_s": model.overhead_s,
        "quantum_s": model.quantum_s,
        "orthogonal": {"accel": model.orthogonal.accel, "top_speed": model.orthogonal.top_speed},
        "diagonal": {"accel": model.diagonal.accel, "top_speed": model.diagonal.top_speed},
        "pivot": {"time90_s": model.pivot90_s, "time180_s": model.pivot180_s},
        "turns": {kind: {"time_s": t.time_s, "speed": t.speed, "legs_m": t.legs_m}
                  for kind, t in model.turns},
    }


def loads_timing(text: str, *, name: str | None = None, path: str | None = None) -> TimingModel:
    """A model from TOML text; errors name ``path`` (when given), the line and the key."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        # tomllib puts the place at the end, "(at line 17, column 9)"; say it as file:line:col
        where = re.search(r"\s*\(at line (\d+), column (\d+)\)$", str(error))
        if where is None or path is None:
            raise TimingModelError(f"bad TOML: {error}", path=path) from None
        raise TimingModelError(f"bad TOML: {str(error)[:where.start()]}", path=path,
                               line=int(where.group(1)), column=int(where.group(2))) from None
    try:
        return from_dict(data, name=name)
    except TimingModelError as error:
        if path is None:
            raise
        raise error.located(path, key_line(text, error.key)) from None


def dumps_timing(model: TimingModel) -> str:
    """TOML text for ``model`` (a small writer: tables of numbers, strings, number lists)."""
    return _toml(to_dict(model))


def save_timing(model: TimingModel, path: str | os.PathLike[str]) -> None:
    Path(path).write_text(dumps_timing(model), encoding="utf-8")


@lru_cache(maxsize=32)
def _load_cached(path: str, mtime: float) -> TimingModel:
    text = Path(path).read_text(encoding="utf-8")
    return loads_timing(text, name=Path(path).stem, path=_shown(path))


def _shown(path: str) -> str:
    """A path as the user would write it: relative to the working folder when inside it."""
    relative = os.path.relpath(path)
    return path if relative.startswith("..") else relative


def preset_names() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in PRESET_DIR.glob("*.toml")))


def load_timing(preset_or_path: str | os.PathLike[str]) -> TimingModel:
    """A preset by name (``stuart``, ``kerikun-halfsize``, ``classic``) or a TOML file."""
    text = str(preset_or_path)
    preset = PRESET_DIR / f"{text}.toml"
    is_preset = os.sep not in text and preset.is_file()
    path = preset if is_preset else Path(text)
    try:
        model = _load_cached(str(path.resolve()), path.stat().st_mtime)
        return model if is_preset else replace(model, source=text)
    except (FileNotFoundError, IsADirectoryError, PermissionError) as error:
        raise TimingModelError(
            f"neither a timing preset ({', '.join(preset_names())}) nor a readable file: "
            f"{error.strerror}", path=text) from None
    except UnicodeDecodeError:
        raise TimingModelError("not UTF-8 text", path=text) from None


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _toml(table: Mapping[str, Any], prefix: str = "") -> str:
    lines = []
    scalars = [(k, v) for k, v in table.items() if not isinstance(v, Mapping)]
    if prefix and scalars:
        lines += ["", f"[{prefix}]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in scalars]
    for k, v in table.items():
        if isinstance(v, Mapping):
            lines.append(_toml(v, f"{prefix}.{k}" if prefix else k).rstrip("\n"))
    return "\n".join(lines) + "\n"


def replace_params(model: TimingModel, **changes: Any) -> TimingModel:
    """A copy with top-level fields changed (calibration's hook)."""
    values = {f.name: getattr(model, f.name) for f in fields(model) if f.init}
    values.update(changes)
    return TimingModel(**values)
