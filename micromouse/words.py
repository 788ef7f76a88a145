"""Small pieces of human output shared by the commands: cells, cell lists, counted nouns.

One way to write a cell in every command's human output, ``(7,7)``, never a Python repr
(``[(7, 7), (7, 8)]``), and ``1 file`` but ``2 files``.
"""

from __future__ import annotations

from planner.maze import cell_text as cell, cells_text as cells  # one spelling, planner's messages too


def plural(count: int, word: str, many: str | None = None) -> str:
    """``1 file``, ``2 files`` (``many`` for an irregular plural)."""
    return f"{count} {word if count == 1 else many or word + 's'}"
