"""A fake mackorone/mms simulator, written from the protocol facts in issue 14 (the real
one needs Qt and a display), to test ``micromouse mms`` against.

One command a line from the algorithm; a reply line for the commands that have one:
``mazeWidth``/``mazeHeight`` a number; ``wallFront|wallRight|wallLeft|wallBack [N]`` (N half
steps away, default 1) and ``wasReset`` ``true``/``false``; ``turnLeft|turnRight|turnLeft45|
turnRight45|ackReset`` ``ack``; ``moveForward [N]``/``moveForwardHalf [N]`` ``ack``, or
``crash`` if a wall stops the mouse part-way (it moves what it can first and stops at the
last point before the wall, a cell centre on a straight; a distance of 0 crashes);
``getStat NAME`` a number or -1, the distances in half cells *requested* (mms adds a move's
whole distance before it moves, crash or not). ``setWall X Y D``, ``clearWall X Y D``,
``setColor X Y C``, ``clearColor X Y``, ``clearAllColor``, ``setText X Y TEXT``,
``clearText X Y``, ``clearAllText``: no reply, applied at once. An unknown or malformed
command gets no reply at all. The mouse starts in (0, 0) facing north; walls ``n e s w``;
distance statistics count half cells.

Geometry: the planner's half-cell lattice (cell (x, y)'s centre is (2x+1, 2y+1)), eight
headings. A half step moves one lattice unit along the heading: along the grid from a centre
to a wall midpoint and on, or diagonally from a wall midpoint to the next. A point is
passable when it is a cell centre or an open wall midpoint (posts never).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from planner.maze import Heading, Maze, WallState

LATTICE = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
STATS = ("total-distance", "total-turns", "best-run-distance", "best-run-turns",
         "current-run-distance", "current-run-turns", "total-effective-distance",
         "best-run-effective-distance", "current-run-effective-distance", "score")


@dataclass
class FakeMms:
    maze: Maze
    blind: set[tuple[int, int]] = field(default_factory=set)  # wall midpoints the sensors miss
    reset_after_moves: int | None = None                       # press reset after this many moves
    x: int = 1
    y: int = 1
    d: int = 0
    distance: int = 0
    turns: int = 0
    moves: int = 0
    crashes: int = 0
    reset_pending: bool = False
    walls_drawn: set[tuple[int, int, str]] = field(default_factory=set)
    texts: dict[tuple[int, int], str] = field(default_factory=dict)
    colors: dict[tuple[int, int], str] = field(default_factory=dict)
    unanswered: list[str] = field(default_factory=list)
    cells_entered: list[tuple[int, int]] = field(default_factory=list)  # each cell centre reached, in order
    history: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.maze = self.maze.known()

    # ------------------------------------------------------------ the lattice

    def passable(self, px: int, py: int) -> bool:
        if not (0 <= px <= 2 * self.maze.width and 0 <= py <= 2 * self.maze.height):
            return False
        if px % 2 == 1 and py % 2 == 1:
            return True
        if px % 2 == 0 and py % 2 == 0:
            return False
        return self._wall_at(px, py) == WallState.OPEN

    def _wall_at(self, px: int, py: int) -> WallState:
        if px % 2 == 0:   # vertical wall: west of cell (px/2, (py-1)/2), or the east boundary
            cell, side = (px // 2, (py - 1) // 2), Heading.WEST
            if cell[0] == self.maze.width:
                cell, side = (cell[0] - 1, cell[1]), Heading.EAST
        else:             # horizontal wall: south of cell ((px-1)/2, py/2), or the north boundary
            cell, side = ((px - 1) // 2, py // 2), Heading.SOUTH
            if cell[1] == self.maze.height:
                cell, side = (cell[0], cell[1] - 1), Heading.NORTH
        return self.maze.wall(cell, side)

    def sees_wall(self, heading: int, n: int) -> bool:
        dx, dy = LATTICE[heading % 8]
        px, py = self.x + n * dx, self.y + n * dy
        if not (0 <= px <= 2 * self.maze.width and 0 <= py <= 2 * self.maze.height):
            return True
        if px % 2 == 1 and py % 2 == 1:
            return False
        if px % 2 == 0 and py % 2 == 0:
            return True
        return self._wall_at(px, py) != WallState.OPEN and (px, py) not in self.blind

    @property
    def cell(self) -> tuple[int, int] | None:
        return ((self.x - 1) // 2, (self.y - 1) // 2) if self.x % 2 and self.y % 2 else None

    # ------------------------------------------------------------ commands

    def handle(self, line: str) -> str | None:
        """The reply to one command line, or None (no reply: none due, or not understood)."""
        self.history.append(line)
        parts = line.split(" ")
        name, args = parts[0], parts[1:]
        try:
            reply = self._dispatch(name, args)
        except (ValueError, IndexError):
            reply = "?"
        if reply == "?":
            self.unanswered.append(line)
            return None
        return reply

    def _count(self, args: list[str]) -> int:
        if len(args) > 1:
            raise ValueError(args)
        return int(args[0]) if args else 1

    def _dispatch(self, name: str, args: list[str]) -> str | None:
        if name in ("mazeWidth", "mazeHeight") and not args:
            return str(self.maze.width if name == "mazeWidth" else self.maze.height)
        sides = {"wallFront": 0, "wallRight": 2, "wallBack": 4, "wallLeft": 6}
        if name in sides:
            return "true" if self.sees_wall(self.d + sides[name], self._count(args)) else "false"
        if name == "wasReset" and not args:
            return "true" if self.reset_pending else "false"
        if name == "ackReset" and not args:
            # As in mms: pressing reset only raises the flag; acknowledging it moves the
            # mouse back to the start (so the algorithm never senses from the wrong cell).
            if self.reset_pending:
                self.x, self.y, self.d = 1, 1, 0
            self.reset_pending = False
            return "ack"
        turns = {"turnLeft": -2, "turnRight": 2, "turnLeft45": -1, "turnRight45": 1}
        if name in turns and not args:
            self.d = (self.d + turns[name]) % 8
            self.turns += 1
            return "ack"
        if name in ("moveForward", "moveForwardHalf"):
            count = self._count(args)
            return self._move(2 * count if name == "moveForward" else count)
        if name == "getStat" and len(args) == 1:
            if args[0] not in STATS:
                return "-1"
            return str({"total-distance": self.distance, "current-run-distance": self.distance,
                        "total-turns": self.turns, "current-run-turns": self.turns}.get(args[0], -1))
        if name in ("setWall", "clearWall") and len(args) == 3 and args[2] in ("n", "e", "s", "w"):
            key = (int(args[0]), int(args[1]), args[2])
            (self.walls_drawn.add if name == "setWall" else self.walls_drawn.discard)(key)
            return None
        if name == "setColor" and len(args) == 3 and len(args[2]) == 1:
            self.colors[(int(args[0]), int(args[1]))] = args[2]
            return None
        if name == "clearColor" and len(args) == 2:
            self.colors.pop((int(args[0]), int(args[1])), None)
            return None
        if name == "setText" and len(args) >= 3:
            self.texts[(int(args[0]), int(args[1]))] = " ".join(args[2:])
            return None
        if name == "clearText" and len(args) == 2:
            self.texts.pop((int(args[0]), int(args[1])), None)
            return None
        if name in ("clearAllColor", "clearAllText") and not args:
            (self.colors if name == "clearAllColor" else self.texts).clear()
            return None
        return "?"

    def _move(self, half_steps: int) -> str:
        self.moves += 1
        if half_steps <= 0:
            self.crashes += 1
            return "crash"
        # As the real mms: the requested distance counts before the mouse moves, so a move
        # that crashes part-way still adds all of it (the statistic cannot locate a crash).
        self.distance += half_steps
        dx, dy = LATTICE[self.d]
        for _ in range(half_steps):
            if not self.passable(self.x + dx, self.y + dy):
                self.crashes += 1
                return "crash"
            self.x, self.y = self.x + dx, self.y + dy
            if self.x % 2 and self.y % 2:
                self.cells_entered.append(((self.x - 1) // 2, (self.y - 1) // 2))
        if self.reset_after_moves is not None and self.moves >= self.reset_after_moves:
            self.reset_after_moves = None
            self.reset_pending = True
        return "ack"
