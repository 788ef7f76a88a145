"""export.program: Commands <-> opcodes by mnemonic, merging, bytes both ways, program files."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from export.errors import MazeMismatchError, ProgramEncodingError, ProgramFileError, ProgramFileMissing
from export.program import (MAX_RUN, Program, ProgramFile, command_to_motion, compile_program,
                            dumps_program_file, load_program_file, loads_program_file, maze_digest,
                            motion_to_command, save_program_file)
from planner.commands import Command, Op, parse_program
from planner.maze import Heading, Maze, WallState
from protocol.opcodes import FIXED, RUNS, Motion


def test_every_planner_op_has_the_opcode_of_its_mnemonic():
    for op in Op:
        command = Command(op, 3) if op.is_straight else Command(op)
        motion = command_to_motion(command)
        assert motion.mnemonic == op.value
        assert op.value in RUNS or op.value in FIXED
        assert motion_to_command(motion) == command


def test_straights_merge_within_the_opcode_limit_and_split_beyond():
    program = compile_program(parse_program("F200 F100 R F3 F4 D2 D2 F1@0.5 F1@0.5 F1"))
    assert program.text == f"F{MAX_RUN} F45 R F7 D4 F2@0.5 F1"
    assert compile_program(parse_program("F255 F255 F255")).text == "F255 F255 F255"
    assert compile_program(parse_program("F10 F10"), max_run=12).text == "F12 F8"


def test_bytes_come_back_as_the_same_program_and_size_counts_extended_forms():
    program = compile_program(parse_program("F7 R F200 STOP F3@0.25 D63 FV90L D64 F45R"))
    data = program.to_bytes()
    assert Program.from_bytes(data) == program
    assert program.size == len(data) == 1 + 1 + 4 + 1 + 4 + 1 + 4 + 1 + 1


def test_speeds_are_rounded_to_whole_mm_per_s_when_compiled():
    program = compile_program([Command(Op.FORWARD, 2, 0.2321394986431661)])
    assert program.commands[0].speed == 0.232
    with pytest.raises(ProgramEncodingError):
        Program((Command(Op.FORWARD, 2, 0.2321394986431661),))


def test_the_profile_is_enforced():
    with pytest.raises(ProgramEncodingError, match="not in profile 'pivot'"):
        compile_program(parse_program("F2 F90R"), profile="pivot")


def test_motions_without_a_planner_command_are_refused():
    with pytest.raises(ProgramEncodingError, match="BEGIN"):
        motion_to_command(Motion("BEGIN"))
    with pytest.raises(ProgramEncodingError):
        Program.from_bytes(b"\xff")


commands = st.one_of(
    st.builds(lambda n, s: Command(Op.FORWARD, n, s), st.integers(1, 255), st.sampled_from([None, 0.25, 1.5])),
    st.builds(lambda n: Command(Op.DIAGONAL, n), st.integers(1, 255)),
    st.sampled_from([Command(op) for op in Op if not op.is_straight]))


@settings(max_examples=60, deadline=None)
@given(st.lists(commands, max_size=40))
def test_compile_then_bytes_round_trip(items):
    program = compile_program(items)
    assert Program.from_bytes(program.to_bytes()) == program
    assert sum(c.count for c in program.commands if c.op.is_straight) == sum(
        c.count for c in items if c.op.is_straight)


@pytest.fixture
def maze():
    return Maze.empty(4, 4, goals=[(3, 3)])


def sample_file(maze):
    return ProgramFile(compile_program(parse_program("F3 R F3")), "mazes/four.txt", maze_digest(maze),
                       "bfs", "stuart", "pivot", 12.25)


def test_program_file_round_trip(tmp_path, maze):
    file = sample_file(maze)
    path = tmp_path / "run.prog"
    save_program_file(path, file)
    loaded = load_program_file(path)
    assert loaded.program == file.program
    assert (loaded.maze, loaded.maze_digest, loaded.timing, loaded.profile, loaded.predicted_s) == (
        file.maze, file.maze_digest, "stuart", "pivot", 12.25)
    assert loaded.header() == file.header()


@pytest.mark.parametrize("change, line, column, reason", [
    (lambda t: t.replace("F3 R F3", "F3 R F4"), 13, 1, "corrupt program"),
    (lambda t: t.replace("F3 R F3", "F3 R X3"), 13, 6, "unknown command"),
    (lambda t: t.replace("format = 1", "format = 2"), 12, 1, "format 2"),
    (lambda t: t.replace('timing = "stuart"', "timing = stuart"), 6, 10, "double-quoted"),
    (lambda t: t.replace('profile = "pivot"', 'profle = "pivot"'), 7, 1, "unknown header key"),
    (lambda t: t.replace("# micromouse program", "# something else"), 1, 1, "not a program file"),
    (lambda t: t.replace("---\n", ""), 12, 1, "expected 'key = value' or '---'"),
    (lambda t: t.replace("---\nF3 R F3\n", ""), 11, 1, "no '---'"),
])
def test_a_bad_program_file_names_file_line_and_column(maze, change, line, column, reason):
    text = change(dumps_program_file(sample_file(maze)))
    with pytest.raises(ProgramFileError, match=reason) as caught:
        loads_program_file(text, path="run.prog")
    assert (caught.value.path, caught.value.line, caught.value.column) == ("run.prog", line, column)
    assert str(caught.value).startswith(f"run.prog:{line}:{column}: ")


def test_missing_and_binary_program_files(tmp_path):
    with pytest.raises(ProgramFileMissing, match="nope.prog"):
        load_program_file(tmp_path / "nope.prog")
    path = tmp_path / "bin.prog"
    path.write_bytes(b"# micromouse program\n\xff\xfe")
    with pytest.raises(ProgramFileError, match=":2:1: not UTF-8"):
        load_program_file(path)


def test_a_program_for_another_maze_is_refused(maze):
    file = sample_file(maze)
    file.check_maze(maze)
    other = maze.with_walls([((0, 0), Heading.NORTH, WallState.WALL)])
    assert maze_digest(other) != maze_digest(maze)
    with pytest.raises(MazeMismatchError, match="made for maze mazes/four.txt"):
        file.check_maze(other, "other.txt")


def test_maze_digest_ignores_the_file_but_not_the_goals(maze):
    assert maze_digest(maze) == maze_digest(Maze.empty(4, 4, goals=[(3, 3)]))
    assert maze_digest(maze) != maze_digest(Maze.empty(4, 4, goals=[(2, 3)]))
