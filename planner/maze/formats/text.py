"""The ASCII grid format (micromouseonline ``.txt``, kerikun ``.maze``, mms ``.map``).

An N-wide, M-high maze is 2M+1 lines of 4N+1 characters, the north edge first. Post rows
hold a post (``o`` or ``+``) every 4 columns with ``---`` (wall), three spaces (open) or
`` . `` (unknown) between; cell rows hold ``|`` (wall), a space (open) or ``.`` (unknown)
every 4 columns, around a three-character interior that is blank, `` S `` or `` G ``.

Accepted quirks: CRLF line endings, a UTF-8 byte-order mark, trailing blank lines,
trailing spaces beyond the last post, no ``S`` (start (0, 0)) and no ``G`` (classic goals).
"""

from __future__ import annotations

import numpy as np

from planner.errors import InvalidMazeError, MazeFormatError
from planner.maze.formats.common import MazeWriteError
from planner.maze.model import MAX_SIZE, Cell, Maze, WallState, classic_goals
from planner.words import cell_text

POSTS = "o+"
WRITE_POST = "o"
_SEGMENTS = {"---": WallState.WALL, "   ": WallState.OPEN, " . ": WallState.UNKNOWN}
_BARS = {"|": WallState.WALL, " ": WallState.OPEN, ".": WallState.UNKNOWN}
_SEGMENT_TEXT = {state: text for text, state in _SEGMENTS.items()}
_BAR_TEXT = {state: text for text, state in _BARS.items()}


def _fail(reason: str, line: int, column: int | None = None) -> MazeFormatError:
    return MazeFormatError(reason, line=line, column=column)


def _common_prefix(a: str, b: str) -> int:
    return next((k for k, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))


def _split_lines(text: str) -> list[str]:
    """Lines without their endings (LF or CRLF), trailing blank lines dropped."""
    lines = text.split("\n")
    lines = [line[:-1] if line.endswith("\r") else line for line in lines]
    while lines and not lines[-1].strip():
        lines.pop()
    return lines


def _trimmed(line: str, number: int, length: int) -> str:
    """``line`` cut to ``length`` characters (only spaces may follow); raises when ragged."""
    if "\t" in line:  # an editor's tab makes the line look whole but count short or long
        raise _fail("a tab: an ASCII maze is drawn with spaces (4 columns a cell)", number,
                    line.index("\t") + 1)
    if len(line) > length:
        extra = line[length:]
        if extra.strip(" "):
            column = length + 1 + (len(extra) - len(extra.lstrip(" ")))
            raise _fail(f"stray character {line[column - 1]!r} beyond the east edge "
                        f"(lines are {length} characters)", number, column)
        return line[:length]
    if len(line) < length:
        raise _fail(f"ragged line: {len(line)} characters where line 1 has {length}",
                    number, len(line) + 1)
    return line


