"""Output helpers shared by the subcommands: JSON, progress bars."""

from __future__ import annotations

import json
import re
import sys
from typing import Any, Iterable, Iterator, TypeVar

T = TypeVar("T")


_NUMBER_LIST = re.compile(r"\[\s*(-?[\d.eE+-]+(?:,\s*-?[\d.eE+-]+)*)\s*\]")


def print_json(value: Any) -> None:
    """One JSON document on stdout, indented, with short lists of numbers (cells) on one line."""
    text = json.dumps(value, indent=2)
    text = _NUMBER_LIST.sub(lambda m: "[" + re.sub(r",\s*", ", ", m.group(1)) + "]", text)
    sys.stdout.write(text + "\n")


def progress(items: Iterable[T], *, total: int | None = None, label: str = "") -> Iterator[T]:
    """Items as they come, with a progress bar on stderr only when stderr is a terminal."""
    if not sys.stderr.isatty():
        yield from items
        return
    items = list(items) if total is None else items
    total = len(items) if total is None else total  # type: ignore[arg-type]
    for index, item in enumerate(items, 1):
        width = 30
        filled = width * index // max(total, 1)
        sys.stderr.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {index}/{total}")
        sys.stderr.flush()
        yield item
    sys.stderr.write("\n")


class StatusLine:
    """A one-line status on stderr, rewritten in place, only when stderr is a terminal:
    the progress display of work whose length is not known ahead (a search run)."""

    def __init__(self, label: str = "") -> None:
        self.label = label
        self.shown = sys.stderr.isatty()
        self._width = 0

    def update(self, text: str) -> None:
        if not self.shown:
            return
        line = f"{self.label} {text}".strip()
        sys.stderr.write("\r" + line.ljust(self._width))
        sys.stderr.flush()
        self._width = len(line)

    def close(self) -> None:
        if self.shown and self._width:
            sys.stderr.write("\n")
            sys.stderr.flush()
        self._width = 0
