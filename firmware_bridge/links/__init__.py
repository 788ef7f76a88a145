"""Links: one interface to the board whatever carries the bytes (python-can's ``BusABC`` shape).

:class:`~firmware_bridge.links.base.Link` is the abstract base; backends register by name
(:mod:`~firmware_bridge.links.registry`) and :func:`open_link` picks one from a single string:

* ``emu://?maze=FILE&seed=1&faults=0.01&baud=115200&speed=0``: the mock MCU inside this
  process (:mod:`firmware_bridge.links.emu`); ``speed=0`` runs in virtual time;
* ``tcp://HOST:PORT``: a raw TCP byte stream (as ``micromouse emulate --tcp`` serves);
* anything else: a serial device path (``/dev/ttyUSB0``, ``COM3``, a pty path) or a pyserial
  URL (``socket://``, ``loop://``, ``spy://``, ``rfc2217://``) through ``serial.serial_for_url``.

Importing this package also registers ``emu://`` with pyserial (``protocol_handler_packages``),
so ``serial.serial_for_url("emu://?maze=...")`` works in any pyserial tool, in real time.
"""

from __future__ import annotations

import serial

from firmware_bridge.links.base import Link
from firmware_bridge.links.registry import BACKENDS, backend_for, open_link, register_backend

if "firmware_bridge.links" not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append("firmware_bridge.links")

__all__ = ["BACKENDS", "Link", "backend_for", "open_link", "register_backend"]
