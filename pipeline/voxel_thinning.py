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
    # Column by column: a strided 1-D reduction is several times faster than axis=0.
    lo = np.array([pts[:, a].min() for a in range(3)])
    hi = np.array([pts[:, a].max() for a in range(3)])
    inv = 1.0 / voxel
    # The same operations as for the points (monotonic rounding): no cell reaches dims.
    dims = ((hi - lo) * inv).astype(np.int64) + 1
    if float(np.prod(dims.astype(float))) >= 2.0**62:
        raise InvalidPointsError(
            f"voxel {voxel} m is too small for a cloud {np.round(hi - lo, 3)} m across"
        )

    def cell(axis: int) -> np.ndarray:  # values are >= 0: truncation is the floor
        return ((pts[:, axis] - lo[axis]) * inv).astype(np.int64)

    key = cell(0)
    for axis in (1, 2):
        key *= dims[axis]
        key += cell(axis)
    return key


def _voxel_labels(key: np.ndarray) -> tuple[np.ndarray, int]:
    """(label of each point's voxel, number of voxels); labels number the voxels in the
    order of their first point, so a cloud sparser than the grid keeps its order. One
    sort; the rest is linear (bincount-friendly labels instead of sorted copies)."""
    n = key.size
    order = np.argsort(key)
    sorted_key = key[order]
    new = np.empty(n, dtype=bool)
    new[0] = True
    np.not_equal(sorted_key[1:], sorted_key[:-1], out=new[1:])
    del sorted_key
    starts = np.flatnonzero(new)
    del new
    first = np.minimum.reduceat(order, starts)  # each voxel's first input point
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first)] = np.arange(first.size)  # voxels by first appearance
    labels = np.empty(n, dtype=np.int64)
    labels[order] = np.repeat(rank, np.diff(np.append(starts, n)))
    return labels, int(first.size)


def voxel_labels(points: np.ndarray, voxel: float) -> tuple[np.ndarray, int]:
    """(the label of each point's voxel of edge `voxel`, the number of occupied voxels);
    voxels numbered in the order of their first point."""
    return _voxel_labels(_voxel_keys(as_points(points), voxel))


def voxel_centroids(points: np.ndarray, labels: np.ndarray, count: int) -> np.ndarray:
    """(count, 3) centroid of each voxel's points (labels from voxel_labels)."""
    pts = as_points(points)
    n = np.bincount(labels, minlength=count)
    return np.stack([np.bincount(labels, weights=pts[:, a], minlength=count) / n
                     for a in range(3)], axis=1)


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
    inverse, m = _voxel_labels(_voxel_keys(pts, voxel))
    counts = np.bincount(inverse, minlength=m)
    centroids = voxel_centroids(pts, inverse, m)
    mean_colors = None
    if colors is not None:
        c = np.asarray(colors)
        mean_colors = np.empty((m, 3), dtype=np.uint8)
        for ch in range(3):
            sums = np.bincount(inverse, weights=c[:, ch], minlength=m)
            mean_colors[:, ch] = np.rint(sums / counts).astype(np.uint8)
    return ThinnedCloud(centroids, mean_colors, counts, float(voxel))
