"""Arc length along a polyline (skeleton paths, branches, the trunk), and distances to it."""

from __future__ import annotations

import numpy as np


def arc_lengths(polyline: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each vertex of an (N, 3) polyline, 0 at the first."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(polyline, axis=0), axis=1))])


def points_at(polyline: np.ndarray, arc: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """The points at arc lengths `s` along the polyline whose vertices' arcs are `arc`
    (arc_lengths), linearly between vertices: (len(s), 3), or (3,) for one `s`."""
    return np.stack([np.interp(s, arc, polyline[:, i]) for i in range(3)], axis=-1)


def polyline_length(polyline: np.ndarray) -> float:
    """Total length of an (N, 3) polyline."""
    return float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())


def polyline_distances(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each of the (P, 3) points to the nearest segment of an (N >= 2, 3)
    polyline."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    t = np.einsum("pkj,kj->pk", points[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("kj,kj->k", ab, ab), 1e-18)
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - foot, axis=2).min(axis=1)
