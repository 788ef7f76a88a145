"""A trained policy as one ONNX graph: observation in, chosen action (and logits) out.

The graph (opset 18, torch's dynamo exporter, one file with its weights inside) takes

* ``observation``: float32 (batch, D), the flat vector of :mod:`planner.rl.observation`
  (``batch`` is a dynamic axis);

and gives

* ``action``: int64 (batch,), the greedy action: the highest-valued action among those the
  walls allow, the first index on ties (ONNX ``ArgMax`` with ``select_last_index=0``, as
  ``torch.argmax``);
* ``logits``: float32 (batch, A), the policy's logits (``MASKED_LOGIT`` where masked), when
  exported with ``logits=True``.

The action mask is rebuilt inside the graph from the observation's wall map and goal cells
(the same rule as the sim's :meth:`planner.rl.sim.BatchSim.action_mask`): no mask input.

The graph repeats the policy's value iteration with the policy's own float32 numbers
(learned costs, heuristic weight, temperature), evaluated once by torch and stored as
constants, and the same operations in the same order, so its action equals the torch
policy's bit for bit rather than to within a tolerance. The backups stop early once one
changes nothing (every later backup would repeat it), which gives the same numbers as the
policy's fixed count in fewer steps.

Metadata (``metadata_props``, all strings): ``micromouse.format`` =
``micromouse-policy-onnx``, ``micromouse.version`` = ``1``, ``width``, ``height``,
``actions`` (space-separated mnemonics, ``L R U F1 .. F15`` for 16x16), ``timing``,
``profile``, ``observation`` (JSON list of ``{"name", "offset", "length"}``), ``policy``
(where it came from), ``iterations`` and ``graph_crc32`` (CRC-32 of the serialised graph,
``0x`` and 8 hex digits). :func:`load_onnx` refuses a file whose graph does not match its
CRC, that lacks the metadata, or that was made for another maze size or action table,
before any session runs it.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from export.errors import ExportFileError, ExportMismatchError
from planner.files import write_atomically

ONNX_FORMAT = "micromouse-policy-onnx"
ONNX_VERSION = 1
OPSET = 18


@dataclass(frozen=True)
class OnnxMeta:
    """What an exported graph says about itself."""

    width: int
    height: int
    actions: tuple[str, ...]
    timing: str
    profile: str
    observation: tuple[tuple[str, int, int], ...]
    policy: str
    iterations: int

    def props(self) -> dict[str, str]:
        return {"micromouse.format": ONNX_FORMAT, "micromouse.version": str(ONNX_VERSION),
                "width": str(self.width), "height": str(self.height), "actions": " ".join(self.actions),
                "timing": self.timing, "profile": self.profile,
                "observation": json.dumps([{"name": n, "offset": o, "length": k} for n, o, k in self.observation]),
                "policy": self.policy, "iterations": str(self.iterations)}

    def as_json(self) -> dict[str, Any]:
        return {"width": self.width, "height": self.height, "actions": list(self.actions),
                "timing": self.timing, "profile": self.profile, "policy": self.policy,
                "iterations": self.iterations,
                "observation": [{"name": n, "offset": o, "length": k} for n, o, k in self.observation]}


def _graph_module(policy: Any, logits: bool) -> Any:
    """An ``nn.Module`` computing ``policy``'s greedy action (and logits) from observations,
    written with operations every ONNX runtime has (no cumprod on booleans)."""
    import torch
    from torch import nn
    from torch._higher_order_ops.while_loop import while_loop

    from planner.rl.policy import _NEG, MASKED_LOGIT
    from planner.rl.sim import N_TURNS

    class Graph(nn.Module):
        costs: torch.Tensor
        heuristic: torch.Tensor
        temperature: torch.Tensor
        ahead: torch.Tensor
        turn_to: torch.Tensor

        def __init__(self) -> None:
            super().__init__()
            w, h = policy.width, policy.height
            self.width, self.n, self.kmax = w, w * h, policy.kmax
            self.n_actions, self.iterations, self.logits = policy.n_actions, policy.iterations, logits
            s = policy.slices
            self.cell_slice, self.heading_slice = (s["cell"].start, s["cell"].stop), (s["heading"].start, s["heading"].stop)
            self.static_start = s["walls"].start
            with torch.no_grad():
                self.register_buffer("costs", policy.costs().detach().clone())
                self.register_buffer("heuristic", torch.nn.functional.softplus(policy.raw_heuristic).detach().clone())
                self.register_buffer("temperature", policy.temperature().detach().clone())
            self.register_buffer("ahead", policy.ahead.clone())
            turn_to = (torch.arange(4)[:, None] + policy.turn_quarters[None, :]) % 4
            self.register_buffer("turn_to", turn_to.reshape(-1))
            self.neg, self.masked = float(_NEG), float(MASKED_LOGIT)

        def forward(self, obs: torch.Tensor) -> Any:
            n, kmax = self.n, self.kmax
            b = obs.shape[0]
            st = self.static_start
            walls = obs[:, st:st + 4 * n].reshape(b, 4, n) > 0.5
            bfs = obs[:, st + 4 * n:st + 5 * n] * n
            goal = obs[:, st + 5 * n:st + 6 * n] > 0.5
            walls_p = torch.cat([walls, torch.zeros_like(walls[:, :, :1])], dim=2)
            goal_p = torch.cat([goal, torch.zeros_like(goal[:, :1])], dim=1)
            idx = self.ahead[:, :, :kmax].reshape(1, 4, n * kmax).expand(b, 4, n * kmax)
            open_ahead = torch.gather(walls_p, 2, idx).reshape(b, 4, n, kmax)
            target = self.ahead[:, :, 1:].reshape(-1)
            goal_ahead = torch.index_select(goal_p, 1, target).reshape(b, 4, n, kmax)
            not_goal_before = torch.cat([torch.ones_like(goal_ahead[..., :1]), ~goal_ahead[..., :-1]], dim=3)
            blocked = (~(open_ahead & not_goal_before)).to(torch.int32)
            can_go = torch.cumsum(blocked, dim=3) == 0
            turn_ok = torch.index_select(walls, 1, self.turn_to).reshape(b, 4, N_TURNS, n).permute(0, 1, 3, 2)
            costs = self.costs
            v = (-self.heuristic * bfs)[:, None, :].expand(b, 4, n)
            goal4 = goal[:, None, :].expand(b, 4, n)
            zero = torch.zeros_like(v)
            v = torch.where(goal4, zero, v)
            fwd_index = target.reshape(1, 4, n * kmax).expand(b, 4, n * kmax)
            neg_pad = torch.full_like(v[:, :, :1], self.neg)

            def q_of(v: torch.Tensor) -> torch.Tensor:
                v_p = torch.cat([v, neg_pad], dim=2)
                q_fwd = torch.gather(v_p, 2, fwd_index).reshape(-1, 4, n, kmax) - costs[N_TURNS:]
                q_fwd = torch.where(can_go, q_fwd, torch.full_like(q_fwd, self.neg))
                q_turn = (torch.index_select(v, 1, self.turn_to).reshape(-1, 4, N_TURNS, n).permute(0, 1, 3, 2)
                          - costs[:N_TURNS])
                q_turn = torch.where(turn_ok, q_turn, torch.full_like(q_turn, self.neg))
                return torch.cat([q_turn, q_fwd], dim=3)

            # The backups as one ONNX Loop (not unrolled: the file and the export stay small),
            # left early once a backup changes nothing: every later one would repeat it, so
            # the result is the same as the policy's fixed count, bit for bit.
            def more(i: torch.Tensor, v: torch.Tensor, changed: torch.Tensor) -> torch.Tensor:
                return (i < self.iterations - 1) & changed

            def backup(i: torch.Tensor, v: torch.Tensor, changed: torch.Tensor
                       ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
                new = torch.where(goal4, zero, q_of(v).max(dim=3).values)
                return i + 1, new, (new != v).any()

            if self.iterations > 1:
                _, v, _ = while_loop(more, backup, (torch.zeros((), dtype=torch.int64), v.contiguous(),
                                                    torch.ones((), dtype=torch.bool)))
            q = q_of(v)                                                    # (B, 4, n, A)
            c0, c1 = self.cell_slice
            h0, h1 = self.heading_slice
            cell = obs[:, c0:c1].argmax(dim=1)
            heading = obs[:, h0:h1].argmax(dim=1)
            state = (heading * n + cell).reshape(b, 1, 1).expand(b, 1, self.n_actions)
            q_state = torch.gather(q.reshape(b, 4 * n, self.n_actions), 1, state).reshape(b, self.n_actions)
            mask = torch.cat([turn_ok.reshape(b, 4 * n, N_TURNS), can_go.reshape(b, 4 * n, kmax)], dim=2)
            mask = torch.gather(mask, 1, state).reshape(b, self.n_actions)
            chosen = torch.where(mask, q_state, torch.full_like(q_state, float("-inf"))).argmax(dim=1)
            if not self.logits:
                return chosen
            out = q_state / self.temperature
            out = torch.where(mask, out, torch.full_like(out, self.masked))
            return chosen, out

    return Graph().eval()


def graph_crc32(model: Any) -> int:
    """CRC-32 of the serialised graph (what ``graph_crc32`` in the metadata covers)."""
    return zlib.crc32(model.graph.SerializeToString()) & 0xFFFFFFFF


class _TorchvisionNotes(logging.Filter):
    """Drops torch's "torchvision is not installed. Skipping torchvision::nms" notes: the
    exporter's registry lists torchvision's detection ops, which a maze policy never uses, so
    a user can do nothing about them (every other record passes)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith("torchvision is not installed")


