"""A policy on one known maze as a lookup table: the greedy action of every state.

The policy networks of :mod:`planner.rl.policy` choose from the wall map, the cell and the
heading only (the observation's ``speed`` and ``previous`` fields do not reach the
decision), so on a known maze every state the policy can be in is a (cell, heading) and
the whole policy is ``4 * W * H`` bytes: 1 KiB for a 16x16 maze.

Table file format (version 1), binary, little-endian::

    offset  size  field
    0       4     magic b"MMLT"
    4       1     version (1)
    5       1     width W
    6       1     height H
    7       1     actions A (at most 250)
    8       1     headings (4: N, E, S, W)
    9       1     context states per (cell, heading) (1: the policy uses no context)
    10      2     length L of the action table text
    12      8     maze digest (export.program.maze_digest, its 16 hex digits as 8 bytes)
    20      L     action table, ASCII mnemonics separated by one space (L R U F1 .. F15)
    20+L    4WH   entries, index (heading * H + y) * W + x: the action index, or
                  254 (GOAL: a goal cell, the run is over) or 255 (NONE: no action is valid)
    end-4   4     CRC-32 (zlib, ISO-HDLC) of every byte before it

:func:`load_table` refuses a file that is truncated, fails its CRC, or was made for another
maze size, action table or maze, with one line naming the file (never a partial table).
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from export.errors import ExportFileError, ExportMismatchError, MazeMismatchError
from export.onnx import check_fit
from planner.files import write_atomically
from planner.maze import Maze

MAGIC = b"MMLT"
TABLE_VERSION = 1
GOAL = 254
NONE = 255
_HEAD = struct.Struct("<4sBBBBBBH8s")


def state_masks(maze: Maze, n_actions: int) -> np.ndarray:
    """(4, H, W, A) bool: the actions the walls allow in each (heading, y, x), the sim's rule
    (:meth:`planner.rl.sim.BatchSim.action_mask`)."""
    from planner.rl.sim import N_TURNS, TURN_QUARTERS, MazeTables
    tables = MazeTables.of(maze)
    run = tables.run.transpose(2, 0, 1)                       # (4, H, W)
    mask = np.zeros((4, maze.height, maze.width, n_actions), bool)
    for h in range(4):
        for i, q in enumerate(TURN_QUARTERS):
            mask[h, :, :, i] = run[(h + q) % 4] > 0
        k = np.arange(1, n_actions - N_TURNS + 1)
        mask[h, :, :, N_TURNS:] = k[None, None, :] <= run[h][:, :, None]
    return mask


def greedy_entries(values: np.ndarray, mask: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(4, H, W) uint8 entries from action values (4, H, W, A) (higher is better): the first
    best valid action, GOAL on goal cells, NONE where nothing is valid."""
    best = np.where(mask, values, -np.inf).argmax(axis=3).astype(np.uint8)
    best[~mask.any(axis=3)] = NONE
    best[:, goal] = GOAL
    return best


def network_entries(policy: Any, maze: Maze) -> np.ndarray:
    """(4, H, W) uint8: the torch policy's greedy action in every state of ``maze`` (the
    choice of :class:`planner.rl.evaluate.NetworkAgent`: argmax of the masked Q)."""
    import torch

    from planner.rl.observation import maze_features
    from planner.rl.sim import MazePool, MazeTables
    known = maze.known()
    with torch.no_grad():
        q = policy.plan(torch.as_tensor(maze_features(MazePool.of([known]))))[0][0]  # (4, H, W, A)
    return greedy_entries(q.numpy(), state_masks(known, policy.n_actions), MazeTables.of(known).goal)


