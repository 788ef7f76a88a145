"""The bridge's error tree: one base class, each error also a builtin type
(python-can's ``CanTimeoutError(CanError, TimeoutError)`` shape)."""

from __future__ import annotations


class BridgeError(Exception):
    """Base of every error raised by ``firmware_bridge``; ``str(error)`` is one line."""
