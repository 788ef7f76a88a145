"""A mouse algorithm for mackorone/mms, the simulator most micromouse builders use.

mms starts the algorithm as a program and talks to it one command a line (LF): the algorithm
writes a command on its stdout and, for commands that have one, reads the reply on its stdin.

* ``mazeWidth``, ``mazeHeight`` -> a number; ``wallFront [N]``, ``wallRight [N]``,
  ``wallLeft [N]``, ``wallBack [N]`` (N half steps away, default 1) and ``wasReset`` ->
  ``true`` / ``false``; ``getStat NAME`` -> a number, or -1;
* ``turnLeft``, ``turnRight``, ``turnLeft45``, ``turnRight45``, ``ackReset`` -> ``ack``;
  ``moveForward [N]`` and ``moveForwardHalf [N]`` -> ``ack``, or ``crash`` when a wall stops
  the mouse part-way (it moves what it can first; a distance of 0 crashes);
* ``setWall X Y D``, ``clearWall X Y D``, ``setColor X Y C``, ``clearColor X Y``,
  ``clearAllColor``, ``setText X Y TEXT``, ``clearText X Y``, ``clearAllText``: no reply.

An unknown or malformed command gets no reply at all, so this client only ever sends the
commands above, well formed. Pipelined commands are answered in order (the client asks for
the three walls of a cell at once). The mouse starts in cell (0, 0), bottom-left, facing
north; wall directions are ``n e s w``; distance statistics count half cells; mms marks the
run complete only when the algorithm exits with status 0, and discards moves not yet
acknowledged then, so the client reads every reply before it returns.

The client (:class:`MmsClient`) runs the explorer (:mod:`planner.explore.explorer`): it
searches with a strategy, stepping a cell at a time (``turnLeft``/``turnRight`` then
``moveForward``), senses the front, left and right walls in each cell, draws the walls it
knows (``setWall``) and the strategy's cell distances (``setText``) as it goes, returns to the
start once the fast run is proven, and makes the fast run with the fast profile's commands
translated to mms moves (:func:`mms_moves`: 45 degree turns and half steps make the
diagonals). A ``crash`` is handled, not fatal: the wall is recorded, the position found
(mms stops the mouse at the last point before the wall; its distance statistics count the
whole requested move, so they cannot say where: ``wallBack`` readings against the known map
do), and the mouse re-senses and re-plans. A reset in the
simulator (``wasReset``) is acknowledged and the search starts again from the start cell,
keeping the map.

Geometry of moves (the half-cell lattice of :mod:`planner.maze.lattice`): the mouse stands on a
cell centre facing along the grid, or on a wall midpoint facing diagonally; a half step moves
it one lattice unit along the grid, or one diagonal unit (wall midpoint to wall midpoint).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

from planner.commands import Command, Op, turn_kind
from planner.errors import InvalidMazeError, NoRouteError, PlannerError
from planner.maze import Cell, Heading, Maze, WallState, classic_goals
from planner.explore.explorer import (ExploreConfig, ExploreState, Phase, advance, begin,
                                      next_decision, phase_times)
from planner.explore.sensing import SIDES, apply_walls, flat_walls, lattice_wall_index
from planner.explore.strategies import Decision, Pose, Strategy, flood_distances

WALL_LETTERS = "nesw"


class MmsError(PlannerError, RuntimeError):
    """The simulator answered something the protocol does not allow, or went away."""


def _turns(eighths: int) -> list[str]:
    """mms commands for a heading change in 45 degree steps (clockwise positive)."""
    eighths = (eighths + 4) % 8 - 4
    if eighths in (-4, 4):
        return ["turnRight", "turnRight"]
    commands = []
    side = "Right" if eighths > 0 else "Left"
    for _ in range(abs(eighths) // 2):
        commands.append(f"turn{side}")
    if abs(eighths) % 2:
        commands.append(f"turn{side}45")
    return commands


def mms_moves(program: Sequence[Command], *, diagonal: bool = False) -> list[str]:
    """The mms commands that run ``program`` (planner commands) from a pose on a cell
    centre (``diagonal`` False) or a wall midpoint facing diagonally."""
    out: list[str] = []
    for command in program:
        op = command.op
        side = "Right" if op.eighths > 0 else "Left"
        turn90, turn45 = f"turn{side}", f"turn{side}45"
        kind = turn_kind(op)
        if op == Op.STOP:
            continue
        if op == Op.FORWARD:
            out.append(f"moveForward {command.count}")
        elif op == Op.DIAGONAL:
            out.append(f"moveForwardHalf {command.count}")
        elif op.is_pivot:
            out += _turns(op.eighths)
        elif kind == "FS90":
            out += [turn90, "moveForward 1"]
        elif kind == "F90":
            out += ["moveForward 1", turn90, "moveForward 1"]
        elif kind == "F180":
            out += ["moveForward 1", turn90, "moveForward 1", turn90, "moveForward 1"]
        elif kind == "F45":
            out += ["moveForwardHalf 1", turn45, "moveForwardHalf 1"]
        elif kind == "F135" and not diagonal:
            out += ["moveForward 1", turn90, "moveForwardHalf 1", turn45, "moveForwardHalf 1"]
        elif kind == "F135":
            out += ["moveForwardHalf 1", turn45, "moveForwardHalf 1", turn90, "moveForward 1"]
        elif kind == "FV90":
            out += ["moveForwardHalf 1", turn90, "moveForwardHalf 1"]
        else:  # pragma: no cover - every Op is handled above
            raise InvalidMazeError(f"no mms moves for {command.text}")
        diagonal ^= op.eighths % 2 == 1
    return merge_moves(out)


def merge_moves(commands: Sequence[str]) -> list[str]:
    """Consecutive moves of one kind as one (``moveForward 14``, ``moveForward 1`` ->
    ``moveForward 15``): the mouse rolls through, as the planner timed it, and mms counts
    the run in fewer, longer moves."""
    out: list[str] = []
    for command in commands:
        name, _, argument = command.partition(" ")
        if out and name in ("moveForward", "moveForwardHalf") and out[-1].partition(" ")[0] == name:
            previous = out[-1].partition(" ")[2]
            out[-1] = f"{name} {int(previous or 1) + int(argument or 1)}"
        else:
            out.append(command)
    return out


def half_steps(command: str) -> int:
    """The half steps an mms move asks for (0 for anything else)."""
    name, _, argument = command.partition(" ")
    count = int(argument) if argument else 1
    return 2 * count if name == "moveForward" else count if name == "moveForwardHalf" else 0


_LATTICE = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))


@dataclass
class LatticePose:
    """Where the mouse is on the half-cell lattice, heading in eighths (0 = north)."""

    x: int
    y: int
    d: int

    @classmethod
    def at(cls, pose: Pose) -> "LatticePose":
        return cls(2 * pose.cell[0] + 1, 2 * pose.cell[1] + 1, 2 * int(pose.heading))

    def moved(self, steps: int) -> "LatticePose":
        dx, dy = _LATTICE[self.d]
        return LatticePose(self.x + steps * dx, self.y + steps * dy, self.d)

    def turned(self, command: str) -> "LatticePose":
        change = {"turnLeft": -2, "turnRight": 2, "turnLeft45": -1, "turnRight45": 1}[command]
        return LatticePose(self.x, self.y, (self.d + change) % 8)

    @property
    def centred(self) -> bool:
        return self.x % 2 == 1 and self.y % 2 == 1 and self.d % 2 == 0

    def pose(self) -> Pose:
        return Pose(((self.x - 1) // 2, (self.y - 1) // 2), Heading(self.d // 2))


def _lattice_blocked(known: Maze, px: int, py: int) -> bool | None:
    """Whether half-cell point ``(px, py)`` is a wall as ``wallFront``/``wallBack`` read it
    (outside the maze and posts are; cell centres are not), by the known map; ``None`` for a
    wall not known yet."""
    if not (0 <= px <= 2 * known.width and 0 <= py <= 2 * known.height):
        return True
    index = lattice_wall_index(known.width, known.height, px, py)
    if index is None:
        return px % 2 == 0 and py % 2 == 0   # a post, or a cell centre
    state = flat_walls(known)[index]
    return None if state == WallState.UNKNOWN else bool(state == WallState.WALL)


@dataclass
class MmsClient:
    """The mms algorithm: ``send`` writes one command line, ``receive`` reads one reply line.

    ``run()`` returns the process exit status: 0 once the fast run reached the goal, 1
    when the maze has no route to it."""

    send: Callable[[str], None]
    receive: Callable[[], str]
    strategy: Strategy
    config: ExploreConfig
    log: Callable[[str], None] = lambda text: None
    drawn_text: dict[Cell, str] = field(default_factory=dict)
    crashes: int = 0
    resets: int = 0
    position: Pose = Pose((0, 0), Heading.NORTH)
    crashed_into: tuple[Cell, Heading, WallState] | None = None
    visited: set[Cell] = field(default_factory=set)   # every cell the searches entered

    @property
    def cells_visited(self) -> int:
        """Distinct cells entered by every search of the run, before and after resets and
        crashes (each search's state starts its path afresh), the start included."""
        return len(self.visited)

    # ------------------------------------------------------------ protocol

    def ask(self, *commands: str) -> list[str]:
        """Send commands that each have a reply (pipelined), and read the replies in order."""
        for command in commands:
            self.send(command)
        replies = []
        for command in commands:
            reply = self.receive()
            if reply == "":
                raise MmsError(f"the simulator closed the line waiting for the reply to {command!r}")
            replies.append(reply.strip())
        return replies

    def _number(self, command: str) -> int:
        reply = self.ask(command)[0]
        try:
            return int(reply)
        except ValueError:
            raise MmsError(f"{command!r} answered {reply!r}, not a number") from None

    def _bool(self, reply: str, command: str) -> bool:
        if reply not in ("true", "false"):
            raise MmsError(f"{command!r} answered {reply!r}, not true or false")
        return reply == "true"

    def _move(self, command: str) -> bool:
        """A move or turn; True on ``ack``, False on ``crash``."""
        reply = self.ask(command)[0]
        if reply not in ("ack", "crash"):
            raise MmsError(f"{command!r} answered {reply!r}, not ack or crash")
        if reply == "crash":
            self.crashes += 1
        return reply == "ack"

    # ------------------------------------------------------------ sensing and drawing

    def sense(self, pose: Pose) -> tuple[tuple[Cell, Heading, WallState], ...]:
        """Ask the simulator for the walls the configured sensors see, all at once."""
        names = {"front": "wallFront", "right": "wallRight", "back": "wallBack", "left": "wallLeft"}
        sides = [side for side in SIDES if side in self.config.sensors.sides]
        replies = self.ask(*(names[side] for side in sides))
        return tuple((pose.cell, pose.heading.turned(SIDES.index(side)),
                      WallState.WALL if self._bool(reply, names[side]) else WallState.OPEN)
                     for side, reply in zip(sides, replies))

    def draw_walls(self, known: Maze, walls: Sequence[tuple[Cell, Heading, WallState]]) -> None:
        for cell, heading, state in walls:
            if state == WallState.WALL:
                self.send(f"setWall {cell[0]} {cell[1]} {WALL_LETTERS[heading]}")

    def draw_distances(self, known: Maze, targets: frozenset[Cell]) -> None:
        """The strategy's flood distances to its current targets, only where they changed."""
        if not targets:
            return
        distance = flood_distances(known, targets)
        for x, y in known.cells():
            value = distance[x, y]
            text = "" if value == float("inf") else str(int(value))
            if self.drawn_text.get((x, y), "") != text:
                self.send(f"setText {x} {y} {text}" if text else f"clearText {x} {y}")
                self.drawn_text[(x, y)] = text

    # ------------------------------------------------------------ the run

    def start_map(self) -> Maze:
        width, height = self._number("mazeWidth"), self._number("mazeHeight")
        if width < 1 or height < 1:
            raise MmsError(f"the simulator reports a {width}x{height} maze")
        return Maze.empty(width, height, inner=WallState.UNKNOWN, start=(0, 0),
                          goals=classic_goals(width, height), start_heading=Heading.NORTH)

    def run(self) -> int:
        self.send("clearAllText")
        self.send("clearAllColor")
        known = self.start_map()
        check_size = getattr(self.strategy, "check_size", None)
        if check_size is not None:   # a learned policy refuses a maze larger than it knows
            check_size(known.width, known.height)
        start = Pose(known.start, Heading.NORTH)
        known, _ = apply_walls(known, self.sense(start))
        self.draw_walls(known, [(start.cell, h, known.wall(start.cell, h)) for h in Heading])
        state = begin(known, self.config)
        while True:
            state = self.search(state)
            if state.phase == Phase.FAILED:
                self.log(f"mms: search failed: {state.failure}")
                return 1
            if state.phase == Phase.DONE:
                self._report(state)
                if self.fast_run(state):
                    return 0
                # A crash in the fast run: the wall goes on the map; search again from here.
                known = state.known
                if self.crashed_into is not None:
                    known, _ = apply_walls(known, (self.crashed_into,), overwrite=True)
                    self.draw_walls(known, (self.crashed_into,))
                state = begin(known, self.config, self.position)

    def search(self, state: ExploreState) -> ExploreState:
        """Run the explorer until it is done or failed, over the line."""
        while not state.finished:
            if self._bool(self.ask("wasReset")[0], "wasReset"):
                self.ask("ackReset")
                self.resets += 1
                self.log("mms: reset, searching again from the start with the map kept")
                self.visited.update(state.path)
                state = begin(state.known, self.config)
                continue
            targets = state.targets()
            self.draw_distances(state.known, targets)
            decision = next_decision(state, self.strategy)
            if decision.heading is None:
                state = advance(state, decision, (), self.config)
                break
            state = self.step(state, decision)
        self.position = state.pose
        self.visited.update(state.path)
        return state

    def step(self, state: ExploreState, decision: Decision) -> ExploreState:
        assert decision.heading is not None
        quarters = (decision.heading - state.pose.heading) % 4
        for command in _turns(2 * quarters):
            self._move(command)
        if self._move("moveForward 1"):
            entered = Pose(state.known.neighbour(state.pose.cell, decision.heading), decision.heading)
            sensed = self.sense(entered)
            state = advance(state, decision, sensed, self.config)
            self.draw_walls(state.known, sensed)
            return state
        # A crash from a cell centre leaves the mouse where it was: the wall is there.
        wall = ((state.pose.cell, decision.heading, WallState.WALL),)
        self.draw_walls(state.known, wall)
        return advance(state, decision, wall, self.config, bumped=True)

    def fast_run(self, state: ExploreState) -> bool:
        """Face the start heading, then run the fastest program on the known map; True when
        it reached the goal, False after a crash (the position is then re-read)."""
        from planner.route.fastest import plan_fastest

        pose = state.pose
        for command in _turns(2 * ((Heading.NORTH - pose.heading) % 4)):
            self._move(command)
        known = state.known.known().replace(start=pose.cell, start_heading=Heading.NORTH)
        try:
            plan = plan_fastest(known, self.config.model, self.config.fast_profile)
        except NoRouteError:
            raise MmsError("no fast run on the known map after the search") from None
        self.log(f"mms: fast run {' '.join(c.text for c in plan.program)} ({plan.time_s:.3f} s predicted)")
        for cell in plan.route.cells:
            self.send(f"setColor {cell[0]} {cell[1]} G")
        lattice = LatticePose.at(Pose(pose.cell, Heading.NORTH))
        for command in mms_moves(plan.program):
            if command.startswith("turn"):
                self._move(command)
                lattice = lattice.turned(command)
                continue
            if self._move(command):
                lattice = lattice.moved(half_steps(command))
                continue
            lattice = self._crash_point(state.known, lattice, half_steps(command))
            self.crashed_into = self._wall_ahead(state.known, lattice)
            self.position = self._recover(state.known, lattice)
            self.log(f"mms: crash in the fast run, at {self.position.cell}; searching again")
            return False
        return True

    def _crash_point(self, known: Maze, start: LatticePose, requested: int) -> LatticePose:
        """Where a move of ``requested`` half steps from ``start`` stopped on ``crash``.

        mms stops the mouse at the last point before the wall, and its distance statistics
        count the whole requested move, crash or not, so they cannot tell how far it got.
        The mouse stood ``k`` half steps along the ray (0 <= k < requested, the next point a
        wall midpoint). ``wallBack n`` reads the lattice points behind it: the ``k`` it drove
        over are open, then come the points behind ``start``, which the known map predicts
        out to the maze's edge; the one ``k`` that agrees with every known one is where it is."""
        dx, dy = _LATTICE[start.d]
        behind: list[bool | None] = []   # the map's say on each point behind start: wall, open, unknown
        px, py = start.x, start.y
        while 0 <= px <= 2 * known.width and 0 <= py <= 2 * known.height:
            px, py = px - dx, py - dy
            behind.append(_lattice_blocked(known, px, py))
        reach = requested - 1 + len(behind)
        replies = [self._bool(reply, "wallBack") for reply in
                   self.ask(*(f"wallBack {n}" for n in range(1, reach + 1)))]
        candidates = []
        for k in range(requested):
            ahead = start.moved(k + 1)
            if ahead.x % 2 == 1 and ahead.y % 2 == 1:
                continue          # a cell centre stops nothing
            if any(replies[:k]):
                continue          # the points it drove over were open
            if all(known_state is None or known_state == reply
                   for known_state, reply in zip(behind, replies[k:k + len(behind)])):
                candidates.append(k)
        if len(candidates) != 1:
            where = "nowhere" if not candidates else f"{len(candidates)} places"
            raise MmsError(f"lost the mouse after a crash: what it senses behind it fits {where} "
                           f"on the {requested} half steps from half-cell point ({start.x}, {start.y})")
        return start.moved(candidates[0])

    def _wall_ahead(self, known: Maze, lattice: LatticePose) -> tuple[Cell, Heading, WallState] | None:
        """The wall a crash stopped the mouse at: the next lattice point ahead, a wall midpoint
        (``None`` if that point is not one)."""
        ahead = lattice.moved(1)
        if ahead.x % 2 == 0 and ahead.y % 2 == 1:
            column, row = ahead.x // 2, (ahead.y - 1) // 2
            cell, side = ((column, row), Heading.WEST) if column < known.width else ((column - 1, row), Heading.EAST)
        elif ahead.x % 2 == 1 and ahead.y % 2 == 0:
            column, row = (ahead.x - 1) // 2, ahead.y // 2
            cell, side = ((column, row), Heading.SOUTH) if row < known.height else ((column, row - 1), Heading.NORTH)
        else:
            return None
        return (cell, side, WallState.WALL) if known.contains(cell) else None

    def _recover(self, known: Maze, lattice: LatticePose) -> Pose:
        """From wherever a crash left the mouse, onto a cell centre facing along the grid."""
        if lattice.x % 2 == 1 and lattice.y % 2 == 1:
            if lattice.d % 2:
                self._move("turnLeft45")
                lattice = lattice.turned("turnLeft45")
            return lattice.pose()
        # On a wall midpoint: turn to the nearer heading that leads into a cell centre.
        for command in ("turnLeft45", "turnRight45") if lattice.d % 2 else ("turnRight", "turnLeft"):
            turned = lattice.turned(command)
            ahead = turned.moved(1)
            if ahead.x % 2 == 1 and ahead.y % 2 == 1 and 0 < ahead.x < 2 * known.width \
                    and 0 < ahead.y < 2 * known.height:
                self._move(command)
                if self._move("moveForwardHalf 1"):
                    return ahead.pose()
                lattice = turned
        raise MmsError(f"stuck at half-cell point ({lattice.x}, {lattice.y}) after a crash")

    def _report(self, state: ExploreState) -> None:
        search_s, explore_s, return_s = phase_times(state, self.config.model)
        self.log(f"mms: {self.cells_visited} cells visited; search {search_s:.3f} s, explore "
                 f"until proven {search_s + explore_s:.3f} s, return {return_s:.3f} s "
                 f"(predicted, {self.config.model.name}); {self.crashes} crashes, {self.resets} resets")