@dataclass(frozen=True)
class LookupTable:
    """A policy's greedy action in every (heading, y, x) of one maze."""

    width: int
    height: int
    actions: tuple[str, ...]
    maze_digest: str
    entries: np.ndarray   # (4, H, W) uint8

    def to_bytes(self) -> bytes:
        text = " ".join(self.actions).encode("ascii")
        head = _HEAD.pack(MAGIC, TABLE_VERSION, self.width, self.height, len(self.actions), 4, 1, len(text),
                          bytes.fromhex(self.maze_digest))
        body = head + text + np.ascontiguousarray(self.entries, np.uint8).tobytes()
        return body + struct.pack("<I", zlib.crc32(body) & 0xFFFFFFFF)

    @property
    def crc32(self) -> int:
        return struct.unpack("<I", self.to_bytes()[-4:])[0]

    @property
    def table_bytes(self) -> int:
        """Bytes of the entries alone (what an MCU's flash holds of the policy)."""
        return int(self.entries.size)

    def action(self, x: int, y: int, heading: int) -> int:
        return int(self.entries[heading, y, x])

    def act(self, sim: Any) -> np.ndarray:
        """The agent interface of :func:`planner.rl.evaluate.rollout` (one maze)."""
        a = self.entries[sim.h, sim.y, sim.x].astype(np.int64)
        # NONE (a walled-in cell) acts as the network does there: argmax over nothing is 0.
        return np.where(a >= GOAL, 0, a)

    @classmethod
    def from_bytes(cls, data: bytes, *, path: str | None = None) -> "LookupTable":
        name = path or "<table>"

        def fail(reason: str) -> ExportFileError:
            return ExportFileError(reason, path=name)

        if len(data) < _HEAD.size + 4:
            raise fail(f"truncated lookup table ({len(data)} bytes, a header alone is {_HEAD.size + 4})")
        magic, version, w, h, a, headings, context, text_len, digest = _HEAD.unpack_from(data)
        if magic != MAGIC:
            raise fail("not a micromouse lookup table (magic)")
        if version != TABLE_VERSION:
            raise fail(f"lookup table version {version} is not {TABLE_VERSION}")
        expected = _HEAD.size + text_len + headings * context * w * h + 4
        if len(data) != expected:
            kind = "truncated" if len(data) < expected else "overlong"
            raise fail(f"{kind} lookup table: {len(data)} bytes, its header says {expected}")
        crc = zlib.crc32(data[:-4]) & 0xFFFFFFFF
        stored = struct.unpack("<I", data[-4:])[0]
        if crc != stored:
            raise fail(f"corrupt lookup table: CRC-32 is 0x{crc:08x}, the file says 0x{stored:08x}")
        if headings != 4 or context != 1:
            raise fail(f"lookup table of {headings} headings x {context} context states is not 4 x 1")
        try:
            actions = tuple(data[_HEAD.size:_HEAD.size + text_len].decode("ascii").split(" "))
        except UnicodeDecodeError:
            raise fail("the action table is not ASCII") from None
        if len(actions) != a:
            raise fail(f"the action table lists {len(actions)} actions, the header says {a}")
        entries = np.frombuffer(data, np.uint8, 4 * w * h, _HEAD.size + text_len).reshape(4, h, w).copy()
        bad = (entries >= a) & (entries < GOAL)
        if bad.any():
            raise fail(f"entry {int(entries[bad][0])} is not an action index (0..{a - 1}, {GOAL}, {NONE})")
        return cls(w, h, actions, digest.hex(), entries)


def table_from_policy(policy: Any, meta: Any, maze: Maze) -> LookupTable:
    """The lookup table of a torch policy (with its ``PolicyMeta``) on ``maze``."""
    from export.program import maze_digest
    check_fit("policy", (meta.width, meta.height), meta.actions, maze.size, None)
    return LookupTable(maze.width, maze.height, tuple(meta.actions), maze_digest(maze),
                       network_entries(policy, maze))


def save_table(table: LookupTable, path: str | os.PathLike[str]) -> bytes:
    """Write atomically; returns the bytes written."""
    data = table.to_bytes()
    write_atomically(path, data)
    return data


def load_table(path: str | os.PathLike[str], *, maze: Maze | None = None, size: tuple[int, int] | None = None,
               actions: Sequence[str] | None = None) -> LookupTable:
    """Read and check a table file; with ``maze`` (or ``size``/``actions``) refuse one made
    for another maze (:class:`export.errors.MazeMismatchError`), size or action table."""
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise ExportFileError(f"cannot read: {error.strerror}", path=name) from None
    table = LookupTable.from_bytes(data, path=name)
    if maze is not None:
        from export.program import maze_digest
        size = size or maze.size
        check_fit(name, (table.width, table.height), table.actions, size, actions)
        if table.maze_digest != maze_digest(maze):
            raise MazeMismatchError(f"{name}: made for the maze of digest {table.maze_digest}, "
                                    f"not this one ({maze_digest(maze)})")
    else:
        check_fit(name, (table.width, table.height), table.actions, size, actions)
    return table


def table_program(table: LookupTable, maze: Maze, *, max_steps: int = 1024) -> tuple[tuple[str, ...], str]:
    """Replay ``table`` from the maze's start: (action mnemonics, outcome ``goal``, ``stuck``
    or ``timeout``), stepping (cell, heading) as the sim does (what the C driver does)."""
    from planner.rl.sim import DX, DY, N_TURNS, TURN_QUARTERS
    x, y = maze.start
    h = int(maze.start_heading)
    out: list[str] = []
    for _ in range(max_steps):
        a = table.action(x, y, h)
        if a == GOAL:
            return tuple(out), "goal"
        if a == NONE:
            return tuple(out), "stuck"
        out.append(table.actions[a])
        if a < N_TURNS:
            h = (h + int(TURN_QUARTERS[a])) % 4
        else:
            k = a - N_TURNS + 1
            x, y = x + int(DX[h]) * k, y + int(DY[h]) * k
    return tuple(out), ("goal" if table.action(x, y, h) == GOAL else "timeout")
