"""planner.timing.telemetry: the CSV schema the bridge writes and calibration reads."""

import io

import pytest

from planner.timing.telemetry import (COLUMNS, SCHEMA_VERSION, TelemetryFormatError, TelemetryRow,
                               TelemetryWriter, dumps_telemetry, iter_telemetry, read_telemetry,
                               read_telemetry_folder, telemetry_path)


def row(index, **changes):
    values = dict(run_id="r1", robot="bot", source="stream", index=index, opcode="0x07", command="F7",
                  measured_s=1.5, previous="R", next="L", entry_speed=0.0, exit_speed=0.2, diagonal=0,
                  predicted_s=1.25, start_tick_ms=100 * index, x=1, y=15, heading=0, timing="stuart",
                  profile="pivot", received_at=1.0e9)
    values.update(changes)
    return TelemetryRow(**values)


def test_rows_round_trip_and_every_column_is_documented():
    import planner.timing.telemetry as module

    rows = [row(0), row(1, walls="NW", crashed=1, x=None, y=None, heading=None, predicted_s=None)]
    assert list(iter_telemetry(io.StringIO(dumps_telemetry(rows)))) == rows
    for name in COLUMNS:
        assert f"\n{name} " in module.__doc__, f"column {name} is not documented"


def test_each_row_is_on_disk_before_the_next_arrives(tmp_path):
    path = telemetry_path(tmp_path, "bot", "r1")
    writer = TelemetryWriter(path)
    writer.write(row(0))
    assert read_telemetry(path) == [row(0)]      # readable while the writer is still open
    writer.write(row(1))
    assert [r.index for r in read_telemetry(path)] == [0, 1]
    writer.close()
    with TelemetryWriter(path) as again:         # appending keeps one header
        again.write(row(2))
    assert [r.index for r in read_telemetry(path)] == [0, 1, 2]
    assert [r.index for r in read_telemetry_folder(tmp_path, "bot")] == [0, 1, 2]


def test_bad_files_name_file_and_line(tmp_path):
    text = dumps_telemetry([row(0)])
    with pytest.raises(TelemetryFormatError, match=r"t.csv:2: column 'index' is not a number"):
        list(iter_telemetry(io.StringIO(text.replace(",0,0x07,", ",x,0x07,")), path="t.csv"))
    with pytest.raises(TelemetryFormatError, match="newer"):
        list(iter_telemetry(io.StringIO(text.replace("\n1,", f"\n{SCHEMA_VERSION + 1},")), path="t.csv"))
    with pytest.raises(TelemetryFormatError, match="lacks column 'command'"):
        list(iter_telemetry(io.StringIO("schema,index\n1,0\n"), path="t.csv"))


def test_unknown_extra_columns_are_ignored():
    text = dumps_telemetry([row(0)])
    header, body = text.split("\n", 1)
    extended = header + ",future\n" + body.replace("\n", ",x\n")
    assert list(iter_telemetry(io.StringIO(extended))) == [row(0)]
