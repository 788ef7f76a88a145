"""Searching over the link (issue 14 item 4): the host re-plans from the walls the emulator's
telemetry reports and streams the next commands, in virtual time on emu://."""

from __future__ import annotations

import json

import pytest

from firmware_bridge.explore import plan_batch, search_over_link, walls_from_telemetry
from firmware_bridge.links import open_link
from firmware_bridge.session import Session
from micromouse.cli import main
from planner.explore import ExploreConfig, FloodFill, Sensors, begin, explore, initial_knowledge
from planner.maze.formats import save_maze
from planner.maze.generate import generate
from planner.maze import Heading, WallState
from planner.timing import load_timing

MODEL = load_timing("classic")


@pytest.fixture
def maze_file(tmp_path):
    path = tmp_path / "m8.txt"
    save_maze(generate("partial-braid", 8, 8, seed=11, contest=True), path)
    return path


def test_the_search_over_the_link_takes_the_in_process_explorers_decisions(maze_file):
    maze = generate("partial-braid", 8, 8, seed=11, contest=True)
    config = ExploreConfig(MODEL)
    here = explore(maze, FloodFill(), config)
    rows = []
    session = Session(open_link(f"emu://?maze={maze_file}&speed=0"), on_telemetry=rows.append)
    try:
        outcome = search_over_link(session, maze, FloodFill(), config, truth=maze)
    finally:
        session.close()
    assert outcome.result.success and not outcome.crashed
    assert outcome.result.state.path == here.state.path
    assert outcome.result.as_json() == here.as_json()
    # every command's telemetry came back, one cell per straight, each with the walls sensed
    assert len(rows) == outcome.commands == outcome.stats["commands_executed"]
    assert sum(1 for r in rows if walls_from_telemetry(r)) >= len(set(here.state.path)) - 1
    assert 1 < outcome.batches < outcome.commands


def test_a_batch_ends_in_the_first_cell_with_walls_to_sense():
    maze = generate("braid", 8, 8, seed=2, contest=True)
    config = ExploreConfig(MODEL)
    state = begin(initial_knowledge(maze), config)
    batch = plan_batch(state, FloodFill(), config)
    assert len(batch) == 1          # nothing beyond the start cell is known yet
    known = maze.known()            # everything known: a batch runs until the phase's end
    state = begin(known, config)
    batch = plan_batch(state, FloodFill(), config)
    assert len(batch) > 5


def test_walls_from_telemetry_reads_the_absolute_bits():
    class Row:
        x, y, heading, walls = 3, 5, 0, 0b1011_0001   # cell (1, 2): N wall, E open, W open sensed
    assert set(walls_from_telemetry(Row())) == {((1, 2), Heading.NORTH, WallState.WALL),
                                                ((1, 2), Heading.EAST, WallState.OPEN),
                                                ((1, 2), Heading.WEST, WallState.OPEN)}


def test_explore_port_json_and_telemetry_log(maze_file, tmp_path, capsys):
    code = main(["explore", "--port", f"emu://?maze={maze_file}&speed=0", "--strategy", "fastest",
                 "--telemetry-dir", str(tmp_path / "t"), "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["success"] is True and result["crashed"] is False
    assert result["maze"] == str(maze_file) and result["port"].startswith("emu://")
    assert result["telemetry"] and (tmp_path / "t").exists()
    lines = open(result["telemetry"], encoding="utf-8").read().splitlines()
    assert len(lines) == 2 + result["commands"]   # the units comment, the header, a row each


def test_a_wall_the_sensors_cannot_see_ends_the_search_in_a_crash(maze_file, capsys):
    code = main(["explore", "--port", f"emu://?maze={maze_file}&speed=0&sensors=left,right",
                 "--sensors", "left,right", "--no-log", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 1 and result["crashed"] is True and result["success"] is False


def test_explore_port_needs_a_maze_for_a_board(capsys):
    assert main(["explore", "--port", "socket://127.0.0.1:9", "--json"]) == 2
    assert "name the maze" in json.loads(capsys.readouterr().out)["error"]
