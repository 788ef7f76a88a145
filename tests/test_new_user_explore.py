"""`micromouse explore` and `micromouse mms` as a new user meets them (issue 17): every
sensor side named, an interrupted --json run reported, the maze always named, policies
that cannot run refused in one line, reduced sensor sets finishing proven, and the mms
client against a fake that behaves as mms does (distance counted as requested, reset on
ackReset), its crash recovery, merged straights and cell counts."""

from __future__ import annotations

import io
import json
import re
import shutil
from pathlib import Path

import pytest

from fake_mms import FakeMms
from micromouse.cli import build_parser, main
from planner.commands import Command, Op, forward
from planner.explore import ExploreConfig, FloodFill, Sensors, explore
from planner.explore.mms import MmsError, merge_moves, mms_moves
from planner.maze.formats import load_maze, save_maze
from planner.maze.generate import generate
from planner.maze import Heading, Maze, WallState
from planner.timing import load_timing
from requirements import need_module
from test_mms import connect

ROOT = Path(__file__).resolve().parents[1]
CLASSIC = load_timing("classic")


@pytest.fixture
def maze_file(tmp_path: Path) -> Path:
    path = tmp_path / "m8.txt"
    save_maze(generate("partial-braid", 8, 8, seed=11, contest=True), path)
    return path


@pytest.fixture
def big_maze_file(tmp_path: Path) -> Path:
    path = tmp_path / "m32.txt"
    save_maze(generate("braid", 32, 32, seed=1, contest=True), path)
    return path


def one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("micromouse: "), err
    return err[0]


# ----------------------------------------------------------------- explore's options and output

def test_every_unknown_sensor_side_is_named_with_the_valid_ones(maze_file, capsys):
    assert main(["explore", str(maze_file), "--sensors", "up,down"]) == 2
    line = one_error_line(capsys)
    assert "'up'" in line and "'down'" in line
    assert all(side in line for side in ("front", "right", "back", "left"))
    with pytest.raises(ValueError, match="'up', 'down'"):
        Sensors.parse("up,front,down")


