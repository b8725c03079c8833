"""Byte transports for the GRBL protocol: the protocol only needs to write bytes and read
lines, so tests can give it a scripted exchange and the station a pyserial port.

Every pyserial and operating-system failure is turned here into one typed error from
drivers/errors.py, so nothing above this file sees a SerialException or an OSError.
"""

from __future__ import annotations

import errno
import logging
import termios
import time
from typing import Protocol, runtime_checkable

import serial

from drivers.errors import (
    DeviceTimeoutError,
    PortBusyError,
    PortError,
    PortNotFoundError,
    PortVanishedError,
)

log = logging.getLogger(__name__)

# Failures a vanished device produces: SerialException (an OSError) on read and write, a
# plain OSError from in_waiting, termios.error from buffer resets.
_LINK_FAILURES = (serial.SerialException, OSError, termios.error)
_BUSY_ERRNOS = {errno.EAGAIN, errno.EWOULDBLOCK, errno.EBUSY}
_MISSING_ERRNOS = {errno.ENOENT, errno.ENODEV, errno.ENXIO}


@runtime_checkable
class ByteTransport(Protocol):
    """What GrblProtocol needs from a link."""

    def write(self, data: bytes) -> None:
        """Send bytes as they are (no terminator added)."""
        ...

    def read_line(self, timeout_s: float) -> bytes | None:
        """One line without its terminator ("\\n", a trailing "\\r" removed), or None when
        no complete line arrived within `timeout_s` in total."""
        ...

    def close(self) -> None:
        """Release the link; safe to call twice."""
        ...


class SerialTransport:
    """A ByteTransport over a pyserial port (device path or pyserial URL)."""

    # Short per-read timeout: a line read loops on it until its own total deadline.
    _POLL_S = 0.02

    def __init__(self, port: str, baudrate: int = 115200, write_timeout_s: float = 1.0) -> None:
        self.port = port
        self._buffer = bytearray()
        kwargs: dict[str, object] = {
            "baudrate": baudrate,
            "bytesize": serial.EIGHTBITS,
            "parity": serial.PARITY_NONE,
            "stopbits": serial.STOPBITS_ONE,
            "timeout": self._POLL_S,
            "write_timeout": write_timeout_s,
        }
        if "://" not in port:  # URL handlers (loop://, socket://) know no locks
            kwargs["exclusive"] = True
        try:
            self._serial: serial.SerialBase | None = serial.serial_for_url(port, **kwargs)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise _open_error(port, exc) from exc

    def write(self, data: bytes) -> None:
        ser = self._require_open()
        try:
            ser.write(data)
            ser.flush()
        except serial.SerialTimeoutException as exc:
            raise DeviceTimeoutError(f"writing to {self.port} timed out: {exc}") from exc
        except _LINK_FAILURES as exc:
            raise PortVanishedError(f"serial port {self.port} vanished on write: {exc}") from exc

    def read_line(self, timeout_s: float) -> bytes | None:
        ser = self._require_open()
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            line = self._pop_line()
            if line is not None:
                return line
            try:
                waiting = ser.in_waiting
                # A zero timeout only takes what has arrived; otherwise wait a poll slice.
                chunk = ser.read(waiting) if timeout_s <= 0 else ser.read(max(1, waiting))
            except _LINK_FAILURES as exc:
                raise PortVanishedError(
                    f"serial port {self.port} vanished on read: {exc}"
                ) from exc
            self._buffer.extend(chunk)
            # The deadline bounds the whole line, even against a slow trickle of bytes.
            if timeout_s <= 0 or time.monotonic() >= deadline:
                return self._pop_line()

    def close(self) -> None:
        ser, self._serial = self._serial, None
        if ser is None:
            return
        try:
            ser.close()
        except _LINK_FAILURES as exc:  # closing a dead link: nothing left to release
            log.debug("closing %s: %s", self.port, exc)

    def _pop_line(self) -> bytes | None:
        end = self._buffer.find(b"\n")
        if end < 0:
            return None
        line = bytes(self._buffer[:end])
        del self._buffer[: end + 1]
        return line.rstrip(b"\r")

    def _require_open(self) -> serial.SerialBase:
        if self._serial is None:
            raise PortError(f"serial port {self.port} is closed")
        return self._serial


def _open_error(port: str, exc: Exception) -> PortError:
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code in _BUSY_ERRNOS or "exclusively lock" in text:
        return PortBusyError(
            f"serial port {port} is in use: another station process holds it "
            "(close the other station, or pick another platform.port)"
        )
    if code in _MISSING_ERRNOS or "No such file" in text:
        return PortNotFoundError(
            f"serial port {port} does not exist (is the GRBL board plugged in? "
            "check platform.port)"
        )
    if code == errno.EACCES:
        return PortError(f"no permission to open {port} (join the 'dialout' group): {text}")
    return PortError(f"could not open serial port {port}: {text}")