def parse_text(text: str) -> Maze:
    """The maze drawn in ``text``; raises :class:`MazeFormatError` with line and column."""
    lines = _split_lines(text)
    if not lines:
        raise _fail("no maze: the file holds only blank lines", 1)
    first = lines[0].rstrip(" ")
    length = len(first)
    if length < 5 or (length - 1) % 4:
        raise _fail(f"the first line is {length} characters long: a post row of an ASCII maze "
                    "is 4 x width + 1 characters (posts 'o' or '+' every 4 columns)", 1, length + 1)
    lines = [_trimmed(line, number, length) for number, line in enumerate(lines, 1)]
    if len(lines) < 3 or len(lines) % 2 == 0:
        raise _fail(f"the grid has {len(lines)} lines: an ASCII maze has 2 x height + 1 lines, "
                    "an odd number of at least 3", len(lines))
    width, height = (length - 1) // 4, (len(lines) - 1) // 2
    if width > MAX_SIZE or height > MAX_SIZE:
        raise _fail(f"the grid is {width}x{height} cells: mazes are at most {MAX_SIZE}x{MAX_SIZE}",
                    1)
    horizontal = np.zeros((height + 1, width), np.uint8)
    vertical = np.zeros((height, width + 1), np.uint8)
    starts: list[tuple[Cell, int, int]] = []
    goals: list[Cell] = []
    for row, line in enumerate(lines):
        number = row + 1
        if row % 2 == 0:
            j = height - row // 2
            for i in range(width + 1):
                char = line[4 * i]
                if char not in POSTS:
                    raise _fail(f"stray character {char!r} where a post ('o' or '+') belongs",
                                number, 4 * i + 1)
                if i < width:
                    segment = line[4 * i + 1:4 * i + 4]
                    state = _SEGMENTS.get(segment)
                    if state is None:
                        offset = max(_common_prefix(segment, known) for known in _SEGMENTS)
                        raise _fail(f"stray characters {segment!r} between posts: expected "
                                    "'---' (wall), '   ' (open) or ' . ' (unknown)",
                                    number, 4 * i + 2 + offset)
                    horizontal[j, i] = state
        else:
            y = height - 1 - row // 2
            for i in range(width + 1):
                char = line[4 * i]
                state = _BARS.get(char)
                if state is None:
                    raise _fail(f"stray character {char!r} where a wall ('|', ' ' or '.') "
                                "belongs", number, 4 * i + 1)
                vertical[y, i] = state
                if i == width:
                    break
                interior = line[4 * i + 1:4 * i + 4]
                marks = interior.strip(" ")
                if marks in ("", "S", "G") and interior[0] == interior[2] == " ":
                    if marks == "S":
                        starts.append(((i, y), number, 4 * i + 3))
                    elif marks == "G":
                        goals.append((i, y))
                    continue
                offset = next((k for k, c in enumerate(interior)
                               if c != " " and not (k == 1 and c in "SG")), 0)
                raise _fail(f"stray character {interior[offset]!r} in cell {cell_text((i, y))}: expected "
                            "' ', 'S' (start) or 'G' (goal) in the middle", number,
                            4 * i + 2 + offset)
    if len(starts) > 1:
        _, line_no, column = starts[1]
        raise _fail(f"a second start mark 'S' (the first is on line {starts[0][1]})",
                    line_no, column)
    start = starts[0][0] if starts else (0, 0)
    try:
        return Maze.from_arrays(horizontal, vertical, start=start, goals=goals)
    except InvalidMazeError as error:  # pragma: no cover - the checks above prevent it
        raise _fail(str(error), 1) from None


def dump_text(maze: Maze) -> bytes:
    """The ASCII grid with ``o`` posts, ``S`` on the start and ``G`` on each goal cell.

    The start cell can only carry ``S``; a start inside the goal area is written faithfully
    when the goals are the classic ones (then no ``G`` is written: the reader's default).
    """
    goals = maze.goals
    classic = goals == classic_goals(maze.width, maze.height)
    if maze.start in goals and not classic:
        raise MazeWriteError(f"the text format cannot mark start cell {cell_text(maze.start)} as a goal "
                               "too (it holds one mark per cell)")
    marked = frozenset() if classic and maze.start in goals else goals
    h = maze.horizontal_array()
    v = maze.vertical_array()
    rows: list[str] = []
    for j in range(maze.height, -1, -1):
        rows.append(WRITE_POST + "".join(_SEGMENT_TEXT[WallState(h[j, x])] + WRITE_POST
                                         for x in range(maze.width)))
        if j == 0:
            break
        y = j - 1
        parts = []
        for x in range(maze.width):
            mark = "S" if (x, y) == maze.start else "G" if (x, y) in marked else " "
            parts.append(_BAR_TEXT[WallState(v[y, x])] + f" {mark} ")
        parts.append(_BAR_TEXT[WallState(v[y, maze.width])])
        rows.append("".join(parts))
    return ("\n".join(rows) + "\n").encode("ascii")
