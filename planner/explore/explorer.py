"""The search run as a state machine: search to the goal, explore until the fast run is
proven, return to the start. Pure: sensing is handed in, so the same machine runs against
a maze file taken as hidden truth (:func:`explore`), the mms simulator or a mouse.

A run, cell by cell: the strategy picks the heading of the next step from the known map
and the pose (:meth:`Strategy.decide`); the mouse turns and steps one cell with the
search profile's commands (:func:`step_commands`); on entering the cell it senses walls
(:class:`Sensors`), which :func:`advance` adds to the map. Phases:

1. ``search``: to any goal cell;
2. ``explore``: until the fastest route on known-open walls is provably optimal. The
   *proof plan* is the fast run (fast profile) planned on the optimistic map (unknown walls
   open); no route through the real maze can be faster. When every wall it crosses is known
   open it is a real route, so it is the fastest one: proven. Until then the mouse heads for
   the cells beside the unknown walls it crosses; a sensed wall that closes one of them
   triggers a new proof plan (any other closed wall leaves it optimal);
3. ``return``: back to the start cell.

Time: each phase's commands (straights of consecutive steps merged, the mouse rolls through
cells it decides to go straight in) timed from rest to rest by
:func:`planner.timing.program.time_program` under the TimingModel, the phases one after another
(the mouse stops at the goal and where the proof completes). The search profile decides the
turns: ``pivot`` turns in place (L, R, U), ``smooth`` takes the search turn FS90 and turns
around in place (U) at dead ends, as a real search mouse does.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Callable, Iterator

from planner.commands import Command, Op, forward, merge_straights
from planner.errors import InvalidMazeError, NoRouteError
from planner.maze import Cell, Heading, Maze, WallState
from planner.timing import TimingModel
from planner.explore.sensing import (Sensors, apply_walls, flat_walls, initial_knowledge,
                                     sensed_walls, wall_at)
from planner.explore.strategies import (Decision, FollowedPlan, Pose, Strategy, optimistic,
                                        plan_to)

if TYPE_CHECKING:
    from planner.route.fastest import FastestPlan

SEARCH_PROFILES = ("pivot", "smooth")


class Phase(str, Enum):
    SEARCH = "search"
    EXPLORE = "explore"
    RETURN = "return"
    DONE = "done"
    FAILED = "failed"


RUN_PHASES = (Phase.SEARCH, Phase.EXPLORE, Phase.RETURN)


@dataclass(frozen=True)
class ExploreConfig:
    """How the mouse searches: its timing model, the commands it searches with
    (``pivot`` or ``smooth``), the fast run's profile (what the proof is for), its sensors,
    and the most steps before it gives up (default 10 per cell)."""

    model: TimingModel
    search_profile: str = "smooth"
    fast_profile: str = "diagonal"
    sensors: Sensors = Sensors()
    max_steps: int | None = None

    def __post_init__(self) -> None:
        if self.search_profile not in SEARCH_PROFILES:
            raise InvalidMazeError(f"search profile {self.search_profile!r} is not one of {', '.join(SEARCH_PROFILES)}")

    def step_limit(self, maze: Maze) -> int:
        return self.max_steps if self.max_steps is not None else 10 * maze.width * maze.height


@dataclass(frozen=True)
class ExploreState:
    """Everything the explorer knows between two cells."""

    known: Maze
    pose: Pose
    phase: Phase
    proof: FollowedPlan | None
    memory: object = None
    path: tuple[Cell, ...] = ()
    commands: tuple[tuple[Command, ...], ...] = ((), (), ())
    steps: int = 0
    replans: int = 0
    proof_replans: int = 0
    bumps: int = 0
    failure: str | None = None

    @property
    def proven(self) -> bool:
        return self.proof is not None and is_proven(self.proof, self.known)

    @property
    def finished(self) -> bool:
        return self.phase in (Phase.DONE, Phase.FAILED)

    def targets(self) -> frozenset[Cell]:
        """Where the strategy heads now (empty when the run is over)."""
        if self.phase == Phase.SEARCH:
            return self.known.goals
        if self.phase == Phase.EXPLORE and self.proof is not None:
            return proof_targets(self.proof, self.known)
        if self.phase == Phase.RETURN:
            return frozenset({self.known.start})
        return frozenset()


def is_proven(proof: FollowedPlan, known: Maze) -> bool:
    walls = flat_walls(known)
    return all(walls[index] == WallState.OPEN for index in proof.walls)


def proof_targets(proof: FollowedPlan, known: Maze) -> frozenset[Cell]:
    """The cells beside each wall the proof plan crosses that is still unknown: entering
    one senses it."""
    w, h = known.width, known.height
    walls = flat_walls(known)
    targets: set[Cell] = set()
    for cell in proof.cells:
        for heading in Heading:
            index = wall_at(w, h, cell[0], cell[1], int(heading))
            if index in proof.walls and walls[index] == WallState.UNKNOWN:
                targets.add(cell)
                other = known.neighbour(cell, heading)
                if known.contains(other):
                    targets.add(other)
    return frozenset(targets)


def proof_plan(known: Maze, config: ExploreConfig) -> FollowedPlan | None:
    """The fast run on the optimistic map from the start: a lower bound on the real one."""
    return plan_to(optimistic(known), Pose(known.start, known.start_heading), known.goals,
                   config.model, config.fast_profile)


def begin(known: Maze, config: ExploreConfig, pose: Pose | None = None) -> ExploreState:
    """The state before the first step: the mouse on the start cell facing its heading (or
    at ``pose``, searching again after a reset or a crash), knowing ``known`` (the boundary
    and the start cell's walls, usually)."""
    pose = pose or Pose(known.start, known.start_heading)
    state = ExploreState(known, pose, Phase.SEARCH, proof_plan(known, config), path=(pose.cell,))
    return _next_phase(state)


def _next_phase(state: ExploreState) -> ExploreState:
    """Move on from phases whose aim is reached."""
    if state.proof is None and state.phase in (Phase.SEARCH, Phase.EXPLORE):
        return dataclasses.replace(state, phase=Phase.FAILED, failure="no route to the goal")
    if state.phase == Phase.SEARCH and state.pose.cell in state.known.goals:
        state = dataclasses.replace(state, phase=Phase.EXPLORE)
    if state.phase == Phase.EXPLORE and state.proven:
        state = dataclasses.replace(state, phase=Phase.RETURN)
    if state.phase == Phase.RETURN and state.pose.cell == state.known.start:
        state = dataclasses.replace(state, phase=Phase.DONE)
    return state


def step_commands(heading: Heading, towards: Heading, search_profile: str) -> tuple[Command, ...]:
    """The commands that turn a mouse facing ``heading`` and step it one cell ``towards``."""
    quarters = (towards - heading) % 4
    if quarters == 0:
        return (forward(1),)
    if quarters == 2:
        return (Command(Op.PIVOT_AROUND), forward(1))
    if search_profile == "smooth":
        return (Command(Op.SEARCH90_RIGHT if quarters == 1 else Op.SEARCH90_LEFT),)
    return (Command(Op.PIVOT_RIGHT if quarters == 1 else Op.PIVOT_LEFT), forward(1))


def fail(state: ExploreState, reason: str) -> ExploreState:
    return dataclasses.replace(state, phase=Phase.FAILED, failure=reason)


def advance(state: ExploreState, decision: Decision, sensed: tuple[tuple[Cell, Heading, WallState], ...],
            config: ExploreConfig, *, bumped: bool = False) -> ExploreState:
    """The state after the mouse took ``decision`` and sensed ``sensed`` in the cell it
    entered. ``bumped``: the step was not taken, a wall the mouse could not see stopped it
    (``sensed`` then holds that wall)."""
    if state.finished:
        return state
    if decision.heading is None:
        return fail(state, f"no route to the {state.phase.value} targets")
    if state.steps >= config.step_limit(state.known):
        return fail(state, f"gave up after {state.steps} steps")
    phase_index = RUN_PHASES.index(state.phase)
    if bumped:
        # The mouse turned to face the step's wall in place, and found it closed.
        turns = step_commands(state.pose.heading, decision.heading, "pivot")[:-1]
        commands = list(state.commands)
        commands[phase_index] = commands[phase_index] + turns
        known, changed = apply_walls(state.known, sensed, overwrite=True)
        state = dataclasses.replace(state, known=known, pose=Pose(state.pose.cell, decision.heading),
                                    memory=None, commands=tuple(commands), bumps=state.bumps + 1,
                                    steps=state.steps + 1, replans=state.replans + decision.replanned)
    else:
        moves = step_commands(state.pose.heading, decision.heading, config.search_profile)
        cell = state.known.neighbour(state.pose.cell, decision.heading)
        if not state.known.contains(cell):
            raise InvalidMazeError(f"a step from {state.pose.cell} to the {decision.heading.name.lower()} leaves the maze")
        commands = list(state.commands)
        commands[phase_index] = commands[phase_index] + moves
        # The wall just crossed is open: the mouse is through it.
        known, changed = apply_walls(state.known, ((state.pose.cell, decision.heading, WallState.OPEN),) + sensed)
        state = dataclasses.replace(
            state, known=known, pose=Pose(cell, decision.heading), memory=decision.memory,
            path=state.path + (cell,), commands=tuple(commands), steps=state.steps + 1,
            replans=state.replans + decision.replanned)
    if changed and state.proof is not None:
        walls = flat_walls(state.known)
        if any(walls[index] == WallState.WALL for index in changed if index in state.proof.walls):
            state = dataclasses.replace(state, proof=proof_plan(state.known, config),
                                        proof_replans=state.proof_replans + 1)
    return _next_phase(state)


def unread_proof_wall(state: ExploreState) -> Heading | None:
    """The side of the mouse's cell with a wall the proof plan crosses that is still unknown
    (ahead first, then right, left, back), or ``None``. With the classic sensors there is
    never one: entering a cell reads every wall but the one crossed. A sensor set that
    misses a side (``left,right``: the wall ahead) can leave one beside the mouse in a target
    cell, where the strategy, already on a target, has no step to take."""
    if state.phase != Phase.EXPLORE or state.proof is None:
        return None
    walls = flat_walls(state.known)
    (x, y), heading = state.pose.cell, state.pose.heading
    for side in (heading, heading.right, heading.left, heading.back):
        index = wall_at(state.known.width, state.known.height, x, y, int(side))
        if index in state.proof.walls and walls[index] == WallState.UNKNOWN:
            return side
    return None


def next_decision(state: ExploreState, strategy: Strategy) -> Decision:
    """The next step of the run: where a wall the proof plan crosses is unknown beside the
    mouse (:func:`unread_proof_wall`), a step at it, which learns it either way (crossing
    proves it open, a bump proves it closed); otherwise the strategy's step towards the
    phase's targets. Every runner (a maze file, mms, the link) decides through here."""
    side = unread_proof_wall(state)
    if side is not None:
        return Decision(side, None, replanned=False)
    return strategy.decide(state.known, state.pose, state.targets(), state.memory)


def phase_times(state: ExploreState, model: TimingModel) -> tuple[float, float, float]:
    """Seconds of the search, explore and return phases, each from rest to rest."""
    from planner.timing.program import time_program

    return tuple(time_program(merge_straights(commands), model).time_s if commands else 0.0
                 for commands in state.commands)  # type: ignore[return-value]


# --------------------------------------------------------------------------- against a maze file

@dataclass(frozen=True)
class CellRecord:
    """One step of a run: where the mouse went, in which phase, and the planner's time
    spent deciding it (strategy plus proof upkeep, by the injected clock)."""

    cell: Cell
    phase: Phase
    planner_s: float
    replanned: bool


@dataclass(frozen=True)
class ExploreResult:
    """A finished run against a known truth, in the names ``micromouse explore --json`` uses."""

    strategy: str
    success: bool
    search_time_s: float | None
    return_time_s: float | None
    explore_time_s: float | None
    cells_visited: int
    fast_run_time_s: float | None
    optimal_fast_run_time_s: float | None
    state: ExploreState
    records: tuple[CellRecord, ...]
    fast_run: "FastestPlan | None" = None  # the fast run on the final known map

    def as_json(self) -> dict[str, object]:
        def rounded(value: float | None) -> float | None:
            return None if value is None else round(value, 6)

        return {"strategy": self.strategy, "success": self.success,
                "search_time_s": rounded(self.search_time_s),
                "return_time_s": rounded(self.return_time_s),
                "explore_time_s": rounded(self.explore_time_s),
                "cells_visited": self.cells_visited,
                "fast_run_time_s": rounded(self.fast_run_time_s),
                "optimal_fast_run_time_s": rounded(self.optimal_fast_run_time_s)}


def run_steps(truth: Maze, strategy: Strategy, config: ExploreConfig, *,
              clock: Callable[[], float] = time.perf_counter
              ) -> Iterator[tuple[ExploreState, CellRecord | None]]:
    """The run against ``truth`` (unknown walls in it count as walls), one state per step;
    the first has no record. The last state is finished."""
    truth = truth.known()
    state = begin(initial_knowledge(truth), config)
    yield state, None
    while not state.finished:
        started = clock()
        decision = next_decision(state, strategy)
        bumped = False
        sensed: tuple[tuple[Cell, Heading, WallState], ...] = ()
        if decision.heading is not None:
            heading = decision.heading
            if truth.wall(state.pose.cell, heading) != WallState.OPEN:
                bumped, sensed = True, ((state.pose.cell, heading, truth.wall(state.pose.cell, heading)),)
            else:
                sensed = sensed_walls(truth, truth.neighbour(state.pose.cell, heading), heading,
                                      config.sensors)
        phase = state.phase
        state = advance(state, decision, sensed, config, bumped=bumped)
        yield state, CellRecord(state.pose.cell, phase, clock() - started, decision.replanned)


def finish(truth: Maze, strategy_name: str, state: ExploreState, records: tuple[CellRecord, ...],
           config: ExploreConfig) -> ExploreResult:
    """The result of a finished run: phase times, the fast run on the final known map
    against the fast run with the whole maze known."""
    from planner.route.fastest import plan_fastest

    search_s, explore_s, return_s = phase_times(state, config.model)
    reached_goal = any(cell in truth.goals for cell in state.path)
    proven = state.phase in (Phase.RETURN, Phase.DONE) or (state.phase == Phase.FAILED and state.proven)
    try:
        fast_run = plan_fastest(state.known.known(), config.model, config.fast_profile)
    except NoRouteError:
        fast_run = None
    try:
        optimal: float | None = plan_fastest(truth.known(), config.model, config.fast_profile).time_s
    except NoRouteError:
        optimal = None
    return ExploreResult(
        strategy=strategy_name, success=state.phase == Phase.DONE,
        search_time_s=search_s if reached_goal else None,
        return_time_s=return_s if state.phase == Phase.DONE else None,
        explore_time_s=search_s + explore_s if proven else None,
        cells_visited=len(set(state.path)),
        fast_run_time_s=None if fast_run is None else fast_run.time_s,
        optimal_fast_run_time_s=optimal, state=state, records=records, fast_run=fast_run)


def explore(truth: Maze, strategy: Strategy, config: ExploreConfig, *,
            clock: Callable[[], float] = time.perf_counter) -> ExploreResult:
    """Search ``truth`` with ``strategy`` from its start, knowing only the boundary and the
    start cell; the whole run to its end."""
    records: list[CellRecord] = []
    state: ExploreState | None = None
    for state, record in run_steps(truth, strategy, config, clock=clock):
        if record is not None:
            records.append(record)
    assert state is not None
    return finish(truth, strategy.name, state, tuple(records), config)
