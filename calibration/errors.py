"""Typed exceptions of the calibration package. Only the CLI turns them into messages."""

from __future__ import annotations

from station.errors import StationError


class CalibrationError(StationError):
    """A calibration cannot be computed, read or stored; the message says which and why."""
