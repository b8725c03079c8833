"""The root of the geometry package's typed exceptions."""

from __future__ import annotations


class GeometryError(ValueError):
    """An input to the camera model or frame geometry is malformed; the message says how."""
