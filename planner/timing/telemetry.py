"""Telemetry logs: one CSV row per motion command a mouse executed, schema version 1.

Defined here, in the planner layer, because the bridge writes these files (``firmware_bridge``
records what a board or the emulator reports) and calibration reads them, and the planner may
not import the bridge. Files live at ``timing_data/<robot>/<run-id>.csv``; a run appends, and
each row is flushed as it arrives, so a link that dies mid-run loses nothing already received.

The file is RFC 4180 CSV (``csv`` module, ``\\n`` line ends), UTF-8. Its first line is a
comment, ``#`` then the schema and the unit of every column (:data:`UNITS_LINE`), so a file
says what its numbers mean; then one header line naming the columns below in this order.
Readers skip ``#`` lines before the header (files written before the comment line was added
have none, and read the same). Empty cell = not known. Columns:

==================  ======  ================================================================
column              type    meaning
==================  ======  ================================================================
schema              int     this schema's version (1); every row carries it
run_id              str     the run (file stem): ``<UTC yyyymmddThhmmssZ>-<4 hex>`` by default
robot               str     the robot (the folder name)
source              str     ``stream`` (sent live), ``program`` (run from the board's store) or
                            ``route`` (a whole-route summary: timing_data/README.md)
index               int     command index: stream index or position in the stored program
opcode              str     the command's first opcode byte, ``0x`` + 2 hex digits
command             str     the command in program text (``F7``, ``R``, ``F3@0.5``)
previous            str     the command before it in this run (empty for the first)
next                str     the command after it (empty for the last): sets a straight's exit
entry_speed         float   m/s the planner's model expects at the start of the command
exit_speed          float   m/s it expects at the end (a straight's exit; a turn's speed)
diagonal            int     1 when the command starts on a diagonal heading, else 0
predicted_s         float   duration under ``timing`` (planner.timing.duration), seconds
measured_s          float   duration the MCU measured (telemetry duration_ticks / 1000)
start_tick_ms       int     MCU clock at the command's start (ms since its boot)
speed_mm_s          int     measured mean speed reported by the MCU (0: not measured)
position_error_mm   int     measured position error at the end (0: not measured)
x                   int     pose after the command: lattice x in half-cells from the west outer
                            wall (a cell's centre is 2*cell+1, a wall between cells even)
y                   int     pose after the command: lattice y in half-cells from the south wall
heading             int     pose after the command: heading in 45 degree steps clockwise,
                            0 = north, 2 = east, 4 = south, 6 = west (odd: diagonal)
walls               str     walls the board's sensors saw at the end pose, ``NESW`` letters
                            present = wall (absolute directions; only directions it sensed:
                            a real mouse senses front, left and right at a cell centre).
                            Empty: none seen, or not reported. From the telemetry message's
                            ``walls`` byte (protocol SPEC.md section 5), over any link
crashed             int     1 when the command ended against a wall (the run stops there)
timing              str     the timing model the prediction used (preset name or file)
profile             str     the command profile of the program
received_at         float   host wall clock (Unix seconds) when the row arrived
==================  ======  ================================================================

Pose columns are the planner's lattice (see ``planner/maze/lattice.py``): the pose the board reported
in its telemetry (protocol ``x``, ``y``, ``heading``, the same lattice), or, from a board that
reports none, traced by the host from the program and the maze when it knows the maze, else
empty. ``crashed`` is the telemetry's CRASHED flag. (Files written before the board reported
pose and walls have the same columns, so this is still schema 1.)
"""

from __future__ import annotations

import csv
import io
import itertools
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Iterable, Iterator, TextIO

from planner.errors import PlannerError

SCHEMA_VERSION = 1

#: The comment line at the top of every file written: what each column's numbers are in.
UNITS_LINE = (
    f"# micromouse telemetry schema {SCHEMA_VERSION} (planner/timing/telemetry.py); units: "
    "x, y half-cells (cell centre = 2*cell+1, 0 = the west/south outer wall); "
    "heading 45-degree steps clockwise (0 N, 2 E, 4 S, 6 W); "
    "entry_speed, exit_speed m/s; predicted_s, measured_s seconds; start_tick_ms milliseconds "
    "of the MCU clock; speed_mm_s mm/s; position_error_mm mm; received_at Unix seconds; "
    "index count from 0; diagonal, crashed 0/1; walls NESW letters; opcode hex byte")


class TelemetryFormatError(PlannerError, ValueError):
    """A telemetry CSV that does not follow the schema (names file and line)."""


@dataclass(frozen=True)
class TelemetryRow:
    """One executed command (see the module docstring for every column)."""

    run_id: str
    robot: str
    source: str
    index: int
    opcode: str
    command: str
    measured_s: float
    previous: str = ""
    next: str = ""
    entry_speed: float | None = None
    exit_speed: float | None = None
    diagonal: int | None = None
    predicted_s: float | None = None
    start_tick_ms: int | None = None
    speed_mm_s: int = 0
    position_error_mm: int = 0
    x: int | None = None
    y: int | None = None
    heading: int | None = None
    walls: str = ""
    crashed: int = 0
    timing: str = ""
    profile: str = ""
    received_at: float | None = None
    schema: int = SCHEMA_VERSION


