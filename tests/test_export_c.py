"""The C99 header: compiled with gcc -std=c99 -Wall -Wextra -Werror, its table replayed and
its integer-only int8 network run on recorded states, against Python."""

from __future__ import annotations

import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import torch

from export_policies import generated, seeded_policy
from requirements import need_tool

torch.set_num_threads(1)
HERE = Path(__file__).parent / "c"
GCC = need_tool("gcc")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]


def build(folder: Path, header_text: str, driver: str) -> Path:
    (folder / "policy.h").write_text(header_text, encoding="ascii")
    exe = folder / driver
    result = subprocess.run([str(GCC), *FLAGS, f"-I{folder}", str(HERE / f"{driver}.c"), "-o", str(exe)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return exe


@pytest.fixture(scope="module")
def policy():
    return seeded_policy(16, iterations=64, seed=16)


def test_the_header_compiles_and_replays_the_rollout(policy, tmp_path: Path) -> None:
    from export.c import header
    from export.quantise import quantise
    from export.table import table_from_policy, table_program
    from planner.rl.evaluate import NetworkAgent, rollout
    from planner.timing import load_timing
    net, meta = policy
    int8 = quantise(net, meta.actions)
    model = load_timing(meta.timing)
    for i, maze in enumerate(generated(16, 3, seed=90)):
        table = table_from_policy(net, meta, maze)
        folder = tmp_path / str(i)
        folder.mkdir()
        exe = build(folder, header(actions=meta.actions, width=16, height=16, table=table, maze=maze, int8=int8),
                    "replay_table")
        printed = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
        actions, outcome = table_program(table, maze)
        assert printed == [*actions, outcome]
        run = rollout(NetworkAgent(net), [maze], model)[0]
        assert tuple(printed[:-1]) == tuple(c.text for c in run.program)
        assert (outcome == "goal") == run.success


def test_a_corrupted_table_array_fails_its_crc_check(policy, tmp_path: Path) -> None:
    from export.c import header
    from export.table import table_from_policy
    net, meta = policy
    maze = generated(16, 1, seed=91)[0]
    text = header(actions=meta.actions, width=16, height=16, table=table_from_policy(net, meta, maze), maze=maze)
    start = text.index("const uint8_t mm_table[MM_TABLE_BYTES] = {")
    line_start = text.index("\n    ", start) + 5
    first = text[line_start:text.index(",", line_start)]
    text = text[:line_start] + str((int(first) + 1) % 3) + text[text.index(",", line_start):]
    exe = build(tmp_path, text, "replay_table")
    result = subprocess.run([str(exe)], capture_output=True, text=True)
    assert result.returncode == 1 and result.stdout.strip() == "crc mismatch"


def test_the_integer_routine_agrees_with_python_int8_on_10000_states(policy, tmp_path: Path) -> None:
    from export.c import header
    from export.quantise import integer_inputs, quantise
    from export.record import record_states
    net, meta = policy
    int8 = quantise(net, meta.actions)
    text = header(actions=meta.actions, width=16, height=16, int8=int8)
    assert "float" not in text and "double" not in text and "malloc" not in text
    exe = build(tmp_path, text, "int8_states")
    states = record_states(generated(16, 30, seed=100), 10_000, seed=4)
    cells, _, x, y, h = integer_inputs(states.observations, 16, 16, len(meta.actions))
    keys, inverse = np.unique(cells, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    data = bytearray(struct.pack("<I", len(keys)))
    order = []
    for k, key in enumerate(keys):
        rows = np.nonzero(inverse == k)[0]
        order.extend(rows)
        data += key.tobytes() + struct.pack("<I", len(rows))
        data += np.stack([x[rows], y[rows], h[rows]], axis=1).astype(np.uint8).tobytes()
    result = subprocess.run([str(exe)], input=bytes(data), capture_output=True, check=True)
    c_actions = np.empty(len(order), np.int64)
    c_actions[np.array(order)] = np.array([int(v) for v in result.stdout.split()])
    python_actions = int8.act(states.observations)
    assert len(c_actions) == 10_000
    assert np.array_equal(c_actions, python_actions)
    assert states.masks[np.arange(10_000), python_actions].all()
