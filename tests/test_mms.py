"""`micromouse mms` against a fake mms simulator (tests/fake_mms.py, written from the
protocol facts of issue 14): in process through the client's send/receive, and once as a
real subprocess over pipes."""

from __future__ import annotations

import subprocess
import sys
import threading
from collections import deque
from pathlib import Path

import pytest

from fake_mms import FakeMms
from planner.explore import ExploreConfig, FastestSearch, FloodFill
from planner.explore.mms import MmsClient, mms_moves
from planner.route.fastest import plan_fastest
from planner.maze.lattice import trace
from planner.maze.generate import generate
from planner.maze import Heading, Maze, WallState
from planner.timing import load_timing
from requirements import need_module

ROOT = Path(__file__).resolve().parents[1]
CLASSIC = load_timing("classic")


class Hang(AssertionError):
    """The client waits for a reply the simulator will never send."""


def connect(fake: FakeMms, strategy=None, config=None) -> MmsClient:
    replies: deque[str] = deque()

    def send(line: str) -> None:
        assert "\n" not in line
        reply = fake.handle(line)
        if reply is not None:
            replies.append(reply)

    def receive() -> str:
        if not replies:
            raise Hang(f"waiting for a reply after {fake.history[-1]!r}")
        return replies.popleft() + "\n"

    return MmsClient(send, receive, strategy or FloodFill(), config or ExploreConfig(CLASSIC))


def maze8(seed: int = 5) -> Maze:
    return generate("partial-braid", 8, 8, seed=seed, contest=True)


# ----------------------------------------------------------------- the fake itself

def test_fake_answers_only_what_the_protocol_answers():
    fake = FakeMms(maze8())
    assert fake.handle("mazeWidth") == "8" and fake.handle("mazeHeight") == "8"
    assert fake.handle("wallBack") == "true"          # the south boundary behind the start
    assert fake.handle("setWall 0 0 s") is None and (0, 0, "s") in fake.walls_drawn
    assert fake.handle("setText 1 1 12") is None and fake.texts[(1, 1)] == "12"
    for bad in ("turnAround", "moveForward x", "setWall 0 0 q", "wallFront 1 2", "mazeWidth 3"):
        assert fake.handle(bad) is None
    assert len(fake.unanswered) == 5
    assert fake.handle("moveForward 0") == "crash"
    assert fake.handle("getStat nonsense") == "-1"


def test_fake_moves_what_it_can_before_a_crash():
    maze = Maze.empty(1, 4).with_walls([((0, 2), Heading.NORTH, WallState.WALL)])
    fake = FakeMms(maze)
    assert fake.handle("moveForward 5") == "crash"
    # it stops before the wall, but mms counts the 10 half steps asked for
    assert (fake.x, fake.y) == (1, 5) and fake.handle("getStat total-distance") == "10"
    assert fake.handle("wallFront") == "true" and fake.handle("wallFront 3") == "true"


def test_diagonal_fast_runs_translate_to_mms_moves_that_end_where_the_planner_ends():
    for seed in range(4):
        maze = generate("braid", 8, 8, seed=seed, contest=True)
        plan = plan_fastest(maze, CLASSIC, "diagonal")
        _, end = trace(plan.program, maze)
        fake = FakeMms(maze)
        for command in mms_moves(plan.program):
            assert fake.handle(command) == "ack", command
        assert (fake.x, fake.y, fake.d) == end
        assert fake.cell in maze.goals
    assert any("45" in c for s in range(4)
               for c in mms_moves(plan_fastest(generate("braid", 8, 8, seed=s, contest=True),
                                               CLASSIC, "diagonal").program))


# ----------------------------------------------------------------- the client