@contextlib.contextmanager
def _without_torchvision_notes() -> Iterator[None]:
    """The filter above on the one logger that writes those notes, for the export call only."""
    logger = logging.getLogger("torch.onnx._internal.exporter._registration")
    note = _TorchvisionNotes()
    logger.addFilter(note)
    try:
        yield
    finally:
        logger.removeFilter(note)


def export_onnx(policy: Any, meta: Any, path: str | os.PathLike[str], *, logits: bool = True,
                source: str = "") -> OnnxMeta:
    """Write ``policy`` (a :class:`planner.rl.policy.MazePolicy` with its ``PolicyMeta``) to
    ``path`` as one ONNX file; returns the metadata written."""
    import io
    import warnings

    import onnx
    import torch

    graph = _graph_module(policy, logits)
    example = torch.zeros(2, policy.slices["previous"].stop)
    batch = torch.export.Dim("batch", min=1)
    buffer = io.BytesIO()
    with warnings.catch_warnings(), _without_torchvision_notes():
        warnings.simplefilter("ignore")
        program = torch.onnx.export(graph, (example,), None, input_names=["observation"],
                                    output_names=["action", "logits"] if logits else ["action"],
                                    dynamic_shapes=({0: batch},), opset_version=OPSET, dynamo=True,
                                    external_data=False, verbose=False)
    assert program is not None
    model = program.model_proto
    onnx.checker.check_model(model)
    info = OnnxMeta(meta.width, meta.height, tuple(meta.actions), meta.timing, meta.profile,
                    tuple(tuple(f) for f in meta.observation), source, policy.iterations)
    props = info.props()
    props["graph_crc32"] = f"0x{graph_crc32(model):08x}"
    del model.metadata_props[:]
    for key, value in props.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    model.producer_name = "micromouse"
    buffer.write(model.SerializeToString())
    write_atomically(path, buffer.getvalue())
    return info


