"""Minimum-spacing thinning: the largest-first subset of a cloud in which no two points lie
closer than `spacing`, so a dense copy of a surface and the Kinect's own sampling of it
end up with about the same points.

A voxel grid alone cannot do that: its centroids of neighbouring voxels can lie a hair
apart across a shared face (a densified tree's 4 mm centroids: median nearest neighbour
2.6 mm against the Kinect's 5.3 mm), so a dense cloud keeps about 4x the points of the
native one. Dropping points closer than the spacing to a kept one removes those near
duplicates and leaves a cloud sparser than the spacing almost as it is.

The subset is the greedy one (each point in `rank` order kept unless a kept point lies
within `spacing`), computed in rounds without a Python loop over points: a point is kept
once no undecided neighbour ranks before it, and its neighbours are then dropped; this
is exactly the greedy result, whatever the order of the neighbour pairs.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from pipeline.local_surface import as_points
from pipeline.registration_errors import InvalidPointsError


def spaced_subset(points: np.ndarray, spacing: float,
                  rank: np.ndarray | None = None) -> np.ndarray:
    """Ascending indices of the greedy subset with no two points closer than `spacing`
    (metres; <= 0 keeps every point). `rank` orders the greedy choice (smaller first,
    ties by index); None means index order."""
    pts = as_points(points)
    n = pts.shape[0]
    if spacing <= 0.0 or n < 2:
        return np.arange(n)
    if rank is None:
        order = np.arange(n)
    else:
        if len(rank) != n:
            raise InvalidPointsError(f"rank has {len(rank)} entries but points has {n}")
        order = np.empty(n, dtype=np.int64)
        order[np.lexsort((np.arange(n), rank))] = np.arange(n)  # a strict total order
    pairs = cKDTree(pts).query_pairs(spacing, output_type="ndarray")
    first = order[pairs[:, 0]] < order[pairs[:, 1]]
    better = np.where(first, pairs[:, 0], pairs[:, 1])  # of each close pair, the one
    worse = np.where(first, pairs[:, 1], pairs[:, 0])  # chosen first, and the other
    state = np.zeros(n, dtype=np.int8)  # 0 undecided, 1 kept, -1 dropped
    while better.size:
        outranked = np.zeros(n, dtype=bool)
        outranked[worse] = True
        kept = (state == 0) & ~outranked
        state[kept] = 1
        state[worse[kept[better]]] = -1  # undecided: a worse point is never kept yet
        live = (state[better] == 0) & (state[worse] == 0)
        better, worse = better[live], worse[live]
    return np.flatnonzero(state >= 0)
