"""Typed exceptions of the cleaning and registration stages.

All derive from RegistrationStageError (a ValueError: the input cannot give a result),
so the controller can report one clear line for any of them. A registration that finds
too few balls is not an error: it falls back to the platform's rotation and says so.
"""

from __future__ import annotations

from pipeline.errors import PipelineError


class RegistrationStageError(PipelineError):
    """Base class: the cleaning / registration stages could not give a result."""


class InvalidPointsError(RegistrationStageError):
    """Points are not an (N, 3) array of finite numbers, or a companion array mismatches."""


class TooFewPointsError(RegistrationStageError):
    """A view has too few points for the requested operation."""
