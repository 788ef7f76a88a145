"""Searching over the link: the host re-plans from the walls the mouse senses and streams the
next commands (issue 14 item 4).

The mouse (the emulator, or a board) reports, in every command's telemetry, its pose after
the command and the walls its sensors saw there (``walls``: bits 0..3 a wall N, E, S, W,
bits 4..7 that direction was sensed). The host keeps the explorer's state
(:mod:`planner.explore.explorer`: known map, phase, proof plan) and runs the same strategy,
so the run over the link takes exactly the decisions the in-process explorer takes.

**Batches and the stop.** From the pose the last telemetry confirmed, the host asks the
strategy for steps, one cell at a time, on its known map, and queues them while each step
crosses a wall *known open* and enters a cell whose sensed walls are all known already
(nothing new can be learned there, so the decision after it cannot change). The step into
the first cell with an unsensed wall ends the batch: the batch is streamed, and since
nothing is queued behind its last command the mouse brakes to rest in that cell, before the
next wall the plan only assumed open; the host waits for that command's telemetry, adds the
walls, re-plans and streams the next batch. A step whose wall is still unknown (possible
only with a sensor set that misses it, e.g. no front sensor) is streamed alone; if the wall
is there the board reports a crash and the search ends (``crashed``).

Straights go one cell per command (``F1``): the sensors read at cell centres, so every cell
passed sends its walls; the board rolls through consecutive ``F1`` s without stopping.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable

from export.program import Program
from firmware_bridge.errors import BridgeError, Crashed, Interrupted
from planner.commands import Command
from planner.explore.explorer import (ExploreConfig, ExploreResult, ExploreState, Phase, advance,
                                      begin, finish, next_decision, step_commands)
from planner.explore.sensing import initial_knowledge, sensed_walls
from planner.explore.strategies import Decision, Pose, Strategy
from planner.maze import Cell, Heading, Maze, WallState

MAX_BATCH = 64
"""Most cell steps streamed in one batch (the board's stream buffer holds 64 commands)."""


class PoseMismatch(BridgeError, RuntimeError):
    """The mouse reported a pose the host's plan did not put it in."""


def walls_from_telemetry(row: Any) -> tuple[tuple[Cell, Heading, WallState], ...]:
    """The walls a telemetry row says the sensors saw, at the pose it reports (absolute
    N, E, S, W; ``()`` when the pose is unknown or not at a cell centre)."""
    x, y, walls = int(row.x), int(row.y), int(row.walls)
    if x == 255 or y == 255 or x % 2 == 0 or y % 2 == 0:
        return ()
    cell = ((x - 1) // 2, (y - 1) // 2)
    return tuple((cell, heading, WallState.WALL if walls >> int(heading) & 1 else WallState.OPEN)
                 for heading in Heading if walls >> (4 + int(heading)) & 1)


def telemetry_pose(row: Any) -> tuple[Cell, Heading] | None:
    """(cell, heading) of a telemetry row at a cell centre on an orthogonal heading."""
    x, y, heading = int(row.x), int(row.y), int(row.heading)
    if 255 in (x, y, heading) or x % 2 == 0 or y % 2 == 0 or heading % 2:
        return None
    return ((x - 1) // 2, (y - 1) // 2), Heading(heading // 2)


@dataclass(frozen=True)
class LinkSearch:
    """What a search over the link did: the explorer's result (times by the host's timing
    model), the batches streamed, whether it ended in a crash, and the session's counters."""

    result: ExploreResult
    batches: int
    commands: int
    crashed: bool
    stats: dict[str, Any]

    def as_json(self) -> dict[str, Any]:
        return {**self.result.as_json(), "batches": self.batches, "commands": self.commands,
                "crashed": self.crashed, **self.stats}


def _cell_known(known: Maze, cell: Cell, heading: Heading, config: ExploreConfig) -> bool:
    return all(known.wall(cell, heading.turned(turns)) != WallState.UNKNOWN
               for turns in config.sensors.quarter_turns)


def plan_batch(state: ExploreState, strategy: Strategy, config: ExploreConfig
               ) -> list[tuple[Decision, tuple[Command, ...]]]:
    """The steps to stream from ``state`` (see the module docstring): each with the commands
    that make it. Empty when the strategy has no step (the run then fails)."""
    batch: list[tuple[Decision, tuple[Command, ...]]] = []
    while not state.finished and len(batch) < MAX_BATCH:
        decision = next_decision(state, strategy)
        if decision.heading is None:
            break
        wall = state.known.wall(state.pose.cell, decision.heading)
        if wall == WallState.WALL:
            break
        commands = step_commands(state.pose.heading, decision.heading, config.search_profile)
        if wall == WallState.UNKNOWN and batch:
            break                       # sense it first: the batch so far ends before it
        batch.append((decision, commands))
        cell = state.known.neighbour(state.pose.cell, decision.heading)
        if wall == WallState.UNKNOWN or not _cell_known(state.known, cell, decision.heading, config):
            break                       # new walls there: the next decision waits for them
        sensed = sensed_walls(state.known, cell, decision.heading, config.sensors)
        state = advance(state, decision, sensed, config)
    return batch


def _program(commands: list[Command]) -> Program:
    return Program(tuple(commands))


def search_over_link(session: Any, maze: Maze, strategy: Strategy, config: ExploreConfig, *,
                     truth: Maze | None = None,
                     on_step: Callable[[ExploreState], None] | None = None) -> LinkSearch:
    """Search over ``session`` (a :class:`firmware_bridge.session.Session`, not connected
    yet). ``maze`` gives the size, start, goals and the start cell's walls (contest rules fix
    them); its other walls are not read. ``truth``: the real maze when known (the emulator's),
    for the optimum the result compares with."""
    rows: dict[int, Any] = {}
    previous = session.on_telemetry

    def on_telemetry(row: Any) -> None:
        if int(row.source) == 0:
            rows[int(row.index)] = row
        if previous is not None:
            previous(row)

    session.on_telemetry = on_telemetry
    session.connect()
    state = begin(initial_knowledge(maze), config)
    batches = commands_sent = 0
    crashed = False
    records: list[Any] = []
    while not state.finished:
        batch = plan_batch(state, strategy, config)
        if not batch:
            decision = next_decision(state, strategy)
            state = advance(state, decision, (), config)   # records the failure
            break
        base = session.host.queued_index
        commands = [command for _, step in batch for command in step]
        batches += 1
        commands_sent += len(commands)
        try:
            session.stream(_program(commands))
        except Crashed:
            crashed = True
        except Interrupted as interrupt:   # counted over the whole search, not this batch
            raise Interrupted("explore", executed=session.stats.commands_executed,
                              stop_confirmed=interrupt.stop_confirmed) from None
        index = base
        for decision, step in batch:
            index += len(step)
            row = rows.get(index - 1)
            if row is None:
                break
            if crashed and int(row.flags) & 1:
                reason = f"crashed stepping {decision.heading.name.lower() if decision.heading else '?'} from {state.pose.cell}"
                state = dataclasses.replace(state, phase=Phase.FAILED, failure=reason)
                break
            pose = telemetry_pose(row)
            expected = state.known.neighbour(state.pose.cell, decision.heading) if decision.heading is not None else None
            if pose is None or pose != (expected, decision.heading):
                raise PoseMismatch(f"the mouse reports {pose} after stream command {index - 1}, "
                                   f"the plan put it in {expected} facing {decision.heading}")
            state = advance(state, decision, walls_from_telemetry(row), config)
            if on_step is not None:
                on_step(state)
        if crashed:
            if not state.finished:
                state = dataclasses.replace(state, phase=Phase.FAILED, failure="crashed into a wall")
            break
    session.on_telemetry = previous
    reference = truth if truth is not None else maze
    result = finish(reference, strategy.name, state, tuple(records), config)
    if truth is None:
        result = dataclasses.replace(result, optimal_fast_run_time_s=None)
    return LinkSearch(result, batches, commands_sent, crashed, session.stats.as_json())


__all__ = ["LinkSearch", "PoseMismatch", "plan_batch", "search_over_link", "telemetry_pose",
           "walls_from_telemetry"]
