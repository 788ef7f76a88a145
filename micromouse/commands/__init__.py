"""The CLI's commands: every module (or subpackage, for a group) here is one command.

A command module exposes ``register(sub)``, which adds its parser to the subparsers ``sub``
and sets ``func``; a group package's ``__init__`` does the same for its own subcommands.
The package's contents are the command list: adding a module adds a command.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
from types import ModuleType


def command_modules(package: ModuleType) -> list[ModuleType]:
    """The command modules directly inside ``package``, in name order."""
    names = sorted(info.name for info in pkgutil.iter_modules(package.__path__)
                   if not info.name.startswith("_"))
    return [importlib.import_module(f"{package.__name__}.{name}") for name in names]


def register_all(package: ModuleType, sub: argparse._SubParsersAction) -> None:
    """Register every command of ``package`` with ``sub``."""
    for module in command_modules(package):
        module.register(sub)
