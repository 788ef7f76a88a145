"""The calibration run plan: one program that drives a mouse through every motion primitive.

:func:`collection_program` builds, for an open area (a maze without inner walls, or any maze
with room), a single program made of *trials*, each exciting some parameters of the timing
model form (``planner.timing.calibrate.form``):

* straights of 1 to ``max_cells`` cells at each cruise speed (the model's ``speeds``, its top
  speed, and 60% of it, so acceleration and per-command overhead separate), from rest to rest;
* every smooth turn kind of the model, left and right, from a standstill (after ``STOP``),
  out of a straight (``F n`` then the turn) and after another turn, followed by a pivot
  entered moving (the pivot's entry cost);
* diagonal straights of 1 to ``max_segments`` segments between 45 and 135 degree turns, V90s
  between two diagonals, pivots at rest (L, R, U), ``STOP`` at rest (the overhead alone).

The trials are shuffled (seeded), then chained: each is placed from the pose the previous one
left, turned by a pivot or first moved by a short straight where it would leave the area;
every placement is walked through the maze lattice (``planner.maze.lattice.command_steps``) so the
program never meets a wall. The program starts with ``STOP`` (a board that starts a command
before the next one has arrived still times it right) and ends with ``STOP``.
"""

from __future__ import annotations

import random
from typing import Iterable, Sequence

from planner.commands import Command, Op
from planner.errors import PlannerError
from planner.maze.lattice import command_steps, lattice_open, start_pose
from planner.maze import Maze
from planner.timing.model import TimingModel

ORTHOGONAL_ENTRY = ("FS90", "F90", "F180", "F45", "F135")
_OPS = {("FS90", "L"): Op.SEARCH90_LEFT, ("FS90", "R"): Op.SEARCH90_RIGHT,
        ("F90", "L"): Op.TURN90_LEFT, ("F90", "R"): Op.TURN90_RIGHT,
        ("F180", "L"): Op.TURN180_LEFT, ("F180", "R"): Op.TURN180_RIGHT,
        ("F45", "L"): Op.TURN45_LEFT, ("F45", "R"): Op.TURN45_RIGHT,
        ("F135", "L"): Op.TURN135_LEFT, ("F135", "R"): Op.TURN135_RIGHT,
        ("FV90", "L"): Op.V90_LEFT, ("FV90", "R"): Op.V90_RIGHT}
_PIVOTS = (Op.PIVOT_LEFT, Op.PIVOT_RIGHT, Op.PIVOT_AROUND)


class CollectionError(PlannerError, ValueError):
    """An area or model the calibration run cannot be planned for."""


def _turn(kind: str, side: str) -> Command:
    return Command(_OPS[(kind, side)])


def cruise_speeds(model: TimingModel) -> tuple[float | None, ...]:
    """The speeds straights are driven at: top (None), 60% of top, and the model's speeds."""
    top = model.orthogonal.top_speed
    speeds: list[float | None] = [None, round(0.6 * top, 3)]
    speeds += [round(v, 3) for v in model.speeds if abs(v - top) > 1e-3 * top]
    return tuple(dict.fromkeys(speeds))


def trials(model: TimingModel, *, max_cells: int = 15, max_segments: int = 12,
           kinds: Iterable[str] | None = None, pivots: bool = True) -> list[tuple[Command, ...]]:
    """Every trial of the plan (unshuffled, unplaced)."""
    have = [k for k, _ in model.turns] if kinds is None else [k for k in kinds if model.has_turn(k)]
    out: list[tuple[Command, ...]] = []
    for speed in cruise_speeds(model):
        for n in range(1, max_cells + 1):
            out.append((Command(Op.FORWARD, n, speed), Command(Op.STOP)))
    if pivots:
        out += [(Command(op),) for op in _PIVOTS for _ in range(3)]
        out += [(Command(Op.STOP),)] * 4
    for kind in have:
        if kind not in ORTHOGONAL_ENTRY:
            continue
        exits_diagonal = kind in ("F45", "F135")
        for side in "LR":
            other = "R" if side == "L" else "L"
            turn = _turn(kind, side)
            after: tuple[Command, ...]
            if exits_diagonal:  # back to an orthogonal heading by the same kind
                after = (Command(Op.DIAGONAL, 2), _turn(kind, other))
            else:
                after = (Command(Op.PIVOT_LEFT if side == "R" else Op.PIVOT_RIGHT),) if pivots else \
                    (Command(Op.FORWARD, 1),)
            out.append((Command(Op.STOP), turn) + after)                       # from a standstill
            for n in (1, 3, 6):
                out.append((Command(Op.FORWARD, n), turn) + after)             # out of a straight
            slow = round(0.6 * model.orthogonal.top_speed, 3)
            for n in (2, 5):   # a slow straight speeds up to the turn's speed: times that speed
                out.append((Command(Op.FORWARD, n, slow), turn) + after)
            if not exits_diagonal:
                out.append((Command(Op.FORWARD, 2), turn, Command(Op.FORWARD, 2), Command(Op.STOP)))
                out.append((Command(Op.FORWARD, 1), turn, Command(Op.STOP)))   # braking from it
                out.append((Command(Op.FORWARD, 1), turn, _turn(kind, other), Command(Op.FORWARD, 1)))
    diagonal_turns = [k for k in ("F45", "F135") if k in have]
    for kind in diagonal_turns:
        for n in range(1, max_segments + 1):
            for side in "LR":
                other = "R" if side == "L" else "L"
                out.append((Command(Op.FORWARD, 1), _turn(kind, side), Command(Op.DIAGONAL, n),
                            _turn(kind, other), Command(Op.FORWARD, 1)))
        for n in range(2, max_segments + 1, 2):   # diagonal straights from rest to rest
            for side in "LR":
                other = "R" if side == "L" else "L"
                out.append((Command(Op.FORWARD, 1), _turn(kind, side), Command(Op.STOP), Command(Op.DIAGONAL, n),
                            Command(Op.STOP), _turn(kind, other), Command(Op.FORWARD, 1)))
    if "FV90" in have and diagonal_turns:
        kind = diagonal_turns[0]
        for side in "LR":
            other = "R" if side == "L" else "L"
            for n in (1, 2, 4):
                out.append((Command(Op.FORWARD, 1), _turn(kind, side), Command(Op.DIAGONAL, n),
                            _turn("FV90", other), Command(Op.DIAGONAL, n), _turn(kind, side),
                            Command(Op.FORWARD, 1)))
            out.append((Command(Op.FORWARD, 1), _turn(kind, side), Command(Op.DIAGONAL, 2), Command(Op.STOP),
                        _turn("FV90", other), Command(Op.DIAGONAL, 2), _turn(kind, side), Command(Op.FORWARD, 1)))
            for n in (1, 2, 4):   # braking out of a V90 times its speed
                out.append((Command(Op.FORWARD, 1), _turn(kind, side), Command(Op.DIAGONAL, n),
                            _turn("FV90", other), Command(Op.STOP), Command(Op.DIAGONAL, n), _turn(kind, side),
                            Command(Op.FORWARD, 1)))
    return out


