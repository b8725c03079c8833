"""Typed exceptions of the station layer. Only the CLI turns them into messages."""

from __future__ import annotations

from fileio.errors import StorageError

__all__ = ["ConfigError", "InvalidTreeIdError", "SessionCorruptError", "SessionError",
           "StationError", "StorageError"]


class StationError(Exception):
    """Base class for expected station failures (bad input, damaged data...)."""


class ConfigError(StationError):
    """A configuration file, key or value is invalid."""


class InvalidTreeIdError(StationError):
    """A tree id that is not a positive integer."""


class SessionError(StationError):
    """A session directory cannot be created, read or resumed."""


class SessionCorruptError(SessionError):
    """A session fails validation; the message names the damaged file."""
