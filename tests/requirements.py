"""What a test needs from outside the project: a Python package or a command-line tool.

Where it is absent the test (or, called at module level, the whole file) skips, except under CI
(``CI=true``), where it fails: CI installs everything (``scripts/venv.sh`` the packages,
``scripts/c_tools.sh`` the C tools), so an absence there is a broken set-up, and a skip would
let a whole test file vanish from a green run. The same rule as ``shared_corpus.corpus_path``.
At module level the failure is a collection error, which stops the run with a non-zero exit.
"""

from __future__ import annotations

import importlib
import os
import shutil
from types import ModuleType
from typing import NoReturn

import pytest


def under_ci() -> bool:
    """Whether this run is CI's (``CI=true``), where nothing may be skipped for want of a tool."""
    return os.environ.get("CI") == "true"


def unavailable(message: str) -> NoReturn:
    """Skip (module-level calls skip the file), or fail under CI, saying what is missing."""
    __tracebackhide__ = True   # reported at the caller: the test file, not this helper
    if under_ci():
        pytest.fail(f"{message} (required under CI=true)", pytrace=False)
    pytest.skip(message, allow_module_level=True)


def need_module(name: str) -> ModuleType:
    """The imported module ``name``; skips where it cannot be imported (fails under CI)."""
    __tracebackhide__ = True   # reported at the caller: the test file, not this helper
    try:
        return importlib.import_module(name)
    except ImportError as error:
        reason = str(error)
    unavailable(f"{name} cannot be imported ({reason}); scripts/venv.sh installs it")   # not chained to the ImportError


def need_tool(name: str) -> str:
    """The path of the program ``name`` on PATH; skips where it is absent (fails under CI)."""
    __tracebackhide__ = True   # reported at the caller: the test file, not this helper
    path = shutil.which(name)
    if path is None:
        unavailable(f"{name} is not installed; scripts/c_tools.sh installs it under CI=true")
    return path
