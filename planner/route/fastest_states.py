"""The fastest planner's state space, shared by its two searches, and what a search hands back.

A state is (speed layer, lattice point, heading). Layer ``(0, s)``: free at speed ``s``, any
command may start here; layer ``(1, s)``: a straight just ended at ``s``, so the next command
starts at ``s`` and is no straight. The speeds are the timing tables' (:class:`~planner.timing
.tables.MotionTables`): free layers at every speed a command may start at, after-straight
layers at every speed a straight may end at; one layer where the tables collapse.

:mod:`planner.route.fastest_kernel` (compiled) and :mod:`planner.route.fastest_graph` (scipy)
both number the layers as :func:`speed_layers` does and return a :class:`Found`;
:mod:`planner.route.fastest` turns that into the plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Mapping, NamedTuple

from planner.commands import Command, Op, turn_kind
from planner.route.model import Route
from planner.timing.tables import MotionTables

__all__ = ["Found", "Layers", "has_diagonal", "speed_layers", "straight_command"]


@dataclass(frozen=True)
class Layers:
    """The speed layers of one (model, profile), numbered: free layers by speed, then
    after-straight layers by speed."""

    keys: tuple[tuple[int, float], ...]
    index: Mapping[tuple[int, float], int]
    #: a goal centre on an orthogonal heading in this layer ends the run
    terminal: tuple[bool, ...]
    #: a free layer at a speed no turn runs at (the start speed, where it is no turn's) is
    #: entered by no command (pivots and STOP enter the rest layer): only the start state is
    #: in it, so only the start's commands leave it
    start_only: tuple[bool, ...]
    start: int
    #: the layer pivots and STOP enter, (0, 0.0); -1 where the layers collapse
    rest: int


@lru_cache(maxsize=64)
def speed_layers(tables: MotionTables) -> Layers:
    """The layers of :mod:`fastest_states`'s state space for ``tables``."""
    keys = [(0, s) for s in tables.speeds] + [(1, s) for s in tables.straight_exits]
    end = tables.model.end_speed
    terminal = tuple((flag == 0 and s <= end) or (flag == 1 and s == end) for flag, s in keys)
    start_only = tuple(not tables.collapsed and flag == 0 and s != 0.0 and s not in tables.turn_speeds
                       for flag, s in keys)
    index = {key: i for i, key in enumerate(keys)}
    return Layers(tuple(keys), index, terminal, start_only, index[(0, tables.model.start_speed)],
                  -1 if tables.collapsed else index[(0, 0.0)])


class Found(NamedTuple):
    """A search's best path as commands: each with the time its edge weighed, whether two
    straights follow each other (only in a collapsed graph, on a tie), the search's own
    total, and the cells passed (None: :mod:`planner.route.fastest` traces them)."""

    breakdown: list[tuple[Command, float]]
    straights_in_a_row: bool
    planned: float
    route: Route | None


@lru_cache(maxsize=64)
def has_diagonal(ops: frozenset[Op]) -> bool:
    """Whether a profile's commands can reach diagonal poses."""
    return Op.DIAGONAL in ops or any(turn_kind(op) in ("F45", "F135", "FV90") for op in ops)


def straight_command(tables: MotionTables, op: Op, entry: float, exit_: float, count: int
                     ) -> tuple[Command, float]:
    """The straight of ``count`` counts as the tables weigh it: the command (with the cruise
    speed asked) and its seconds."""
    row = 1 if op == Op.DIAGONAL else 0
    return (Command(op, count, tables.cruise[(entry, exit_)][row][count]),
            float(tables.straights[(entry, exit_)][row, count]))
