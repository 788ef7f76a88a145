"""Shared fixtures. ``corpus``: the real mazes in ``../shared/mazes`` beside the checkout.

Without the folder the tests that need it skip, except under CI (``CI=true``), where a
missing corpus fails the run: CI always has it, so its absence is a broken set-up.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from shared_corpus import CORPUS, corpus_path

__all__ = ["CORPUS", "corpus", "corpus_path"]

@pytest.fixture(scope="session")
def corpus() -> Path:
    """The corpus folder; skips (or fails under CI) when it is absent."""
    return corpus_path()
