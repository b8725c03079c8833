"""Early voxel thinning: one point per occupied voxel, its centroid, with the voxel's mean
colour, so every later step (outlier removal, skeleton, models) costs the same whatever
the scanner's density.

A skeleton needs a few millimetres of resolution; a dense cloud (a TLS scan, a densified
Kinect cloud) adds points, not geometry. Averaging inside a voxel also averages sensor
noise, which is why the skeleton's measures stay the same or improve (benchmarks/density.py).
Linear in the points apart from one 1-D integer sort; no neighbour search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.local_surface import as_points
from pipeline.registration_errors import InvalidPointsError


@dataclass(frozen=True)
class ThinnedCloud:
    points: np.ndarray  # (M, 3) float64 voxel centroids
    colors: np.ndarray | None  # (M, 3) uint8 mean colour per voxel, or None
    counts: np.ndarray  # (M,) input points in each voxel
    voxel: float  # voxel edge used, metres (0: nothing thinned)


def _voxel_keys(pts: np.ndarray, voxel: float) -> np.ndarray:
    """One int64 key per point naming its voxel, built column by column (no (N, 3) int
    array: memory stays one int64 per point)."""
    lo = pts.min(axis=0)
    hi = pts.max(axis=0)
    dims = np.floor((hi - lo) / voxel).astype(np.int64) + 1
    if float(np.prod(dims.astype(float))) >= 2.0**62:
        raise InvalidPointsError(
            f"voxel {voxel} m is too small for a cloud {np.round(hi - lo, 3)} m across"
        )
    key = np.floor((pts[:, 0] - lo[0]) / voxel).astype(np.int64)
    for axis in (1, 2):
        key *= dims[axis]
        key += np.floor((pts[:, axis] - lo[axis]) / voxel).astype(np.int64)
    return key


def thin_to_voxels(points: np.ndarray, colors: np.ndarray | None,
                   voxel: float) -> ThinnedCloud:
    """Centroid and mean colour of each occupied voxel of edge `voxel` (metres).

    voxel <= 0 returns the cloud as it is. Voxels come in the order of their first
    input point."""
    pts = as_points(points)
    n = pts.shape[0]
    if colors is not None and len(colors) != n:
        raise InvalidPointsError(f"colors has {len(colors)} rows but points has {n}")
    if voxel <= 0.0 or n == 0:
        cols = None if colors is None else np.asarray(colors, dtype=np.uint8)
        return ThinnedCloud(pts, cols, np.ones(n, dtype=np.int64), 0.0)
    key = _voxel_keys(pts, voxel)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    del key
    starts = np.flatnonzero(np.r_[True, sorted_key[1:] != sorted_key[:-1]])
    del sorted_key
    counts = np.diff(np.r_[starts, n])
    # Voxels in the order of their first input point (the stable sort puts it first):
    # a cloud sparser than the grid comes back unchanged, order included.
    by_first = np.argsort(order[starts], kind="stable")
    centroids = np.empty((starts.size, 3))
    for axis in range(3):
        centroids[:, axis] = (np.add.reduceat(pts[order, axis], starts) / counts)[by_first]
    mean_colors = None
    if colors is not None:
        c = np.asarray(colors)
        mean_colors = np.empty((starts.size, 3), dtype=np.uint8)
        for ch in range(3):
            sums = np.add.reduceat(c[order, ch].astype(np.int64), starts)
            mean_colors[:, ch] = np.rint(sums / counts)[by_first].astype(np.uint8)
    return ThinnedCloud(centroids, mean_colors, counts[by_first], float(voxel))