def _mirror(trial: Sequence[Command]) -> tuple[Command, ...]:
    return tuple(Command(c.op.mirrored, c.count, c.speed) for c in trial)


class _Walker:
    def __init__(self, maze: Maze) -> None:
        self.grid = lattice_open(maze)

    def walk(self, commands: Sequence[Command], pose: tuple[int, int, int]) -> tuple[int, int, int] | None:
        """The pose after ``commands`` from ``pose``, or None if they meet a wall."""
        x, y, d = pose
        nx_, ny_ = self.grid.shape
        for command in commands:
            steps = command_steps(command, (x, y, d))
            if steps is None:
                return None
            for dx, dy in steps[0]:
                x, y = x + dx, y + dy
                if not (0 <= x < nx_ and 0 <= y < ny_) or not self.grid[x, y]:
                    return None
            d = steps[1]
        return (x, y, d)


def _placements(pose: tuple[int, int, int], max_cells: int) -> Iterable[tuple[Command, ...]]:
    """Prefixes that reorient (a pivot) or move (pivot, straight, pivot) the mouse first."""
    yield ()
    for op in _PIVOTS:
        yield (Command(op),)
    for k in range(1, max_cells + 1):
        for first in (None,) + _PIVOTS:
            for last in (None,) + _PIVOTS:
                prefix = tuple(Command(op) for op in (first,) if op) + (Command(Op.FORWARD, k),) + \
                    tuple(Command(op) for op in (last,) if op)
                yield prefix


def collection_program(maze: Maze, model: TimingModel, *, repeats: int = 2, seed: int = 1,
                       max_cells: int | None = None, max_segments: int = 12,
                       kinds: Iterable[str] | None = None, pivots: bool = True) -> tuple[Command, ...]:
    """The calibration run for ``maze`` (module docstring): ``repeats`` rounds of every trial,
    in a seeded random order, placed so that the whole program stays clear of walls."""
    if max_cells is None:
        max_cells = min(15, max(maze.width, maze.height) - 1)
    walker = _Walker(maze)
    rng = random.Random(seed)
    pose = start_pose(maze)
    program: list[Command] = [Command(Op.STOP)]
    skipped: list[str] = []
    chosen_kinds = list(kinds) if kinds is not None else None
    for _ in range(repeats):
        round_ = trials(model, max_cells=max_cells, max_segments=max_segments, kinds=chosen_kinds,
                        pivots=pivots)
        rng.shuffle(round_)
        for trial in round_:
            placed = False
            variants = [tuple(trial), _mirror(trial)]
            rng.shuffle(variants)
            for variant in variants:
                for prefix in _placements(pose, max_cells if pivots else 0):
                    if not pivots and any(c.op.is_pivot for c in prefix):
                        continue
                    end = walker.walk(prefix + variant, pose)
                    if end is not None and end[2] % 2 == 0:
                        program += prefix + variant
                        pose = end
                        placed = True
                        break
                if placed:
                    break
            if not placed:
                skipped.append(" ".join(c.text for c in trial))
    if skipped and len(skipped) * 4 > len(trials(model, max_cells=max_cells, kinds=chosen_kinds)) * repeats:
        raise CollectionError(f"the area has no room for {len(skipped)} of the calibration trials "
                              f"(first: {skipped[0]}): give a larger open area")
    program.append(Command(Op.STOP))
    return tuple(program)


def open_area(width: int = 16, height: int = 16) -> Maze:
    """An open area: walls only around it, the mouse at (0, 0) facing north."""
    from planner.maze import Heading

    return Maze.empty(width, height, start=(0, 0), goals=[(width - 1, height - 1)],
                      start_heading=Heading.NORTH)
