"""Reading the user's maze files for a command: notes on stderr, errors that name the file."""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from typing import Iterator

from planner.errors import NoRouteError
from planner.maze.formats import ParsedMaze, read_maze_file
from planner.maze import Maze


def read_maze(path: str | os.PathLike[str]) -> ParsedMaze:
    """The parsed maze; each assumption the reader made is one note line on stderr."""
    parsed = read_maze_file(path)
    for note in parsed.notes:
        print(f"micromouse: note: {os.fspath(path)}: {note}", file=sys.stderr)
    return parsed


def load_maze(path: str | os.PathLike[str]) -> Maze:
    """The maze in ``path`` (see :func:`read_maze`)."""
    return read_maze(path).maze


@contextmanager
def about_maze(path: str | os.PathLike[str]) -> Iterator[None]:
    """Errors raised inside name the maze file ``path`` (a no-route found while planning)."""
    try:
        yield
    except NoRouteError as error:
        if error.path is not None:
            raise
        raise error.located(os.fspath(path)) from None
