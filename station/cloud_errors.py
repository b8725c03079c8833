"""The error of a cloud file that cannot be used (kept apart so every reader shares it)."""

from __future__ import annotations

from station.errors import StationError


class CloudFileError(StationError):
    """A cloud file is missing, unreadable, damaged or holds no usable points."""