@pytest.mark.parametrize("strategy", ["floodfill", "fastest", "rl"])
def test_client_searches_proves_returns_and_makes_the_fast_run(strategy):
    truth = maze8()
    fake = FakeMms(truth)
    if strategy == "rl":
        need_module("torch")
        from planner.explore.learned import LearnedSearch

        chosen = LearnedSearch.load("search")
    else:
        chosen = FloodFill() if strategy == "floodfill" else FastestSearch(CLASSIC, "smooth")
    client = connect(fake, chosen)
    assert client.run() == 0
    assert fake.cell in truth.goals                     # the fast run ended in the goal
    assert fake.unanswered == [] and fake.crashes == 0
    # every wall drawn is a real wall, and the walls of the fast run's cells are all drawn
    for x, y, d in fake.walls_drawn:
        assert truth.wall((x, y), Heading.from_letter(d)) == WallState.WALL
    assert fake.texts  # distances were drawn
    moves_after_return = fake.history[max(i for i, c in enumerate(fake.history) if c.startswith("setColor")):]
    assert any(c.startswith("move") for c in moves_after_return)


def test_client_handles_a_crash_into_a_wall_its_sensors_missed():
    # The flood goes north, then east into the centre, through a wall the sensors miss
    # (lattice point (2, 3): east of cell (0, 1)).
    truth = Maze.empty(4, 4).with_walls([((0, 1), Heading.EAST, WallState.WALL)])
    fake = FakeMms(truth, blind={(2, 3)})
    client = connect(fake)
    assert client.run() == 0
    assert fake.crashes >= 1 and client.crashes == fake.crashes
    assert fake.cell in truth.goals and fake.unanswered == []
    assert (0, 1, "e") in fake.walls_drawn  # the crash put the wall on the map


def test_client_starts_again_after_a_reset_keeping_its_map():
    truth = maze8(7)
    fake = FakeMms(truth, reset_after_moves=12)
    client = connect(fake)
    assert client.run() == 0
    assert client.resets == 1 and not fake.reset_pending
    assert fake.cell in truth.goals


def test_client_exits_1_when_there_is_no_route():
    # mms's goal is the centre 2x2: wall it in.
    ring = [((1, y), Heading.WEST) for y in (1, 2)] + [((2, y), Heading.EAST) for y in (1, 2)]
    ring += [((x, 1), Heading.SOUTH) for x in (1, 2)] + [((x, 2), Heading.NORTH) for x in (1, 2)]
    truth = Maze.empty(4, 4).with_walls((cell, side, WallState.WALL) for cell, side in ring)
    fake = FakeMms(truth)
    assert connect(fake).run() == 1
    assert fake.unanswered == []


def test_micromouse_mms_over_real_pipes():
    """The real command as mms runs it: a process whose stdout is the command line and whose
    stdin the replies."""
    truth = maze8(3)
    fake = FakeMms(truth)
    process = subprocess.Popen([sys.executable, "-m", "micromouse", "mms", "--strategy", "fastest"],
                               cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, bufsize=1)
    watchdog = threading.Timer(60, process.kill)
    watchdog.start()
    stderr: list[str] = []
    reader = threading.Thread(target=lambda: stderr.extend(process.stderr))
    reader.start()
    try:
        for line in process.stdout:
            reply = fake.handle(line.rstrip("\n"))
            if reply is not None:
                process.stdin.write(reply + "\n")
                process.stdin.flush()
        status = process.wait()
    finally:
        watchdog.cancel()
        reader.join()
    assert status == 0, "".join(stderr)
    assert fake.cell in truth.goals and fake.unanswered == []
    assert any("fast run" in line for line in stderr)


def test_a_crash_in_the_fast_run_is_mapped_and_the_run_made_again():
    """A wall on the fast run that the sensors missed while searching (north of cell (0, 3),
    half-cell point (1, 8)): the fast run crashes part-way, the client finds where it stopped
    from its moves and wallBack readings (not the distance statistic, which counts the whole
    requested move), maps the wall, searches again and gets there."""
    believed = generate("braid", 8, 8, seed=2, contest=True)
    truth = believed.with_walls([((0, 3), Heading.NORTH, WallState.WALL)])
    fake = FakeMms(truth, blind={(1, 8)})
    logs: list[str] = []
    client = connect(fake)
    client.log = logs.append
    assert client.run() == 0
    assert any("crash in the fast run" in line for line in logs)
    assert fake.crashes == 1 and not any(c.startswith("getStat") for c in fake.history)
    assert {(0, 3, "n"), (0, 4, "s")} & fake.walls_drawn  # either side names the wall
    assert fake.cell in truth.goals and fake.unanswered == []
