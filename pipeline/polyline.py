"""Arc length along a polyline (skeleton paths, branches, the trunk)."""

from __future__ import annotations

import numpy as np


def arc_lengths(polyline: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each vertex of an (N, 3) polyline, 0 at the first."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))])


def polyline_length(polyline: np.ndarray) -> float:
    """Total length of an (N, 3) polyline."""
    return float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
