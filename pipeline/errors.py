"""The root of the pipeline's typed exceptions.

Every stage raises a subclass (registration_errors, skeleton_errors, the Kinect image
checks, reconstruction), so the station can turn any of them into one clear line.
"""

from __future__ import annotations


class PipelineError(ValueError):
    """The input cannot give a result; the message says why and, where it can, what to do."""


class ReconstructionError(PipelineError):
    """The views of a session cannot give a tree cloud (no depth, no tree in the box...)."""
