"""The export layer's error tree: one base class, each error also a builtin type."""

from __future__ import annotations


class ExportError(Exception):
    """Base of every error raised by ``export``; ``str(error)`` is one line fit to show a user."""
