"""Typed exceptions raised by device drivers.

Every driver turns its library's and the operating system's failures into one of these
at its boundary, so the controller and the CLI deal with one family of errors.
"""

from __future__ import annotations


class DeviceError(Exception):
    """Base class: a device could not do what was asked."""


class DeviceTimeoutError(DeviceError):
    """A device did not answer within its bounded timeout."""


class PortError(DeviceError):
    """A serial port problem (not found, busy, vanished)."""


class PortNotFoundError(PortError):
    """The configured serial port does not exist."""


class PortBusyError(PortError):
    """The serial port is held by another process (exclusive lock)."""


class PortVanishedError(PortError):
    """The serial device disappeared while in use (cable pulled, board reset)."""


class PlatformError(DeviceError):
    """The rotating platform failed or answered something unexpected."""


class GrblError(PlatformError):
    """GRBL answered `error:N` to a command."""

    def __init__(self, code: int, meaning: str, command: str) -> None:
        self.code = code
        self.meaning = meaning
        self.command = command
        super().__init__(f"GRBL rejected {command!r} with error:{code} ({meaning})")


class GrblAlarm(PlatformError):
    """GRBL raised `ALARM:N`; motion is halted and G-code is locked."""

    def __init__(self, code: int, meaning: str) -> None:
        self.code = code
        self.meaning = meaning
        super().__init__(f"GRBL alarm ALARM:{code} ({meaning})")


class CameraError(DeviceError):
    """The depth camera failed."""


class CameraUnavailableError(CameraError):
    """No usable camera driver or device (library missing, no device attached)."""


def is_missing_device(exc: BaseException) -> bool:
    """A device that is not there (or held by another program) rather than one that
    failed while in use: the CLI answers these with its one missing-device exit code."""
    return isinstance(exc, (CameraUnavailableError, PortNotFoundError, PortBusyError))
