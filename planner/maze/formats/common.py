"""Names shared by the format modules."""

from __future__ import annotations

from planner.errors import InvalidMazeError

FORMATS = ("text", "maz", "num")


class MazeWriteError(InvalidMazeError):
    """A maze the chosen format cannot hold (a .maz that is not 16x16 or 32x32, unknown walls
    in .maz or .num, a start cell that is also a goal in a text grid with special goals).
    ``path`` names the file being written, once known."""

    def __init__(self, message: str, *, path: str | None = None) -> None:
        super().__init__(message)
        self.path = path
