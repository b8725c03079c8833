"""The straight line through a set of points (least squares: their principal axis)."""

from __future__ import annotations

import numpy as np


def fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre, unit direction (of either sign) and RMS distance of the (N, 3) points from
    their fitted line."""
    centre = points.mean(axis=0)
    direction = np.linalg.svd(points - centre)[2][0]
    rel = points - centre
    off = rel - np.outer(rel @ direction, direction)
    return centre, direction, float(np.sqrt((off**2).sum(axis=1).mean()))


def line_distances(points: np.ndarray, centre: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Distance of each of the (N, 3) points from the line through `centre` along the unit
    `direction`."""
    rel = points - centre
    return np.linalg.norm(rel - np.outer(rel @ direction, direction), axis=1)
