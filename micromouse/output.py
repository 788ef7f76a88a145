"""Output helpers shared by the subcommands: JSON, progress bars."""

from __future__ import annotations

import json
import sys
from typing import Any, Iterable, Iterator, TypeVar

T = TypeVar("T")


def print_json(value: Any) -> None:
    """One JSON document on stdout."""
    json.dump(value, sys.stdout, indent=2, sort_keys=False)
    sys.stdout.write("\n")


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
