"""Checking a maze against the contest rules: every problem found, as values.

Problems come in a fixed order: the format's own (wall disagreements), then open or unknown
outer boundary, unknown walls, posts without a wall, an unenclosed start, no route.

"Post without a wall" follows the contest rule that every inner post touches at least one
wall. A post is exempt when all four cells around it are goal cells: for the classic 2x2
goal that is exactly its centre post, and for a larger goal area (half-size contests use
up to 3x3) it is each post inside the area, which is wall-free by design. Posts on the
outer boundary are covered by the boundary check; a post next to an unknown wall may yet
touch a wall and is not reported.

The post rule is a classic-contest rule (16x16 mazes of 180 mm cells). Half-size contests
(32x32 mazes of 90 mm cells) have no such rule: their mazes have open rooms, and every
Japanese half-size final in the corpus has dozens of bare posts outside its goal. So
:func:`check_maze` takes the ``rules``: ``classic`` checks posts, ``half-size`` does not;
by default the maze's size decides (:func:`default_rules`: larger than 16x16 is half-size).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from planner.maze.formats import ParsedMaze, read_maze_file
from planner.maze.model import Cell, Heading, Maze, WallState, reachable_cells
from planner.words import cell_text, cells_text, plural
from planner.maze.problems import (NO_ROUTE, OPEN_BOUNDARY, POST_WITHOUT_WALL, START_NOT_ENCLOSED,
                              UNKNOWN_BOUNDARY, UNKNOWN_WALLS, Problem)

RULES = ("classic", "half-size")
"""The contest rule sets a maze is checked against (see the module docstring)."""

Post = tuple[int, int]
"""A post by its lattice point ``(i, j)``: the south-west corner of cell ``(i, j)``."""


def boundary_cells(maze: Maze, state: WallState) -> tuple[Cell, ...]:
    """The cells with an outer-boundary wall in ``state``, sorted."""
    h, v = maze.horizontal_array(), maze.vertical_array()
    w, ht = maze.width, maze.height
    cells = {(x, 0) for x in range(w) if h[0, x] == state}
    cells |= {(x, ht - 1) for x in range(w) if h[ht, x] == state}
    cells |= {(0, y) for y in range(ht) if v[y, 0] == state}
    cells |= {(w - 1, y) for y in range(ht) if v[y, w] == state}
    return tuple(sorted(cells))


def _count_boundary(maze: Maze, state: WallState) -> int:
    h, v = maze.horizontal_array(), maze.vertical_array()
    return int((h[0] == state).sum() + (h[-1] == state).sum()
               + (v[:, 0] == state).sum() + (v[:, -1] == state).sum())


def unknown_wall_cells(maze: Maze) -> tuple[Cell, ...]:
    """The cells with at least one unknown wall, sorted."""
    return tuple(sorted(c for c in maze.cells()
                        if any(maze.wall(c, d) == WallState.UNKNOWN for d in Heading)))


def posts_without_wall(maze: Maze) -> tuple[Post, ...]:
    """Inner posts touching no wall (all four known open), less those inside the goal area."""
    h, v = maze.horizontal_array(), maze.vertical_array()
    open_ = WallState.OPEN
    # Post (i, j), 1 <= i < width, 1 <= j < height, touches horizontal[j][i-1], [j][i]
    # and vertical[j-1][i], [j][i].
    bare = ((h[1:-1, :-1] == open_) & (h[1:-1, 1:] == open_)
            & (v[:-1, 1:-1] == open_) & (v[1:, 1:-1] == open_))  # [j-1, i-1]
    goals = maze.goals
    posts = []
    for jj, ii in zip(*np.nonzero(bare)):
        i, j = int(ii) + 1, int(jj) + 1
        if {(i - 1, j - 1), (i, j - 1), (i - 1, j), (i, j)} <= goals:
            continue
        posts.append((i, j))
    return tuple(sorted(posts))


def default_rules(maze: Maze) -> str:
    """``half-size`` for a maze larger than the classic 16x16, else ``classic``."""
    return "half-size" if max(maze.width, maze.height) > 16 else "classic"


def check_maze(parsed: ParsedMaze, *, rules: str | None = None) -> tuple[Problem, ...]:
    """Every problem of a parsed maze under ``rules`` (:data:`RULES`; None: by its size):
    its format problems, then the maze-level ones."""
    maze = parsed.maze
    rules = rules or default_rules(maze)
    if rules not in RULES:
        raise ValueError(f"rules {rules!r} is not one of {', '.join(RULES)}")
    problems = list(parsed.problems)
    for state, code, word in ((WallState.OPEN, OPEN_BOUNDARY, "missing"),
                              (WallState.UNKNOWN, UNKNOWN_BOUNDARY, "unknown")):
        cells = boundary_cells(maze, state)
        if cells:
            count = _count_boundary(maze, state)
            problems.append(Problem(code, f"{plural(count, 'outer wall')} "
                                          f"{'is' if count == 1 else 'are'} "
                                          f"{word}, at {cells_text(cells, limit=4)}", cells))
    if maze.has_unknown_walls():
        h, v = maze.horizontal_array(), maze.vertical_array()
        count = int((h == WallState.UNKNOWN).sum() + (v == WallState.UNKNOWN).sum())
        cells = unknown_wall_cells(maze)
        problems.append(Problem(UNKNOWN_WALLS,
                                f"{plural(count, 'wall')} unknown, around "
                                f"{plural(len(cells), 'cell')} (taken as walls for routes)",
                                cells))
    posts = posts_without_wall(maze) if rules == "classic" else ()
    if posts:
        problems.append(Problem(POST_WITHOUT_WALL,
                                f"{plural(len(posts), 'post')} without a wall, at the south-west "
                                f"corner of {cells_text(posts, limit=4)}", posts))
    open_sides = [d for d in Heading if maze.is_open(maze.start, d)]
    if len(open_sides) > 1:
        problems.append(Problem(START_NOT_ENCLOSED,
                                f"start cell {cell_text(maze.start)} is open on "
                                f"{len(open_sides)} sides ({''.join(d.letter for d in open_sides)})"
                                ", not walled on three", (maze.start,)))
    if not reachable_cells(maze) & maze.goals:
        goals = tuple(sorted(maze.goals))
        problems.append(Problem(NO_ROUTE, f"no route from start {cell_text(maze.start)} to the goal "
                                          f"{cells_text(goals, limit=4)} through known-open walls",
                                (maze.start, *goals)))
    return tuple(problems)


@dataclass(frozen=True)
class CheckReport:
    """The outcome of checking one file: the parsed maze (None when it could not be read),
    its problems, or the one-line error that stopped reading."""

    path: str
    parsed: ParsedMaze | None = None
    problems: tuple[Problem, ...] = ()
    error: str | None = None
    rules: str | None = None
    """The rule set the maze was checked against (:data:`RULES`)."""

    @property
    def ok(self) -> bool:
        return self.error is None and not self.problems

    def to_json(self, allowed: frozenset[str] = frozenset()) -> dict[str, object]:
        """The report in the JSON vocabulary; each problem says whether its code is ``allowed``
        (relaxed by the user, so it does not fail the check)."""
        if self.parsed is None:
            return {"maze": self.path, "ok": False, "error": self.error}
        maze = self.parsed.maze
        return {"maze": self.path, "ok": self.ok, "format": self.parsed.format, "rules": self.rules,
                "size": [maze.width, maze.height], "start": list(maze.start),
                "heading": maze.start_heading.letter,
                "goals": [list(g) for g in sorted(maze.goals)],
                "problems": [{**p.to_json(), "allowed": p.code in allowed} for p in self.problems],
                "notes": list(self.parsed.notes)}


def check_file(path: str | os.PathLike[str], *, rules: str | None = None) -> CheckReport:
    """Read and check one file under ``rules`` (None: by its size); errors from reading
    (PlannerError) propagate."""
    parsed = read_maze_file(path)
    rules = rules or default_rules(parsed.maze)
    return CheckReport(os.fspath(path), parsed, check_maze(parsed, rules=rules), rules=rules)
