"""Writing a file whole or not at all, the one way every writer of the project does it."""

from __future__ import annotations

import os
from pathlib import Path


def write_atomically(path: str | os.PathLike[str], data: bytes, *, durable: bool = False) -> None:
    """Write ``data`` to ``path`` so that a reader only ever sees the old file or the new one.

    The bytes go to ``NAME.tmp`` beside it, which is then renamed over ``path``
    (``os.replace``); an interrupted write leaves the old file valid and removes the partial
    one. ``durable`` also flushes the new file to the disk before the rename (a board's flash
    image); the folder is created when missing. An ``OSError`` is the caller's to name.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(target.name + ".tmp")
    try:
        with open(temporary, "wb") as handle:
            handle.write(data)
            if durable:
                handle.flush()
                os.fsync(handle.fileno())
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
