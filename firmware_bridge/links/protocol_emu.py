"""pyserial's handler for ``emu://`` (found through ``serial.protocol_handler_packages``).

``serial.serial_for_url("emu://?maze=FILE")`` returns this Serial: the in-process mock MCU
behind pyserial's API, for any pyserial tool. Through pyserial the caller keeps its own clock,
so the emulator runs in real time (``speed=0`` means 1 here; ``speed=F`` runs F times faster).
"""

from __future__ import annotations

import time
from typing import Any

import serial

from firmware_bridge.errors import BridgeError
from planner.errors import PlannerError


class Serial(serial.SerialBase):  # type: ignore[misc, unused-ignore]
    """The mock MCU as a pyserial port."""

    def open(self) -> None:
        from firmware_bridge.links.emu import EmuLink

        if self._port is None:
            raise serial.SerialException("port must be configured before it can be used")
        url = str(self._port)
        try:
            self._link = EmuLink(url, baud=self._baudrate)
            if self._link.speed == 0:    # the caller's clock is real: so is the board's
                self._link.speed = 1.0
        except (BridgeError, PlannerError, OSError) as error:  # pyserial callers expect SerialException
            raise serial.SerialException(str(error)) from None
        self._buffer = bytearray()
        self.is_open = True

    def close(self) -> None:
        if getattr(self, "_link", None) is not None:
            self._link.close()
        self.is_open = False

    def _reconfigure_port(self) -> None:
        pass

    def from_url(self, url: str) -> str:
        return url

    @property
    def in_waiting(self) -> int:
        self._buffer += self._link.read(0)
        return len(self._buffer)

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise serial.PortNotOpenError()
        deadline = None if self._timeout is None else time.monotonic() + self._timeout
        while len(self._buffer) < size:
            left = 0.05 if deadline is None else deadline - time.monotonic()
            if left <= 0:
                break
            self._buffer += self._link.read(min(left, 0.05))
        data, self._buffer = bytes(self._buffer[:size]), self._buffer[size:]
        return data

    def write(self, data: Any) -> int:
        if not self.is_open:
            raise serial.PortNotOpenError()
        payload = bytes(data)
        self._link.write(payload)
        return len(payload)

    def reset_input_buffer(self) -> None:
        self._buffer.clear()

    def reset_output_buffer(self) -> None:
        pass
