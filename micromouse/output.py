"""Output helpers shared by the subcommands: JSON, progress bars."""

from __future__ import annotations

import json
import math
import os
import re
import sys
from pathlib import Path
from typing import Any, Iterable, Iterator, TypeVar

T = TypeVar("T")


class OutputPathError(Exception):
    """A file the user asked for that cannot be written where asked; one line, names the path."""

    def __init__(self, path: str | os.PathLike[str], reason: str) -> None:
        self.path = str(path)
        super().__init__(f"{self.path}: {reason}")


def output_path(path: str | os.PathLike[str], *, suffixes: tuple[str, ...] = ()) -> Path:
    """``path``, ready to be written exactly as given, its missing folders created.

    A suffix outside ``suffixes`` (when given) is refused rather than silently changed; a
    folder that cannot be created is named with the reason, in one line.
    """
    target = Path(path)
    if suffixes and target.suffix.lower() not in suffixes:
        raise OutputPathError(path, f"the file name must end in {' or '.join(suffixes)}")
    if target.is_dir():
        raise OutputPathError(path, "is a folder; give a file name")
    output_folder(target.parent, about=path)
    return target


def output_folder(folder: str | os.PathLike[str], *, about: str | os.PathLike[str] | None = None) -> Path:
    """``folder``, created with its parents when missing (as ``mkdir -p``).

    An error names ``about`` (the file being written, when there is one) and the folder that
    could not be made, so ``--out /proc/nope`` says ``/proc/nope``, not a file inside it.
    """
    target = Path(folder)
    if target.is_dir():
        return target
    if target.exists():
        if about is None or os.fspath(about) == os.fspath(folder):  # "X: X is a file" says X twice
            raise OutputPathError(folder, "is a file, not a folder")
        raise OutputPathError(about, f"{os.fspath(folder)} is a file, not a folder")
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        reason = error.strerror or str(error)
        if about is None or os.fspath(about) == os.fspath(folder):
            raise OutputPathError(folder, f"cannot create this folder: {reason}") from None
        raise OutputPathError(about, f"cannot create its folder {os.fspath(folder)}: {reason}") from None
    return target


def write_failed(path: str | os.PathLike[str], error: OSError) -> OutputPathError:
    """The one-line error for an OSError met while writing ``path``."""
    return OutputPathError(path, f"cannot write: {error.strerror or error}")


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float (NaN, inf) as None, so the output is JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


_NUMBER_LIST = re.compile(r"\[\s*(-?[\d.eE+-]+(?:,\s*-?[\d.eE+-]+)*)\s*\]")


def print_json(value: Any) -> None:
    """One JSON document on stdout, indented, with short lists of numbers (cells) on one line."""
    text = json.dumps(json_safe(value), indent=2, allow_nan=False)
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