COLUMNS: tuple[str, ...] = (
    "schema", "run_id", "robot", "source", "index", "opcode", "command", "previous", "next",
    "entry_speed", "exit_speed", "diagonal", "predicted_s", "measured_s", "start_tick_ms",
    "speed_mm_s", "position_error_mm", "x", "y", "heading", "walls", "crashed", "timing",
    "profile", "received_at")

_TYPES = {f.name: f.type for f in fields(TelemetryRow)}
_INT = {"schema", "index", "diagonal", "start_tick_ms", "speed_mm_s", "position_error_mm", "x",
        "y", "heading", "crashed"}
_FLOAT = {"entry_speed", "exit_speed", "predicted_s", "measured_s", "received_at"}
_REQUIRED = {"run_id", "robot", "source", "index", "opcode", "command", "measured_s"}

assert set(COLUMNS) == set(_TYPES), "COLUMNS and TelemetryRow disagree"


def telemetry_path(root: str | os.PathLike[str], robot: str, run_id: str) -> Path:
    """``root/<robot>/<run_id>.csv``."""
    return Path(root) / robot / f"{run_id}.csv"


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(round(value, 9))
    return str(value)


class TelemetryWriter:
    """Appends rows to one CSV, writing the header when the file is new, flushing every row
    (and ``fsync`` when ``durable``) so nothing received is lost if the process dies."""

    def __init__(self, path: str | os.PathLike[str], *, durable: bool = False) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._file: TextIO = open(self.path, "a", encoding="utf-8", newline="")
        self._csv = csv.writer(self._file, lineterminator="\n")
        self.durable = durable
        self.rows = 0
        if new:
            self._file.write(UNITS_LINE + "\n")
            self._csv.writerow(COLUMNS)
            self._flush()

    def _flush(self) -> None:
        self._file.flush()
        if self.durable:
            os.fsync(self._file.fileno())

    def write(self, row: TelemetryRow) -> None:
        values = asdict(row)
        self._csv.writerow([_cell(values[name]) for name in COLUMNS])
        self._flush()
        self.rows += 1

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "TelemetryWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _parse(name: str, text: str, where: str) -> Any:
    if text == "":
        if name in _REQUIRED:
            raise TelemetryFormatError(f"{where}: column {name!r} is empty")
        return "" if name not in _INT | _FLOAT else (0 if name in ("speed_mm_s", "position_error_mm", "crashed") else None)
    try:
        if name in _INT:
            return int(text)
        if name in _FLOAT:
            return float(text)
    except ValueError:
        raise TelemetryFormatError(f"{where}: column {name!r} is not a number: {text!r}") from None
    return text


def iter_telemetry(source: TextIO, *, path: str = "<telemetry>") -> Iterator[TelemetryRow]:
    """Rows of a telemetry CSV; unknown extra columns are ignored (a later schema may add some),
    missing required ones and a newer schema version are errors."""
    comments = 0
    lines = iter(source)
    first = ""
    for first in lines:            # the units comment (and any other) before the header
        if not first.startswith("#"):
            break
        comments += 1
    else:
        return
    reader = csv.reader(itertools.chain([first], lines))
    try:
        header = next(reader)
    except StopIteration:
        return
    missing = sorted(_REQUIRED - set(header))
    if missing:
        raise TelemetryFormatError(f"{path}:{comments + 1}: telemetry header lacks column {missing[0]!r}")
    for line, values in enumerate(reader, comments + 2):
        if not values:
            continue
        if len(values) != len(header):
            raise TelemetryFormatError(f"{path}:{line}: {len(values)} values for {len(header)} columns")
        cells = dict(zip(header, values))
        where = f"{path}:{line}"
        schema = int(cells.get("schema") or SCHEMA_VERSION)
        if schema > SCHEMA_VERSION:
            raise TelemetryFormatError(f"{where}: telemetry schema {schema} is newer than {SCHEMA_VERSION}")
        kwargs = {name: _parse(name, cells[name], where) for name in COLUMNS if name in cells}
        kwargs["schema"] = schema
        yield TelemetryRow(**kwargs)


def read_telemetry(path: str | os.PathLike[str]) -> list[TelemetryRow]:
    """Every row of the CSV at ``path``."""
    with open(path, encoding="utf-8", newline="") as handle:
        return list(iter_telemetry(handle, path=str(path)))


def read_telemetry_folder(root: str | os.PathLike[str], robot: str | None = None) -> list[TelemetryRow]:
    """Every row of every ``<run>.csv`` under ``root`` (one robot's folder, or all)."""
    base = Path(root) / robot if robot else Path(root)
    rows: list[TelemetryRow] = []
    for path in sorted(base.rglob("*.csv")):
        rows += read_telemetry(path)
    return rows


def dumps_telemetry(rows: Iterable[TelemetryRow], *, units: bool = False) -> str:
    """The CSV text of ``rows`` with the header (for tests and small exports); ``units``: first
    the units comment line, as every file :class:`TelemetryWriter` makes (off by default: the
    text of a file from before that line, which old files and many tests are)."""
    buffer = io.StringIO()
    if units:
        buffer.write(UNITS_LINE + "\n")
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:
        values = asdict(row)
        writer.writerow([_cell(values[name]) for name in COLUMNS])
    return buffer.getvalue()
