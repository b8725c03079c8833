"""Typed exceptions of the simulated devices and their scenes."""

from __future__ import annotations

from drivers.errors import DeviceError


class SceneError(DeviceError):
    """A simulated scene cannot be built or loaded (the message names the file or tree)."""


class TreeGenerationError(SceneError):
    """The procedural tree generator found no tree within its ranges for a tree id."""
