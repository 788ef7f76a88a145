"""The readers and the checker against the real corpus in ``../shared/mazes``.

Selection: every regular file under the corpus whose suffix, ignoring case, is one of the
maze suffixes found there (``.txt``, ``.maze``, ``.map``, ``.maz``, ``.num``). That leaves
out only the collections' README.md and LICENSE files. The suffix picks which files are
tested, never how they are read: the readers sniff the content (mms's ``.maz`` files are
text, maze_tool's are binary).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from planner.maze.check import check_maze
from planner.errors import MazeFormatError, NoRouteError
from planner.maze.formats import ParsedMaze, find_maze_files, read_maze_file
from planner.maze.problems import NO_ROUTE, UNKNOWN_WALLS
from planner.route.search import bfs

EMPTY = "mackorone-mms/old/v2/res/maze/1x1.map"
MAZE_TOOL = "micromouseonline-micromouse_maze_tool/mazefiles"

# The mazes with no route from start to goal, as found (README: 001, filled.map, some
# training and test mazes). The 5x5 and 10x5 ones are small mazes drawn in a corner of a
# 16x16 grid, so the classic centre goal lies outside them.
NO_ROUTE_FILES = {
    "kerikun11-micromouse-maze-data/data/32_unknown.maze",
    "mackorone-mms/old/v2/res/maze/filled.map",
    "micromouseonline-mazefiles/classic/001.txt",
    *(f"micromouseonline-mazefiles/training/{name}.txt" for name in (
        "maze-train-10x5-a", "maze-train-10x5-b", "maze-train-10x5-empty", "minimaze",
        "training-10x5-test1", "training-10x5-test2", "training-10x5-test3",
        "training-10x5-test4")),
    *(f"{MAZE_TOOL}/{kind}/{name}.{ext}" for kind, ext in (("binary", "maz"), ("text", "txt"))
      for name in ("5x5_test1", "5x5_test2", "5x5_test3", "5x5_test4", "map-y7", "map-y77",
                   "maze-train-10x5-a", "maze-train-10x5-q", "maze-train-10x5", "minimaze")),
}


@pytest.fixture(scope="module")
def parsed(corpus: Path) -> dict[str, ParsedMaze]:
    """Every readable corpus maze by its path relative to the corpus."""
    result = {}
    for path in find_maze_files(corpus):
        name = path.relative_to(corpus).as_posix()
        if name != EMPTY:
            result[name] = read_maze_file(path)
    return result


def test_selection_finds_every_collection(corpus: Path) -> None:
    files = find_maze_files(corpus)
    tops = {p.relative_to(corpus).parts[0] for p in files}
    assert tops == {"micromouseonline-mazefiles", "micromouseonline-micromouse_maze_tool",
                    "kerikun11-micromouse-maze-data", "mackorone-mms"}
    assert len(files) > 1000
    assert not any(p.name.upper().startswith(("README", "LICENSE")) for p in files)


def test_every_file_parses_except_the_empty_one(corpus: Path) -> None:
    failures = {}
    for path in find_maze_files(corpus):
        try:
            read_maze_file(path)
        except MazeFormatError as error:
            failures[path.relative_to(corpus).as_posix()] = str(error)
    assert list(failures) == [EMPTY]
    assert failures[EMPTY] == f"{corpus / EMPTY}: empty file: no maze in it"


def test_formats_are_sniffed_from_content(parsed: dict[str, ParsedMaze]) -> None:
    for name, result in parsed.items():
        if name.startswith(f"{MAZE_TOOL}/binary/"):
            assert result.format == "maz", name
        elif name.startswith("mackorone-mms/") and name.endswith((".maz", ".num")):
            assert result.format == "num", name
        else:
            assert result.format == "text", name


def test_sizes_marks_and_quirks(parsed: dict[str, ParsedMaze]) -> None:
    sizes = {r.maze.size for r in parsed.values()}
    assert {(1, 1), (2, 3), (4, 4), (8, 8), (9, 9), (16, 16), (21, 21), (32, 32),
            (64, 64)} <= sizes
    crlf = parsed["micromouseonline-mazefiles/classic/br2025-robochallenge-day1.txt"].maze
    assert crlf.size == (16, 16)
    unmarked = parsed[f"{MAZE_TOOL}/text/86.txt"].maze
    assert unmarked.start == (0, 0)
    assert unmarked.goals == frozenset({(7, 7), (7, 8), (8, 7), (8, 8)})
    assert parsed["kerikun11-micromouse-maze-data/data/32_unknown.maze"].maze.has_unknown_walls()
    # No file in the corpus has a wall whose two sides disagree.
    assert all(r.problems == () for r in parsed.values())


def test_maz_and_txt_of_maze_tool_agree_on_walls_and_routes(parsed: dict[str, ParsedMaze]) -> None:
    pairs = 0
    for name, binary in parsed.items():
        if not name.startswith(f"{MAZE_TOOL}/binary/"):
            continue
        text = parsed.get(f"{MAZE_TOOL}/text/{Path(name).stem}.txt")
        if text is None:
            continue  # JCP01.MAZ has no text twin
        pairs += 1
        assert binary.maze == text.maze, name
        try:
            route = bfs(binary.maze)
        except NoRouteError:
            with pytest.raises(NoRouteError):
                bfs(text.maze)
        else:
            assert bfs(text.maze) == route, name
    assert pairs > 250


def test_no_route_mazes_are_reported_as_such(parsed: dict[str, ParsedMaze]) -> None:
    verdicts = {name: check_maze(result) for name, result in parsed.items()}
    no_route = {name for name, problems in verdicts.items()
                if any(p.code == NO_ROUTE for p in problems)}
    assert no_route == NO_ROUTE_FILES
    for name in sorted(NO_ROUTE_FILES - {"kerikun11-micromouse-maze-data/data/32_unknown.maze"}):
        with pytest.raises(NoRouteError):
            bfs(parsed[name].maze)
    assert any(p.code == UNKNOWN_WALLS
               for p in verdicts["kerikun11-micromouse-maze-data/data/32_unknown.maze"])


def test_missing_corpus_skips_locally_and_fails_under_ci(tmp_path, monkeypatch) -> None:
    from shared_corpus import corpus_path

    missing = tmp_path / "no-corpus"
    monkeypatch.setenv("CI", "false")
    with pytest.raises(pytest.skip.Exception):
        corpus_path(missing)
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="required under CI"):
        corpus_path(missing)
    assert corpus_path(tmp_path) == tmp_path
