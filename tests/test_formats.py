"""Maze readers and writers: round trips, sniffing, the corpus quirks, and every kind of bad
input giving one clear located error."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import InvalidMazeError, MazeFileError, MazeFormatError, PlannerError
from planner.maze.formats import (MAX_FILE_BYTES, MazeWriteError, ParsedMaze, dump_maze, load_maze,
                             parse_maze, read_maze_file, save_maze, sniff_format)
from planner.maze import Heading, Maze, WallState, classic_goals
from planner.maze.problems import WALL_DISAGREEMENT
from strategies import mazes

SMALL = """\
o---o---o---o
|       |   |
o   o---o   o
| S |     G |
o---o---o---o
"""


def walls_only(maze: Maze) -> Maze:
    """The maze as a format without start or goals stores it."""
    return Maze.from_arrays(maze.horizontal_array(), maze.vertical_array())


@st.composite
def seeded_mazes(draw: st.DrawFn, sizes: tuple[int, ...]) -> Maze:
    """Big square mazes (16x16, 32x32) with random walls from a drawn seed: fast to draw."""
    n = draw(st.sampled_from(sizes))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    h = rng.integers(0, 2, (n + 1, n), dtype=np.uint8)
    v = rng.integers(0, 2, (n, n + 1), dtype=np.uint8)
    h[0], h[n], v[:, 0], v[:, n] = 1, 1, 1, 1
    return Maze.from_arrays(h, v)


# ------------------------------------------------------------------ round trips

@settings(max_examples=150, deadline=None)
@given(mazes(min_size=1, max_size=12, unknown=True))
def test_text_round_trip_keeps_everything(maze: Maze) -> None:
    parsed = parse_maze(dump_maze(maze, "text"))
    assert parsed.format == "text"
    assert parsed.maze == maze
    assert parsed.problems == ()


@settings(max_examples=30, deadline=None)
@given(seeded_mazes((16, 32)))
def test_maz_round_trip_keeps_walls(maze: Maze) -> None:
    data = dump_maze(maze, "maz")
    assert len(data) == maze.width * maze.height
    parsed = parse_maze(data)
    assert parsed.format == "maz"
    assert parsed.maze == walls_only(maze)
    assert parsed.problems == ()


@settings(max_examples=100, deadline=None)
@given(mazes(min_size=1, max_size=12))
def test_num_round_trip_keeps_walls(maze: Maze) -> None:
    parsed = parse_maze(dump_maze(maze, "num"))
    assert parsed.format == "num"
    assert parsed.maze == walls_only(maze)
    assert parsed.problems == ()


@settings(max_examples=40, deadline=None)
@given(st.binary(min_size=256, max_size=256).map(lambda b: bytes(x & 0x0F for x in b)))
def test_any_maz_bytes_parse_and_disagreements_are_counted(data: bytes) -> None:
    parsed = parse_maze(data)
    cells = np.frombuffer(data, np.uint8).reshape(16, 16)  # [x, y]
    north, south = (cells & 1) != 0, (cells & 4) != 0
    east, west = (cells & 2) != 0, (cells & 8) != 0
    expected = int((north[:, :-1] != south[:, 1:]).sum() + (east[:-1, :] != west[1:, :]).sum())
    assert len(parsed.problems) == expected
    assert all(p.code == WALL_DISAGREEMENT for p in parsed.problems)
    again = parse_maze(dump_maze(parsed.maze, "maz"))  # consistent once written
    assert again.maze == parsed.maze and again.problems == ()


def test_save_and_load_pick_the_format_from_the_suffix_only_on_writing(tmp_path) -> None:
    maze = parse_maze(SMALL.encode()).maze
    big = walls_only(Maze.empty(16, 16))
    for name, fmt, source in (("a.txt", "text", maze), ("a.maze", "text", maze),
                              ("a.map", "text", maze), ("a.maz", "maz", big),
                              ("a.num", "num", maze)):
        save_maze(source, tmp_path / name)
        assert read_maze_file(tmp_path / name).format == fmt
        assert load_maze(tmp_path / name) == (source if fmt == "text" else walls_only(source))
    save_maze(maze, tmp_path / "x.bin", "num")
    assert read_maze_file(tmp_path / "x.bin").format == "num"
    with pytest.raises(MazeWriteError, match="suffix"):
        save_maze(maze, tmp_path / "x.bin")


# ------------------------------------------------------------------ sniffing

def test_content_not_name_decides_the_format(tmp_path) -> None:
    num = dump_maze(Maze.empty(3, 2), "num")
    (tmp_path / "mms.maz").write_bytes(num)             # mms's text .maz is the num format
    (tmp_path / "grid.num").write_bytes(SMALL.encode())
    (tmp_path / "binary.txt").write_bytes(dump_maze(Maze.empty(16, 16), "maz"))
    assert read_maze_file(tmp_path / "mms.maz").format == "num"
    assert read_maze_file(tmp_path / "grid.num").format == "text"
    assert read_maze_file(tmp_path / "binary.txt").format == "maz"
    assert sniff_format(b"  \n+---+\n|   |\n+---+\n") == "text"
    assert sniff_format(b"\n0 0 1 1 1 1\n") == "num"


def test_small_grid_reads_marks_walls_and_heading() -> None:
    parsed = parse_maze(SMALL.encode())
    maze = parsed.maze
    assert isinstance(parsed, ParsedMaze)
    assert (maze.width, maze.height) == (3, 2)
    assert maze.start == (0, 0) and maze.goals == frozenset({(2, 0)})
    assert maze.start_heading == Heading.NORTH
    assert maze.wall((0, 0), Heading.EAST) == WallState.WALL
    assert maze.wall((0, 1), Heading.EAST) == WallState.OPEN
    assert maze.wall((1, 1), Heading.SOUTH) == WallState.WALL
    assert maze.wall((1, 0), Heading.EAST) == WallState.OPEN


def test_kerikun_plus_posts_and_unknown_walls() -> None:
    text = "+---+---+\n| S . G |\n+ . +---+\n|   .   |\n+---+---+\n"
    maze = parse_maze(text.encode()).maze
    assert maze.start == (0, 1) and maze.goals == frozenset({(1, 1)})
    assert maze.wall((0, 1), Heading.EAST) == WallState.UNKNOWN
    assert maze.wall((0, 1), Heading.SOUTH) == WallState.UNKNOWN
    assert maze.wall((0, 0), Heading.EAST) == WallState.UNKNOWN
    assert maze.wall((1, 1), Heading.SOUTH) == WallState.WALL


# ------------------------------------------------------------------ quirks

def test_crlf_trailing_blank_lines_bom_and_trailing_spaces_are_accepted() -> None:
    plain = parse_maze(SMALL.encode()).maze
    variants = [SMALL.replace("\n", "\r\n"), SMALL + "\n", SMALL + "\r\n  \n\n",
                "\ufeff" + SMALL, SMALL.rstrip("\n"),
                "\n".join(line + "   " for line in SMALL.splitlines())]
    for text in variants:
        assert parse_maze(text.encode("utf-8")).maze == plain, repr(text)


def test_missing_marks_mean_start_00_and_classic_goals() -> None:
    maze = parse_maze(SMALL.replace("S", " ").replace("G", " ").encode()).maze
    assert maze.start == (0, 0) and maze.goals == classic_goals(3, 2)
    grid = dump_maze(Maze.empty(4, 4), "text").decode().replace("G", " ").replace("S", " ")
    maze = parse_maze(grid.encode()).maze
    assert maze.start == (0, 0)
    assert maze.goals == frozenset({(1, 1), (1, 2), (2, 1), (2, 2)})


def test_start_only_or_goals_only() -> None:
    only_goal = parse_maze(SMALL.replace("S", " ").encode()).maze
    assert only_goal.start == (0, 0) and only_goal.goals == frozenset({(2, 0)})
    only_start = parse_maze(SMALL.replace("G", " ").encode()).maze
    assert only_start.start == (0, 0) and only_start.goals == classic_goals(3, 2)


def test_sizes_1x1_to_64x64() -> None:
    for w, h in ((1, 1), (2, 3), (64, 64), (64, 1)):
        maze = Maze.empty(w, h)
        assert parse_maze(dump_maze(maze, "text")).maze == maze
        assert parse_maze(dump_maze(maze, "num")).maze == walls_only(maze)


# ------------------------------------------------------------------ disagreements

def test_maz_disagreement_is_kept_as_wall_and_named() -> None:
    cells = bytearray(dump_maze(Maze.empty(16, 16), "maz"))
    cells[0 * 16 + 3] |= 0x02          # cell (0, 3) claims a wall to its east; (1, 3) does not
    parsed = parse_maze(bytes(cells))
    assert parsed.maze.wall((0, 3), Heading.EAST) == WallState.WALL
    assert [(p.code, p.cells) for p in parsed.problems] == [(WALL_DISAGREEMENT, ((0, 3), (1, 3)))]
    assert "(0,3)" in parsed.problems[0].message and "(1,3)" in parsed.problems[0].message


def test_num_disagreement_is_kept_as_wall_and_named() -> None:
    lines = dump_maze(Maze.empty(2, 2), "num").decode().splitlines()
    lines[0] = "0 0 1 0 1 1"                 # (0, 0) has a north wall; (0, 1) has no south one
    parsed = parse_maze("\n".join(lines).encode())
    assert parsed.maze.wall((0, 1), Heading.SOUTH) == WallState.WALL
    assert [p.cells for p in parsed.problems] == [((0, 0), (0, 1))]


# ------------------------------------------------------------------ writers refuse

def test_writers_refuse_what_the_format_cannot_hold() -> None:
    with pytest.raises(MazeWriteError, match="16x16 or 32x32"):
        dump_maze(Maze.empty(8, 8), "maz")
    unknown = Maze.empty(16, 16, inner=WallState.UNKNOWN)
    for fmt in ("maz", "num"):
        with pytest.raises(MazeWriteError, match="unknown walls"):
            dump_maze(unknown, fmt)
    with pytest.raises(MazeWriteError, match="unknown maze format"):
        dump_maze(unknown, "png")
    with pytest.raises(MazeWriteError, match="start cell"):
        dump_maze(Maze.empty(3, 3, goals=[(0, 0), (1, 1)]), "text")
    assert isinstance(MazeWriteError("x"), InvalidMazeError)


def test_start_inside_classic_goal_round_trips() -> None:
    maze = Maze.empty(4, 4, start=(1, 1))
    assert parse_maze(dump_maze(maze, "text")).maze == maze


# ------------------------------------------------------------------ bad input

def _error(tmp_path, name: str, data: bytes) -> PlannerError:
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(PlannerError) as info:
        read_maze_file(path)
    message = str(info.value)
    assert str(path) in message and "\n" not in message
    return info.value


@pytest.mark.parametrize("name, data, line, column, words", [
    ("empty.txt", b"", None, None, "empty file"),
    ("blank.txt", b"\n \n\n", 1, None, "blank"),
    ("ragged.txt", SMALL.replace("| S |     G |", "| S |     G").encode(), 4, 12, "ragged"),
    ("stray.txt", SMALL.replace("| S |", "| S #").encode(), 4, 5, "stray character '#'"),
    ("stray-cell.txt", SMALL.replace(" S ", " X ").encode(), 4, 3, "stray character 'X'"),
    ("stray-post.txt", SMALL.replace("o   o---o", "o   *---o").encode(), 3, 5, "post"),
    ("stray-segment.txt", SMALL.replace("o   o---o", "o - o---o").encode(), 3, 3, "between posts"),
    ("first.txt", b"hello\n", 1, 1, "stray character 'h'"),
    ("even.txt", SMALL.rsplit("o", 1)[0].rsplit("\n", 1)[0].encode() + b"\n", 4, None, "odd"),
    ("width.txt", b"o---o--\n", 1, 8, "4 x width + 1"),
    ("two-starts.txt", SMALL.replace("G", "S").encode(), 4, 11, "second start"),
    ("not-text.txt", SMALL.encode().replace(b"G", b"\xff"), 4, 11, "not text"),
    ("nul.txt", b"o---o\n|\x00  |\no---o\n", 2, 2, "not text"),
    ("wrong-size.maz", bytes(300), 1, 1, "256 or 1024"),
    ("bad-byte.maz", bytes(255) + b"\x9f", None, None, "four wall bits"),
    ("num-count.num", b"0 0 1 1 1 1\n0 1 1 1 1\n", 2, 10, "6 numbers"),
    ("num-value.num", b"0 0 1 1 2 1\n", 1, 9, "not 0 or 1"),
    ("num-word.num", b"0 0 1 1 x 1\n", 1, 9, "stray 'x'"),
    ("num-twice.num", b"0 0 1 1 1 1\n0 0 1 1 1 1\n", 2, 1, "listed twice"),
    ("num-missing.num", b"0 0 1 1 1 1\n1 1 1 1 1 1\n", 2, None, "not listed"),
    ("num-big.num", b"70 0 1 1 1 1\n", 1, 1, "at most 64x64"),
])
def test_bad_content_gives_one_located_line(tmp_path, name, data, line, column, words) -> None:
    error = _error(tmp_path, name, data)
    assert isinstance(error, MazeFormatError)
    assert words in str(error)
    assert (error.line, error.column) == (line, column)
    where = f"{tmp_path / name}" + (f":{line}" if line else "") + (f":{column}" if column else "")
    assert str(error).startswith(where + ": ")


def test_too_big_grid_is_refused() -> None:
    grid = dump_maze(Maze.empty(64, 64), "text").decode().splitlines()
    wider = [row + (row[-4:]) for row in grid]
    with pytest.raises(MazeFormatError, match="65x64"):
        parse_maze("\n".join(wider).encode())


def test_fifty_megabyte_file_is_refused_without_reading_it(tmp_path) -> None:
    path = tmp_path / "huge.txt"
    with open(path, "wb") as file:
        file.truncate(50 * 1024 * 1024)          # sparse: costs no disk and no time
    started = time.perf_counter()
    with pytest.raises(MazeFileError, match="too large") as info:
        read_maze_file(path)
    assert time.perf_counter() - started < 0.5
    assert str(path) in str(info.value) and str(MAX_FILE_BYTES) in str(info.value)


def test_directory_and_missing_file(tmp_path) -> None:
    with pytest.raises(MazeFileError, match="is a directory") as info:
        read_maze_file(tmp_path)
    assert str(tmp_path) in str(info.value)
    missing = tmp_path / "nope.txt"
    with pytest.raises(MazeFileError, match="no such file") as info:
        read_maze_file(missing)
    assert str(info.value) == f"{missing}: no such file"
    assert isinstance(info.value, OSError)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_fifo_is_refused_without_blocking(tmp_path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(MazeFileError, match="not a regular file"):
        read_maze_file(fifo)


def _read_as_nobody(paths: list[str]) -> list[str]:
    """read_maze_file on each path in a forked child that runs as ``nobody``: "ok" or the error
    message, per path. Forked, not a new interpreter: the venv's python may live where nobody
    cannot reach (here /root/.pyenv, under a 0700 /root), and the child needs nothing but the
    files (and modules already imported: read one file first, as root)."""
    import json
    import pwd
    try:
        user = pwd.getpwnam("nobody")
        uid, gid = user.pw_uid, user.pw_gid
    except KeyError:
        uid = gid = 65534
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:                                     # the child: drop root, read, report, leave
        try:
            os.close(read_end)
            os.setgroups([])
            os.setgid(gid)
            os.setuid(uid)
            results = []
            for path in paths:
                try:
                    read_maze_file(path)
                    results.append("ok")
                except MazeFileError as error:
                    results.append(str(error))
            report = json.dumps(results)
        except BaseException as error:              # anything else is reported, never raised here
            report = json.dumps([f"{type(error).__name__}: {error}"])
        finally:
            try:
                os.write(write_end, report.encode())
            finally:
                os._exit(0)
    os.close(write_end)
    with os.fdopen(read_end, "rb") as pipe:
        data = pipe.read()
    os.waitpid(pid, 0)
    return json.loads(data)


def test_unreadable_file(tmp_path) -> None:
    if not (hasattr(os, "geteuid") and os.geteuid() == 0):
        path = tmp_path / "secret.txt"
        path.write_text(SMALL)
        path.chmod(0)
        with pytest.raises(MazeFileError, match="permission denied") as info:
            read_maze_file(path)
        assert str(info.value) == f"{path}: permission denied"
        return
    # root reads anything: read as nobody, in a folder nobody can enter (tmp_path's parents are
    # 0700), beside a readable file that shows the refusal is the file's mode and nothing else
    import shutil
    import tempfile
    folder = tempfile.mkdtemp(prefix="unreadable-")
    try:
        os.chmod(folder, 0o755)
        readable, secret = os.path.join(folder, "open.txt"), os.path.join(folder, "secret.txt")
        for path, mode in ((readable, 0o644), (secret, 0o600)):
            with open(path, "w") as file:
                file.write(SMALL)
            os.chmod(path, mode)
        read_maze_file(readable)      # as root first: loads what a read imports lazily (the codec)
        assert _read_as_nobody([readable, secret]) == ["ok", f"{secret}: permission denied"]
    finally:
        shutil.rmtree(folder)


def test_parse_without_path_names_a_placeholder() -> None:
    with pytest.raises(MazeFormatError) as info:
        parse_maze(b"")
    assert str(info.value) == "<maze>: empty file: no maze in it"


def test_permission_error_becomes_one_line(tmp_path, monkeypatch) -> None:
    import planner.maze.formats as formats

    path = tmp_path / "secret.txt"
    path.write_text(SMALL)

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(formats, "open", refuse, raising=False)
    with pytest.raises(MazeFileError) as info:
        read_maze_file(path)
    assert str(info.value) == f"{path}: permission denied"


def test_save_creates_the_folder_and_replaces_whole(tmp_path):
    from planner.maze.formats import load_maze, save_maze

    target = tmp_path / "new" / "folder" / "m.txt"
    save_maze(Maze.empty(3, 3), target)
    save_maze(Maze.empty(4, 4), target)
    assert load_maze(target).size == (4, 4)
    assert [p.name for p in target.parent.iterdir()] == ["m.txt"]
