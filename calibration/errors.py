"""Typed exceptions of the calibration package. Only the CLI turns them into messages."""

from __future__ import annotations


class CalibrationError(Exception):
    """A calibration cannot be computed, read or stored; the message says which and why.

    Its own root (not a station error): calibration sits below the station layer. The CLI
    treats it as bad input, as it does a StationError.
    """