def test_explore_json_always_names_the_maze(maze_file, capsys):
    assert main(["explore", str(maze_file), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["maze"] == str(maze_file)


def test_an_interrupted_explore_json_prints_the_run_so_far(maze_file, capsys, monkeypatch):
    calls = {"n": 0}
    decide = FloodFill.decide

    def interrupted_on_the_20th(self, *args):
        calls["n"] += 1
        if calls["n"] == 20:
            raise KeyboardInterrupt
        return decide(self, *args)

    monkeypatch.setattr(FloodFill, "decide", interrupted_on_the_20th)
    assert main(["explore", str(maze_file), "--json"]) == 130
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["interrupted"] is True and result["success"] is False
    assert result["maze"] == str(maze_file) and result["strategy"] == "floodfill"
    assert 1 < result["cells_visited"] <= 20 and result["return_time_s"] is None
    assert "interrupted after 19 steps" in captured.err


def test_an_interrupted_explore_prints_the_run_so_far_in_text_too(maze_file, capsys, monkeypatch):
    def interrupt(self, *args):
        raise KeyboardInterrupt

    monkeypatch.setattr(FloodFill, "decide", interrupt)
    assert main(["explore", str(maze_file)]) == 130
    captured = capsys.readouterr()
    assert "interrupted in the search phase" in captured.out
    assert captured.err.strip().startswith("micromouse: interrupted after 0 steps")


def test_the_interrupted_key_is_documented():
    text = (ROOT / "docs" / "json.md").read_text(encoding="utf-8")
    assert re.search(r"^\| `interrupted` \|", text, flags=re.MULTILINE)


# ----------------------------------------------------------------- search policies

def test_rl_on_a_maze_larger_than_the_policy_is_one_line_before_the_search(big_maze_file, capsys,
                                                                           monkeypatch):
    import planner.explore.explorer as explorer

    def no_search(*args, **kwargs):
        raise AssertionError("the search started")

    monkeypatch.setattr(explorer, "run_steps", no_search)
    assert main(["explore", str(big_maze_file), "--strategy", "rl"]) == 2
    assert "trained on 16x16" in one_error_line(capsys)
    assert main(["explore", str(big_maze_file), "--strategy", "rl", "--json"]) == 2
    assert "32x32" in json.loads(capsys.readouterr().out)["error"]


def test_rl_in_mms_on_a_32x32_maze_is_one_line(capsys, monkeypatch):
    need_module("torch")
    sent: list[str] = []
    monkeypatch.setattr("sys.stdin", io.StringIO("32\n32\n"))
    monkeypatch.setattr("sys.stdout", type("Out", (), {"write": lambda self, s: sent.append(s),
                                                       "flush": lambda self: None})())
    assert main(["mms", "--strategy", "rl"]) == 2
    assert "trained on 16x16" in one_error_line(capsys)
    assert not any(line.startswith(("move", "turn")) for line in "".join(sent).splitlines())


@pytest.mark.parametrize("policy, expected", [
    ("bogus", "no shipped search policy"),
    ("{tmp}/junk.pt", "junk.json beside it"),
    ("{tmp}/notjson.pt", "not a policy description"),
    ("{root}/planner/rl/policies/general.pt", "not a search policy"),
    ("{tmp}/damaged.pt", "not a state dict"),
])
def test_a_search_policy_that_cannot_load_is_one_line(maze_file, tmp_path, capsys, policy, expected):
    (tmp_path / "junk.pt").write_bytes(b"junk")
    (tmp_path / "notjson.pt").write_bytes(b"junk")
    (tmp_path / "notjson.json").write_text("{")
    (tmp_path / "damaged.pt").write_bytes(b"not a torch file")
    shutil.copy(ROOT / "planner" / "explore" / "policies" / "search.json", tmp_path / "damaged.json")
    name = policy.format(tmp=tmp_path, root=ROOT)
    if "damaged" in name:
        need_module("torch")
    assert main(["explore", str(maze_file), "--strategy", "rl", "--policy", name]) == 2
    assert expected in one_error_line(capsys)


# ----------------------------------------------------------------- fewer sensors

REDUCED = [("apec2012.txt", "left,right"), ("apec2012.txt", "front"),
           ("apec2012.txt", "left,right,back"), ("apec2013.txt", "front")]


@pytest.mark.parametrize("name, sensors", REDUCED)
def test_reduced_sensor_sets_finish_with_the_fast_run_proven(corpus, name, sensors):
    """These ended in "no route to the explore targets" after reaching the goal: the mouse
    stood in a target cell beside the proof's wall, which its sensors cannot read from there."""
    truth = load_maze(corpus / "micromouseonline-mazefiles" / "classic" / name)
    result = explore(truth, FloodFill(), ExploreConfig(CLASSIC, sensors=Sensors.parse(sensors)))
    assert result.success, result.state.failure
    assert result.explore_time_s is not None
    assert result.fast_run_time_s == pytest.approx(result.optimal_fast_run_time_s)


def test_reduced_sensors_in_micromouse_explore(corpus, capsys):
    path = corpus / "micromouseonline-mazefiles" / "classic" / "apec2012.txt"
    assert main(["explore", str(path), "--sensors", "left,right", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["success"] is True and result["fast_run_time_s"] == result["optimal_fast_run_time_s"]


def test_reduced_sensors_in_mms_reach_the_fast_run(corpus):
    truth = load_maze(corpus / "micromouseonline-mazefiles" / "classic" / "apec2012.txt")
    fake = FakeMms(truth)
    logs: list[str] = []
    client = connect(fake, config=ExploreConfig(CLASSIC, sensors=Sensors.parse("left,right")))
    client.log = logs.append
    assert client.run() == 0
    assert fake.cell in truth.goals and fake.unanswered == []
    assert any(line.startswith("mms: fast run") for line in logs)


# ----------------------------------------------------------------- the fake, as mms behaves

def test_the_fake_counts_the_requested_distance_of_a_crashed_move():
    """mms adds a move's whole distance before it moves: a moveForward 6 that crashes after
    3 cells still adds 12 half steps."""
    maze = Maze.empty(1, 8).with_walls([((0, 3), Heading.NORTH, WallState.WALL)])
    fake = FakeMms(maze)
    assert fake.handle("moveForward 6") == "crash"
    assert fake.cell == (0, 3) and fake.handle("getStat total-distance") == "12"
    assert fake.cells_entered == [(0, 1), (0, 2), (0, 3)]


def test_the_fake_moves_the_mouse_back_only_when_the_reset_is_acknowledged():
    fake = FakeMms(Maze.empty(4, 4), reset_after_moves=1)
    assert fake.handle("moveForward 2") == "ack" and fake.cell == (0, 2)
    assert fake.handle("wasReset") == "true" and fake.cell == (0, 2)
    assert fake.handle("ackReset") == "ack" and fake.cell == (0, 0) and fake.d == 0
    assert fake.handle("wasReset") == "false"


# ----------------------------------------------------------------- the mms client

def test_a_crash_mid_move_in_the_fast_run_is_placed_where_the_mouse_stopped():
    """The fast run's first move is moveForward 6 (F5 then the F90R's first cell, merged);
    a wall the sensors missed north of (0, 3) stops it after 3 cells. The distance statistic
    would say 6 cells: the client finds (0, 3) from the move and wallBack readings."""
    believed = generate("braid", 8, 8, seed=2, contest=True)
    truth = believed.with_walls([((0, 3), Heading.NORTH, WallState.WALL)])
    fake = FakeMms(truth, blind={(1, 8)})
    crashes: list[tuple[str, tuple[int, int] | None]] = []
    handle = fake.handle

    def watched(line: str) -> str | None:
        reply = handle(line)
        if reply == "crash":
            crashes.append((line, fake.cell))
        return reply

    fake.handle = watched  # type: ignore[method-assign]
    logs: list[str] = []
    client = connect(fake)
    client.log = logs.append
    assert client.run() == 0
    assert crashes == [("moveForward 6", (0, 3))]
    assert any(line.startswith("wallBack ") for line in fake.history)
    assert "mms: crash in the fast run, at (0, 3); searching again" in logs
    assert fake.cell in truth.goals and fake.unanswered == []


def test_a_crash_the_known_map_cannot_explain_is_an_error_not_a_guess():
    """A 1x8 corridor with a wall north of (0, 5): a moveForward 5 from (0, 2) stops there,
    3 cells on. With the map right the client finds that; with a map that says a wall
    south of (0, 1) that is not there, no place fits what it senses behind it, and the
    client says it is lost rather than guess."""
    from planner.explore.mms import LatticePose
    from planner.explore.strategies import Pose

    corridor = Maze.empty(1, 8).with_walls([((0, 5), Heading.NORTH, WallState.WALL)])
    fake = FakeMms(corridor)
    client = connect(fake)
    start = LatticePose.at(Pose((0, 2), Heading.NORTH))
    assert fake.handle("moveForward 2") == "ack"
    assert not client._move("moveForward 5")
    assert client._crash_point(Maze.empty(1, 8), start, 10).pose() == Pose((0, 5), Heading.NORTH)
    wrong = Maze.empty(1, 8).with_walls([((0, 1), Heading.SOUTH, WallState.WALL)])
    with pytest.raises(MmsError, match="lost the mouse after a crash"):
        client._crash_point(wrong, start, 10)


def test_consecutive_straights_go_to_mms_as_one_move():
    program = (forward(14), Command(Op.TURN90_RIGHT), forward(2), Command(Op.STOP))
    assert mms_moves(program) == ["moveForward 15", "turnRight", "moveForward 3"]
    assert merge_moves(["moveForwardHalf 1", "moveForwardHalf 2", "turnLeft45", "moveForwardHalf"]) == \
        ["moveForwardHalf 3", "turnLeft45", "moveForwardHalf"]
    for seed in range(4):
        maze = generate("braid", 8, 8, seed=seed, contest=True)
        from planner.route.fastest import plan_fastest

        moves = mms_moves(plan_fastest(maze, CLASSIC, "diagonal").program)
        names = [move.partition(" ")[0] for move in moves]
        assert all(a != b or not a.startswith("move") for a, b in zip(names, names[1:])), moves


def test_cells_visited_counts_the_cells_before_a_reset_too():
    truth = generate("partial-braid", 8, 8, seed=7, contest=True)
    fake = FakeMms(truth, reset_after_moves=12)
    logs: list[str] = []
    client = connect(fake)
    client.log = logs.append
    colors: list[int] = []
    handle = fake.handle

    def watched(line: str) -> str | None:
        if line.startswith("setColor") and not colors:
            colors.append(len(fake.cells_entered))   # the fast run begins: the search is over
        return handle(line)

    fake.handle = watched  # type: ignore[method-assign]
    assert client.run() == 0 and client.resets == 1
    searched = set(fake.cells_entered[:colors[0]]) | {truth.start}
    assert client.cells_visited == len(searched)
    assert any(line.startswith(f"mms: {len(searched)} cells visited") for line in logs)


def test_mms_help_says_whose_goal_it_heads_for():
    parser = build_parser()
    sub = next(action for action in parser._actions if hasattr(action, "choices") and action.choices
               and "mms" in action.choices)
    text = sub.choices["mms"].format_help()
    assert "centre" in text and "G cells" in text and "first" in text
    docs = (ROOT / "docs" / "explore.md").read_text(encoding="utf-8")
    assert "first arrival at the centre" in docs and "`G` cells" in docs