@dataclass
class OnnxPolicy:
    """A loaded, checked ONNX policy; :meth:`act` runs it with onnxruntime."""

    meta: OnnxMeta
    session: Any
    path: str

    def run(self, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(actions, logits or None) for float32 observations (B, D)."""
        out = self.session.run(None, {"observation": np.ascontiguousarray(observations, np.float32)})
        return out[0], (out[1] if len(out) > 1 else None)

    def act(self, sim: Any) -> np.ndarray:
        """The agent interface of :func:`planner.rl.evaluate.rollout`."""
        from planner.rl.observation import observe
        return self.run(observe(sim))[0]


def load_onnx(path: str | os.PathLike[str], *, size: tuple[int, int] | None = None,
              actions: Sequence[str] | None = None, threads: int = 1) -> OnnxPolicy:
    """Load an exported graph, refusing (one line, :class:`ExportFileError` or
    :class:`ExportMismatchError`) a file that is not one, is truncated or corrupted (the
    graph's CRC), or was made for another maze ``size`` (width, height) or action table."""
    import onnx
    import onnxruntime as ort
    from google.protobuf.message import DecodeError

    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise ExportFileError(f"cannot read: {error.strerror}", path=name) from None
    try:
        model = onnx.load_model_from_string(data)
    except (DecodeError, ValueError, RuntimeError) as error:
        raise ExportFileError(f"not a readable ONNX file (truncated or corrupted: {str(error).splitlines()[0]})",
                              path=name) from None
    props = {p.key: p.value for p in model.metadata_props}
    if props.get("micromouse.format") != ONNX_FORMAT:
        raise ExportFileError("not a micromouse policy graph (no micromouse.format metadata; truncated?)",
                              path=name)
    if props.get("micromouse.version") != str(ONNX_VERSION):
        raise ExportFileError(f"policy graph version {props.get('micromouse.version')} is not {ONNX_VERSION}",
                              path=name)
    crc = f"0x{graph_crc32(model):08x}"
    if props.get("graph_crc32") != crc:
        raise ExportFileError(f"corrupt policy graph: metadata says graph_crc32 = {props.get('graph_crc32')}, "
                              f"the graph has {crc}", path=name)
    try:
        meta = OnnxMeta(int(props["width"]), int(props["height"]), tuple(props["actions"].split()),
                        props["timing"], props["profile"],
                        tuple((f["name"], int(f["offset"]), int(f["length"])) for f in json.loads(props["observation"])),
                        props.get("policy", ""), int(props["iterations"]))
    except (KeyError, ValueError, TypeError) as error:
        raise ExportFileError(f"bad policy graph metadata ({error})", path=name) from None
    check_fit(name, (meta.width, meta.height), meta.actions, size, actions)
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    session = ort.InferenceSession(data, options, providers=["CPUExecutionProvider"])
    return OnnxPolicy(meta, session, name)


def check_fit(name: str, made_for: tuple[int, int], made_actions: Sequence[str],
              size: tuple[int, int] | None, actions: Sequence[str] | None) -> None:
    """Refuse a file made for another maze size or action table."""
    if size is not None and tuple(size) != tuple(made_for):
        raise ExportMismatchError(f"{name}: made for {made_for[0]}x{made_for[1]} mazes, "
                                  f"not {size[0]}x{size[1]}", path=name)
    if actions is not None and tuple(actions) != tuple(made_actions):
        raise ExportMismatchError(f"{name}: made for action table {' '.join(made_actions)}, "
                                  f"not {' '.join(actions)}", path=name)
