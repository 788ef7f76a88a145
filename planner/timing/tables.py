"""Every duration a plan can need, computed in one call: the timing model as tables.

:func:`motion_tables` asks :func:`planner.timing.model.try_duration` for every command a
profile's planner can weigh, once per (model, profile), and hands back a frozen
:class:`MotionTables`: every straight (``F`` and ``D``, 1 .. ``max_length`` counts) from every
speed a command may start at to every speed a straight may end at, with the best cruise
speed to ask for (ties to the fastest, the model's default); every other command (turn,
pivot, STOP) from every such speed, on and off a diagonal, and the speed it leaves at.
The fastest planner's two searches weigh their edges with these numbers alone, and the RL
sim reads its actions' times (pivot profile, rest to rest) from them, so each is the same
float :func:`planner.timing.program.time_program` adds up for the same command.

The speeds (the planner's *speed layers*): between commands the mouse is at rest, at the
start speed, or at the speed of the turn it just ran; a straight ends at the entry speed
of what follows (a turn's speed, rest before a pivot or STOP, the end speed). Where every
turn runs at the start speed, the start speed is the end speed and there are no pivots
(kerikun11's model), these collapse into that one speed (:attr:`MotionTables.collapsed`).

Not here: the emulator's truth (per command, with effects the model lacks), the recorder's
prediction of an arbitrary program on the wire and calibration's fit (which varies the
parameters themselves) time one command at a time with :func:`~planner.timing.model.duration`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import Mapping

import numpy as np

from planner.commands import Command, Op, turn_kind
from planner.timing.model import MotionContext, TimingModel, try_duration
from planner.timing.profiles import Profile, get_profile

__all__ = ["MAX_LENGTH", "MotionTables", "motion_tables"]

MAX_LENGTH = 2 * 64 + 2
"""Counts of the longest straight the tables hold by default: a diagonal across the largest
maze (64 x 64), in diagonal segments."""

_PIVOTS = (Op.PIVOT_LEFT, Op.PIVOT_RIGHT, Op.PIVOT_AROUND)


@dataclass(frozen=True, eq=False)
class MotionTables:
    """The durations of one (model, profile), as :func:`motion_tables` computes them.

    Plain data (mappings and read-only arrays), so that a search reads it without calling
    back into the timing model. Equal only to itself (hashed by identity): one value per
    (model, profile, length) is cached, and the planner's own caches key on it."""

    model: TimingModel
    profile: Profile
    max_length: int
    #: the profile's smooth turns, in Op order; its pivots
    turns: tuple[Op, ...]
    pivots: tuple[Op, ...]
    #: the speeds a turn of the profile runs at
    turn_speeds: frozenset[float]
    #: one speed layer only (see the module doc)
    collapsed: bool
    #: every speed a command may start at, ascending (the start speed alone where collapsed)
    speeds: tuple[float, ...]
    #: every speed a straight may end at, ascending (none where collapsed: it ends at the one)
    straight_exits: tuple[float, ...]
    #: the speed after each non-straight command: a turn's speed, 0 after a pivot or STOP
    exit_speeds: Mapping[Op, float]
    #: ``moves[(op, entry, diagonal)]``: seconds of a turn, pivot or STOP entered at ``entry``
    #: (one of :attr:`speeds`), starting on a diagonal or not
    moves: Mapping[tuple[Op, float, bool], float]
    #: ``straights[(entry, exit)]``: (2, max_length + 1) seconds of ``F k`` (row 0) and ``D k``
    #: (row 1) from ``entry`` (one of :attr:`speeds`) to ``exit`` (one of
    #: :attr:`straight_exits`, the start speed where collapsed) at the best cruise speed; inf
    #: for k = 0, where too short to change speed so much, and for ``D`` where the profile
    #: has no diagonal straights. Read only.
    straights: Mapping[tuple[float, float], np.ndarray]
    #: ``cruise[(entry, exit)][row][k]``: the cruise speed that straight asks for (None: the
    #: default, the top speed)
    cruise: Mapping[tuple[float, float], tuple[tuple[float | None, ...], tuple[float | None, ...]]]


def motion_tables(model: TimingModel, profile: str | Profile, max_length: int = MAX_LENGTH) -> MotionTables:
    """The :class:`MotionTables` of ``model`` under ``profile`` (cached: one value per
    model, profile and length). Raises :class:`~planner.errors.TimingModelError` when the
    model lacks a turn the profile uses."""
    return _tables(model, get_profile(profile), max_length)


@lru_cache(maxsize=64)
def _tables(model: TimingModel, profile: Profile, max_length: int) -> MotionTables:
    turns = profile.smooth_turns
    pivots = tuple(op for op in _PIVOTS if op in profile.ops)
    exits: dict[Op, float] = {op: model.turn(turn_kind(op) or "").speed for op in turns}
    exits.update({op: 0.0 for op in (*pivots, Op.STOP)})
    turn_speeds = frozenset(exits[op] for op in turns)
    collapsed = (not pivots and len(turn_speeds) <= 1 and turn_speeds <= {model.start_speed}
                 and model.start_speed == model.end_speed)
    if collapsed:
        speeds: tuple[float, ...] = (model.start_speed,)
        straight_exits: tuple[float, ...] = ()
        pairs = [(model.start_speed, model.start_speed)]
    else:
        speeds = tuple(sorted({model.start_speed, 0.0} | turn_speeds))
        straight_exits = tuple(sorted(turn_speeds | ({0.0} if pivots else set()) | {model.end_speed}))
        pairs = [(u, w) for u in speeds for w in straight_exits]
    moves = {(op, u, diagonal): try_duration(Command(op), MotionContext(u, 0.0, None, diagonal), model)
             for op in exits for u in speeds for diagonal in (False, True)}
    diagonal_straights = Op.DIAGONAL in profile.ops
    straights, cruise = {}, {}
    for u, w in pairs:
        times_f, speeds_f = _straight(model, Op.FORWARD, u, w, max_length)
        if diagonal_straights:
            times_d, speeds_d = _straight(model, Op.DIAGONAL, u, w, max_length)
        else:
            times_d, speeds_d = np.full(max_length + 1, np.inf), (None,) * (max_length + 1)
        both = np.stack([times_f, times_d])
        both.setflags(write=False)
        straights[(u, w)] = both
        cruise[(u, w)] = (speeds_f, speeds_d)
    return MotionTables(model, profile, max_length, turns, pivots, turn_speeds, collapsed, speeds,
                        straight_exits, MappingProxyType(exits), MappingProxyType(moves),
                        MappingProxyType(straights), MappingProxyType(cruise))


@lru_cache(maxsize=256)
def _straight(model: TimingModel, op: Op, entry: float, exit_: float, max_length: int
              ) -> tuple[np.ndarray, tuple[float | None, ...]]:
    """Best time of a straight of k = 0 .. max_length counts and the cruise speed to ask
    for (None: the default, the top speed); shared by every profile's tables."""
    times = np.full(max_length + 1, np.inf)
    speeds: list[float | None] = [None] * (max_length + 1)
    diag = op == Op.DIAGONAL
    top = model.straight(op).top_speed
    cruise = model.cruise_speeds(op)
    for k in range(1, max_length + 1):
        for v in reversed(cruise):  # ties go to the fastest (default) speed
            ask = None if v is None or min(v, top) == top else v
            t = try_duration(Command(op, k, ask), MotionContext(entry, exit_, None, diag), model)
            if t < times[k]:
                times[k] = t
                speeds[k] = ask
    times.setflags(write=False)
    return times, tuple(speeds)
