"""Where the real contest mazes are: ``../shared/mazes`` beside the checkout.

Without the folder the tests that need it skip, except under CI (``CI=true``), where a
missing corpus fails the run: CI always has it, so its absence is a broken set-up.
Test helpers are imported one way: by plain module name (``tests/`` is on pytest's path).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

CORPUS = Path(__file__).resolve().parents[1].parent / "shared" / "mazes"


def corpus_path(folder: Path = CORPUS) -> Path:
    """``folder`` if it exists; otherwise skip the test, or fail it when ``CI`` is "true"."""
    if not folder.is_dir():
        message = f"maze corpus not found at {folder}"
        if os.environ.get("CI") == "true":
            pytest.fail(message + " (required under CI)")
        pytest.skip(message)
    return folder
