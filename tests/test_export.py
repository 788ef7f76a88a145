"""Export: ONNX graphs, lookup tables, the int8 network, rollout programs and the CLI."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest
from requirements import need_module

need_module("onnx")
need_module("onnxruntime")
need_module("onnxscript")
import torch  # noqa: E402

from export.errors import ExportError, MazeMismatchError  # noqa: E402
from export_policies import generated, policy16, saved, seeded_policy  # noqa: E402
from micromouse.cli import main  # noqa: E402

torch.set_num_threads(1)
logging.getLogger("torch.onnx").setLevel(logging.ERROR)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("export")


@pytest.fixture(scope="module")
def small(folder: Path):
    """A 6x6 policy with its initial costs (many exact ties), saved, and its ONNX file
    written through the CLI (with the CLI's JSON)."""
    policy, meta = seeded_policy(6, iterations=12, seed=6, ties=True)
    path = saved(policy, meta, folder, "small")
    out = folder / "small.onnx"
    import contextlib
    import io
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(["export", str(path), "--format", "onnx", "-o", str(out), "--json"]) == 0
    return policy, meta, path, out, json.loads(buffer.getvalue())


@pytest.fixture(scope="module")
def big(folder: Path):
    """The 16x16 policy and its ONNX file (library call)."""
    from export.onnx import export_onnx
    policy, meta, name = policy16(folder)
    out = folder / "p16.onnx"
    export_onnx(policy, meta, out, source=name)
    return policy, meta, name, out


# --------------------------------------------------------------------------- ONNX

def test_onnx_file_is_one_opset18_graph_with_dynamic_batch_and_metadata(small) -> None:
    import onnx
    policy, meta, _, out, printed = small
    model = onnx.load(str(out))
    assert max(o.version for o in model.opset_import if o.domain in ("", "ai.onnx")) >= 18
    assert not any(t.data_location == onnx.TensorProto.EXTERNAL for t in model.graph.initializer)
    assert not list(out.parent.glob("*.data"))
    batch = model.graph.input[0].type.tensor_type.shape.dim[0]
    assert batch.dim_param and not batch.HasField("dim_value")
    assert [o.name for o in model.graph.output] == ["action", "logits"]
    props = {p.key: p.value for p in model.metadata_props}
    assert props["actions"] == " ".join(meta.actions) and (props["width"], props["height"]) == ("6", "6")
    assert props["timing"] == "classic" and props["profile"] == "pivot"
    assert [f["name"] for f in json.loads(props["observation"])][:2] == ["cell", "heading"]
    assert printed["format"] == "onnx" and printed["file_bytes"] == out.stat().st_size and printed["opset"] >= 18
    assert printed["crc32"].startswith("0x") and printed["size"] == [6, 6]


def test_onnx_acts_as_torch_on_10000_recorded_states(small) -> None:
    from export.onnx import load_onnx
    from export.record import record_states, torch_actions
    policy, meta, _, out, _ = small
    states = record_states(generated(6, 60), 10_000, seed=3)
    expected, logits = torch_actions(policy, states)
    graph = load_onnx(out, size=(6, 6), actions=meta.actions)
    actions, onnx_logits = graph.run(states.observations)
    assert len(actions) == 10_000
    assert np.array_equal(actions, expected)
    assert states.masks[np.arange(len(actions)), actions].all()
    assert np.array_equal(onnx_logits, logits)
    # any batch size: one row and an odd batch give the same answers
    assert graph.run(states.observations[:1])[0][0] == expected[0]
    assert np.array_equal(graph.run(states.observations[5:12])[0], expected[5:12])


@pytest.mark.parametrize("damage", ["cut-1", "cut-half", "cut-header", "flip", "empty"])
def test_a_damaged_onnx_file_is_refused_in_one_line(small, tmp_path: Path, damage: str) -> None:
    from export.onnx import load_onnx
    data = bytearray(small[3].read_bytes())
    if damage == "cut-1":
        data = data[:-1]
    elif damage == "cut-half":
        data = data[:len(data) // 2]
    elif damage == "cut-header":
        data = data[:40]
    elif damage == "flip":
        # a byte in the middle: inside the graph's constants
        data[len(data) // 2] ^= 0x01
    else:
        data = bytearray()
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(bytes(data))
    with pytest.raises(ExportError) as caught:
        load_onnx(bad)
    message = str(caught.value)
    assert "\n" not in message and str(bad) in message


def test_an_onnx_file_for_another_size_or_action_table_is_refused(small) -> None:
    from export.onnx import load_onnx
    out, actions = small[3], small[1].actions
    with pytest.raises(ExportError, match="made for 6x6 mazes, not 16x16"):
        load_onnx(out, size=(16, 16))
    with pytest.raises(ExportError, match="made for action table"):
        load_onnx(out, actions=actions[:-1])


def test_onnx_and_table_drive_the_torch_route_on_contest_mazes(big, corpus: Path) -> None:
    """A sample of the contest 16x16 mazes (bench/bench_export.py --routes runs all of them)."""
    from export.onnx import load_onnx
    from export.table import load_table, save_table, table_from_policy
    from planner.maze.formats import load_maze
    from planner.rl.evaluate import NetworkAgent, rollout
    from planner.timing import load_timing
    policy, meta, _, out = big
    classic = sorted((corpus / "micromouseonline-mazefiles" / "classic").glob("*.txt"))[::100]
    kerikun = sorted((corpus / "kerikun11-micromouse-maze-data" / "data").glob("16MM*.maze"))[::20]
    mazes = [load_maze(p).known() for p in classic + kerikun]
    assert len(mazes) >= 5
    model = load_timing(meta.timing)
    torch_runs = rollout(NetworkAgent(policy), mazes, model, max_steps=64)
    onnx_runs = rollout(load_onnx(out, size=(16, 16), actions=meta.actions), mazes, model, max_steps=64)
    assert [r.program for r in onnx_runs] == [r.program for r in torch_runs]
    for i, maze in enumerate(mazes):
        path = out.parent / f"m{i}.mmlt"
        save_table(table_from_policy(policy, meta, maze), path)
        table = load_table(path, maze=maze, actions=meta.actions)
        assert rollout(table, [maze], model, max_steps=64)[0] == torch_runs[i]


# --------------------------------------------------------------------------- tables

def test_a_16x16_table_is_1_kib_and_replays_the_network(big, folder: Path) -> None:
    from export.table import GOAL, LookupTable, table_from_policy, table_program
    from planner.rl.evaluate import NetworkAgent, rollout
    from planner.timing import load_timing
    policy, meta, _, _ = big
    model = load_timing(meta.timing)
    for maze in generated(16, 4, seed=40):
        table = table_from_policy(policy, meta, maze)
        assert table.table_bytes == 1024 and table.entries.dtype == np.uint8
        data = table.to_bytes()
        assert len(data) == 20 + len(" ".join(meta.actions)) + 1024 + 4
        again = LookupTable.from_bytes(data)
        assert np.array_equal(again.entries, table.entries) and again.actions == table.actions
        gx, gy = sorted(maze.goals)[0]
        assert (table.entries[:, gy, gx] == GOAL).all()
        net = rollout(NetworkAgent(policy), [maze], model)[0]
        assert rollout(table, [maze], model)[0] == net
        actions, outcome = table_program(table, maze)
        assert actions == tuple(c.text for c in net.program)
        if net.success:
            assert outcome == "goal"


@pytest.mark.parametrize("damage", ["truncated", "crc", "size", "actions", "maze", "magic"])
def test_a_bad_table_is_refused_in_one_line(big, tmp_path: Path, damage: str) -> None:
    from export.table import load_table, save_table, table_from_policy
    policy, meta, _, _ = big
    maze, other = generated(16, 2, seed=50)
    path = tmp_path / "t.mmlt"
    data = bytearray(save_table(table_from_policy(policy, meta, maze), path))
    kwargs: dict = {"maze": maze}
    if damage == "truncated":
        path.write_bytes(bytes(data[:-7]))
    elif damage == "crc":
        data[100] ^= 0x40
        path.write_bytes(bytes(data))
    elif damage == "magic":
        path.write_bytes(b"XXXX" + bytes(data[4:]))
    elif damage == "size":
        kwargs = {"size": (8, 8)}
    elif damage == "actions":
        kwargs = {"actions": meta.actions[:-1]}
    else:
        kwargs = {"maze": other}
    with pytest.raises(ExportError) as caught:
        load_table(path, **kwargs)
    message = str(caught.value)
    assert "\n" not in message and str(path) in message
    expected = {"truncated": "truncated", "crc": "corrupt", "magic": "not a micromouse lookup table",
                "size": "made for 16x16 mazes, not 8x8", "actions": "made for action table",
                "maze": "made for the maze of digest"}[damage]
    assert expected in message
    if damage == "maze":
        assert isinstance(caught.value, MazeMismatchError)


# --------------------------------------------------------------------------- int8

def test_int8_weights_are_int8_per_channel_and_agree_with_the_float_policy(big) -> None:
    from export.quantise import agreement, quantise
    policy, meta, _, _ = big
    int8 = quantise(policy, meta.actions)
    assert int8.weights.dtype == np.int8 and len(int8.scales) == 3
    assert (int8.weights.astype(int) <= 127).all() and (int8.weights >= 0).all()
    with torch.no_grad():
        exact = np.concatenate([policy.costs().numpy(), [torch.nn.functional.softplus(policy.raw_heuristic).item()]])
    assert np.allclose(int8.dequantised(), exact, atol=max(int8.scales) / 2 + 1e-9)
    result = agreement(int8, policy, generated(16, 6, seed=60))
    assert result["states"] > 5000
    assert result["rate"] > 0.9


# --------------------------------------------------------------------------- programs and the CLI

def test_export_program_streams_to_the_emulator_and_reaches_the_goal(big, folder: Path, capsys) -> None:
    from export.program import load_program_file, maze_digest
    from planner.maze.formats import dump_maze, load_maze
    policy, meta, name, _ = big
    maze_path = folder / "route.txt"
    maze_path.write_bytes(dump_maze(generated(16, 1, seed=70)[0], "text"))
    out = folder / "route.prog"
    assert main(["export", name, "--format", "program", "--maze", str(maze_path), "-o", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    file = load_program_file(out)
    assert file.planner == "rl" and file.maze_digest == maze_digest(load_maze(maze_path))
    assert printed["program"] == file.program.text and printed["file_bytes"] == out.stat().st_size
    # the same file as `plan --planner rl -o` writes through the plan facade's outcome
    from export.program import dumps_program_file, program_file_from_plan
    from planner.rl.plan import plan_rl
    same = program_file_from_plan(plan_rl(load_maze(maze_path), name), load_maze(maze_path), str(maze_path))
    assert dumps_program_file(same) == out.read_text(encoding="utf-8")
    port = f"emu://?maze={maze_path}&truth=fast&speed=0"
    assert main(["stream", str(out), "--port", port, "--no-log", "--json"]) == 0
    streamed = json.loads(capsys.readouterr().out)
    assert streamed["at_goal"] is True


def test_export_cli_writes_table_and_header_and_refuses_bad_requests(big, folder: Path, capsys) -> None:
    from export.table import load_table
    from planner.maze.formats import dump_maze, load_maze
    _, meta, name, _ = big
    maze_path = folder / "cli.txt"
    maze_path.write_bytes(dump_maze(generated(16, 1, seed=80)[0], "text"))
    table = folder / "cli.mmlt"
    assert main(["export", name, "--format", "table", "--maze", str(maze_path), "-o", str(table), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["table_bytes"] == 1024 and printed["file_bytes"] == table.stat().st_size
    load_table(table, maze=load_maze(maze_path))
    header = folder / "cli.h"
    assert main(["export", name, "--format", "c-header", "-o", str(header)]) == 0
    assert "wrote" in capsys.readouterr().out and "mm_plan" in header.read_text()
    for argv in (["--format", "table", "-o", str(folder / "x.mmlt")],                       # no maze
                 ["--format", "table", "--maze", str(maze_path), "-o", str(folder / "x.txt")],  # suffix
                 ["--format", "onnx", "--timing", "classic", "-o", str(folder / "x.onnx")]):
        assert main(["export", name, *argv, "--json"]) == 2
        error = json.loads(capsys.readouterr().out)
        assert "\n" not in error["error"]
    small = folder / "small6.txt"
    small.write_bytes(dump_maze(generated(6, 1)[0], "text"))
    assert main(["export", name, "--format", "table", "--maze", str(small), "-o", str(folder / "y.mmlt")]) == 2
    assert "trained for 16x16 mazes, not 6x6" in capsys.readouterr().err


def test_export_json_speaks_the_documented_vocabulary(big, small, folder: Path, capsys) -> None:
    from planner.maze.formats import dump_maze
    from test_json_vocabulary import documented_names, keys
    names = documented_names()
    assert set(keys(small[4])) <= names
    name = big[2]
    maze_path = folder / "vocab.txt"
    maze_path.write_bytes(dump_maze(generated(16, 1, seed=81)[0], "text"))
    for fmt, out in (("table", "v.mmlt"), ("c-header", "v.h"), ("program", "v.prog")):
        assert main(["export", name, "--format", fmt, "--maze", str(maze_path), "-o", str(folder / out), "--json"]) == 0
        printed = json.loads(capsys.readouterr().out)
        assert printed["format"] == fmt
        assert set(keys(printed)) <= names, sorted(set(keys(printed)) - names)
