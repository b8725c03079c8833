"""Typed exceptions of the skeleton, analysis and model stages.

All derive from SkeletonStageError (a ValueError: the input cloud or skeleton cannot give
a result), so the controller can report one clear line for any of them.
"""

from __future__ import annotations

from pipeline.errors import PipelineError


class SkeletonStageError(PipelineError):
    """Base class: the skeleton / analysis / model stages could not give a result."""


class CloudTooSmallError(SkeletonStageError):
    """The cloud is empty or has too few points to grow a skeleton from."""


class InvalidCloudError(SkeletonStageError):
    """The cloud is not an (N, 3) array of finite numbers."""


class NoTrunkError(SkeletonStageError):
    """The skeleton has no edge to start a trunk from (a single node)."""


class RootRadiusError(SkeletonStageError):
    """The root radius could not be estimated from the lowest trunk slice."""
