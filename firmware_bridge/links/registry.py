"""Backend name -> the Link class that carries it, and :func:`open_link` (python-can's registry).

Backends are named as ``"package.module:Class"`` strings and imported when first used, so
opening a TCP link never imports pyserial's backend or the emulator; being apart from
:mod:`~firmware_bridge.links.base` keeps the backends (which subclass ``Link``) from importing
the module that names them.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable

from firmware_bridge.errors import BadLinkURL
from firmware_bridge.links.base import Link

BACKENDS: dict[str, str] = {
    "emu": "firmware_bridge.links.emu:EmuLink",
    "tcp": "firmware_bridge.links.tcp:TcpLink",
    "serial": "firmware_bridge.links.serial_port:SerialLink",
}
"""Backend name -> ``module:Class``, imported when first used (python-can's registry)."""

def register_backend(name: str, target: str) -> None:
    """Add a backend: ``target`` is ``"package.module:Class"``."""
    BACKENDS[name] = target


def backend_for(channel: str) -> str:
    """The backend name a channel string selects."""
    scheme = channel.split("://", 1)[0].lower() if "://" in channel else ""
    if scheme in BACKENDS and scheme != "serial":
        return scheme
    return "serial"


def load_backend(name: str) -> Callable[..., Link]:
    try:
        module_name, class_name = BACKENDS[name].split(":")
    except KeyError:
        raise BadLinkURL(f"no link backend {name!r} (known: {', '.join(sorted(BACKENDS))})") from None
    cls: Any = getattr(importlib.import_module(module_name), class_name)
    return cls  # type: ignore[no-any-return, unused-ignore]


def open_link(channel: str, *, baud: int | None = None, **options: Any) -> Link:
    """The Link for ``channel`` (see the package docstring), opened."""
    if not channel:
        raise BadLinkURL("no port given")
    return load_backend(backend_for(channel))(channel, baud=baud, **options)
