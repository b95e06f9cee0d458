"""The byte link to the microcontroller: a Protocol, a pyserial implementation, an in-process mock.

The driver core only sees :class:`ByteLink`; the same code runs against a USB-serial adapter, a
pseudo-terminal made by ``mock_mcu``, or :class:`SimLink` (the simulator in this process).
"""
from __future__ import annotations

import select
import time
from collections.abc import Callable
from typing import Protocol

import serial

from apf_base_driver.mcu_sim import McuSim
from apf_base_driver.protocol import BAUD


class LinkError(OSError):
    """The link is gone (unplugged, closed, I/O error): close it and reopen later."""


class ByteLink(Protocol):
    """A bidirectional byte stream."""

    def write(self, data: bytes) -> None:
        """Send ``data``; raise :class:`LinkError` if the link is gone."""
        ...

    def read(self, timeout_s: float) -> bytes:
        """Bytes available within ``timeout_s`` (``b''`` on timeout); :class:`LinkError` if gone."""
        ...

    def reset_input(self) -> None:
        """Discard buffered input."""
        ...

    def close(self) -> None:
        """Release the link (idempotent)."""
        ...


class SerialLink:
    """A serial port (or pty) through pyserial, 8N1, no flow control.

    Raises:
        LinkError: the port cannot be opened (does not exist yet, busy, no permission).
    """

    def __init__(self, port: str, baud: int = BAUD) -> None:
        self.port = port
        try:
            self._ser: serial.Serial | None = serial.Serial(
                port, baud, bytesize=8, parity='N', stopbits=1, timeout=0, write_timeout=0.5,
                exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f'cannot open serial port {port!r}: {exc}. Check the device exists '
                            '(udev symlink, cable) and that you are in the dialout group') from exc

    def _port(self) -> serial.Serial:
        if self._ser is None:
            raise LinkError(f'serial port {self.port!r} is closed')
        return self._ser

    def write(self, data: bytes) -> None:
        """Send ``data``."""
        try:
            self._port().write(data)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f'write to {self.port!r} failed: {exc}') from exc

    def read(self, timeout_s: float) -> bytes:
        """Block up to ``timeout_s`` for the first byte, then return all that is buffered."""
        ser = self._port()
        try:
            # select() rather than pyserial's timeout: setting ser.timeout re-runs tcsetattr.
            if not select.select([ser.fileno()], [], [], max(0.0, timeout_s))[0]:
                return b''
            return bytes(ser.read(ser.in_waiting or 1))
        except (serial.SerialException, OSError, TypeError, ValueError) as exc:
            # pyserial reports an unplugged device (and a pty whose master closed) as
            # "device reports readiness to read but returned no data" or EIO.
            raise LinkError(f'read from {self.port!r} failed: {exc}') from exc

    def reset_input(self) -> None:
        """Discard buffered input."""
        try:
            self._port().reset_input_buffer()
        except (serial.SerialException, OSError, TypeError) as exc:
            raise LinkError(f'flush of {self.port!r} failed: {exc}') from exc

    def close(self) -> None:
        """Close the port."""
        if self._ser is not None:
            try:
                self._ser.close()
            except (serial.SerialException, OSError):
                pass
            self._ser = None


class SimLink:
    """:class:`ByteLink` to a :class:`McuSim` in this process (``port: mock``).

    Args:
        sim: the simulator; created with the default config if omitted.
        clock: monotonic clock [s] the simulator runs on.
        sleep: how to wait for the next STATUS frame (tests pass a fake).
    """

    def __init__(self, sim: McuSim | None = None, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self._clock = clock
        self._sleep = sleep
        self.sim = sim or McuSim(t0_s=clock())
        self.closed = False

    def write(self, data: bytes) -> None:
        """Deliver ``data`` to the simulator now."""
        if self.closed:
            raise LinkError('simulated link is closed')
        self.sim.receive(data, self._clock())

    def read(self, timeout_s: float) -> bytes:
        """Run the simulator to now; if it has nothing to say, wait for its next STATUS."""
        if self.closed:
            raise LinkError('simulated link is closed')
        now = self._clock()
        self.sim.advance(now)
        out = self.sim.take_output()
        if out or timeout_s <= 0:
            return out
        wait = min(timeout_s, max(0.0, self.sim.next_event_s - now))
        self._sleep(wait)
        self.sim.advance(self._clock())
        return self.sim.take_output()

    def reset_input(self) -> None:
        """Discard what the simulator has sent."""
        self.sim.advance(self._clock())
        self.sim.take_output()

    def close(self) -> None:
        """Mark the link closed (the simulator keeps its state, like a powered MCU)."""
        self.closed = True
