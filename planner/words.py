"""How every message and every command's human output writes cells and counts: ``(7,7)``,
never a Python repr (``[(7, 7), (7, 8)]``), and ``1 file`` but ``2 files``."""

from __future__ import annotations

from typing import Iterable

Cell = tuple[int, int]


def cell_text(cell: Cell) -> str:
    """``(x,y)``: how every message and every command's human output writes a cell."""
    return f"({cell[0]},{cell[1]})"


def cells_text(cells: Iterable[Cell], limit: int | None = None) -> str:
    """The cells sorted and space-separated, ``(7,7) (7,8) (8,7) (8,8)``; past ``limit``,
    ``... and N more``."""
    ordered = sorted(cells)
    shown = " ".join(cell_text(c) for c in ordered[:limit])
    return shown + (f" and {len(ordered) - limit} more" if limit is not None and len(ordered) > limit else "")


def plural(count: int, word: str, many: str | None = None) -> str:
    """``1 file``, ``2 files`` (``many`` for an irregular plural)."""
    return f"{count} {word if count == 1 else many or word + 's'}"
