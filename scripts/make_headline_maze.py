"""Build ``mazes/headline.txt``: the seed robot's headline case as a bundled maze.

Under the ``stuart`` timing the shortest route (BFS) is a 13-move staircase with 11 quarter
turns (30.264 s) and the fastest route a 21-move detour with 3 turns (21.788 s): the
seed's two physical runs, a time ratio of 0.72.

The maze is made, not searched: two corridors from the start cell (0, 0) to the goal cell
(6, 7), the staircase N N E N E N E N E N E N E and the detour N9 E8 S2 W2, which share their
first two cells; every other cell hangs off them in dead-end trees (grown at random from a
fixed seed, each new cell joined to exactly one cell already in), so these two stay the
only routes. The script checks the figures before it writes the file.

    .venv/bin/python scripts/make_headline_maze.py [--out mazes/headline.txt] [--seed 7]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.route.fastest import plan_fastest
from planner.timing.program import time_program
from planner.maze.formats import save_maze  # noqa: E402
from planner.maze import Heading, Maze, WallState  # noqa: E402
from planner.route.search import bfs  # noqa: E402
from planner.timing import load_timing  # noqa: E402

SIZE = 10
START = (0, 0)
GOAL = (6, 7)
STAIRCASE = "NNENENENENENE"
DETOUR = "N" * 9 + "E" * 8 + "S" * 2 + "W" * 2


def _cells(moves: str) -> list[tuple[int, int]]:
    cells = [START]
    for letter in moves:
        heading = Heading.from_letter(letter)
        x, y = cells[-1]
        cells.append((x + heading.dx, y + heading.dy))
    return cells


def build(seed: int) -> Maze:
    """The headline maze, its dead-end trees grown from ``seed``."""
    h = np.full((SIZE + 1, SIZE), WallState.WALL, np.uint8)
    v = np.full((SIZE, SIZE + 1), WallState.WALL, np.uint8)

    def open_between(a: tuple[int, int], b: tuple[int, int]) -> None:
        if a[0] == b[0]:
            h[max(a[1], b[1]), a[0]] = WallState.OPEN
        else:
            v[a[1], max(a[0], b[0])] = WallState.OPEN

    inside: set[tuple[int, int]] = set()
    for path in (_cells(STAIRCASE), _cells(DETOUR)):
        assert path[-1] == GOAL
        for a, b in zip(path, path[1:]):
            open_between(a, b)
        inside.update(path)
    rng = np.random.default_rng(seed)
    # dead-end trees: join each outside cell to exactly one inside neighbour, never to the
    # start or the goal, so no new route between them appears
    while len(inside) < SIZE * SIZE:
        frontier = []
        for x in range(SIZE):
            for y in range(SIZE):
                if (x, y) in inside:
                    continue
                for d in Heading:
                    n = (x + d.dx, y + d.dy)
                    if n in inside and n not in (START, GOAL):
                        frontier.append(((x, y), n))
        cell, anchor = frontier[rng.integers(len(frontier))]
        open_between(cell, anchor)
        inside.add(cell)
    return Maze.from_arrays(h, v, start=START, goals=[GOAL])


def figures(maze: Maze) -> dict[str, float]:
    model = load_timing("stuart")
    route = bfs(maze)
    shortest = time_program(route.pivot_program(), model).time_s
    fastest = plan_fastest(maze, model, "pivot")
    return {"bfs_moves": route.moves, "bfs_turns": route.turns, "bfs_time_s": shortest,
            "fastest_moves": fastest.route.moves, "fastest_turns": fastest.route.turns,
            "fastest_time_s": fastest.time_s, "ratio": fastest.time_s / shortest}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="mazes/headline.txt")
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    maze = build(args.seed)
    f = figures(maze)
    assert (f["bfs_moves"], f["bfs_turns"]) == (13, 11), f
    assert (f["fastest_moves"], f["fastest_turns"]) == (21, 3), f
    assert abs(f["bfs_time_s"] - 30.264) < 1e-6 and abs(f["fastest_time_s"] - 21.788) < 1e-6, f
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    save_maze(maze, args.out, "text")
    print(f"{args.out}: BFS {f['bfs_moves']} moves {f['bfs_turns']} turns {f['bfs_time_s']:.3f} s; "
          f"fastest {f['fastest_moves']} moves {f['fastest_turns']} turns {f['fastest_time_s']:.3f} s; "
          f"ratio {f['ratio']:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
