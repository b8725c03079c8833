"""The trunk's points in a low slice of the cloud (root and trunk-radius measurement).

The lowest slice can hold more than the trunk: the foot of a target-ball stand, a stray
low twig, weeds, a trellis post. A post is often the largest object there (10 cm wide
against a young tree's 3 cm trunk), and its 1.8 m of points can outweigh a young crown,
so neither the largest cluster nor the one under the cloud's median will do. Among the
clusters holding at least MIN_SHARE of the largest one's points:
- in the station frame the tree stands on the platform axis, its trunk base near
  (0, 0, 0) (contracts.md): the candidate nearest the axis, if one lies within
  AXIS_PRIOR of it;
- otherwise (a cloud from elsewhere) the one that branches out: the most points above
  the slice in a ring around it, outside its own column (a post goes straight up; a
  tree's crown spreads).
"""

from __future__ import annotations

import numpy as np

AXIS_PRIOR = 0.25  # m: a candidate this close to the platform axis is the tree's trunk
MIN_SHARE = 0.1  # a trunk cluster holds at least this share of the largest one's points
SLICE_SAMPLE = 1500  # slice points clustered at most (fixed stride: bounds the pair count)
CROWN_SAMPLE = 5000  # points above the slice looked at (fixed stride)
# The ring around a candidate of plan extent e: from 1.5 e + 2 cm (outside its column)
# to 3 e + 0.5 m (a young tree's crown, a big tree's limbs).
RING_INNER, RING_MARGIN, RING_OUTER, RING_REACH = 1.5, 0.02, 3.0, 0.5


ROW_BLOCK = 128  # frontier rows compared at once: (128, n, 3) float64 temporaries


def _labels(points: np.ndarray, link: float) -> np.ndarray:
    """Connected components of the points at most `link` apart, labelled in the order of
    their lowest point index: scipy's connected_components of cKDTree.query_pairs, label
    for label. A breadth-first search from each component's lowest unlabelled point that
    measures only frontier-to-unlabelled distances: a dense slice (a 200 k-point tree:
    1399 points, 978 k of 978 k pairs within the link) is one component found in two or
    three steps, so the pairs once labelled are never looked at (the whole boolean matrix
    cost n^2 distances and an n x n `any`). Squared distances summed as cKDTree sums them,
    x, y then z, so the links are the same."""
    n = len(points)
    r2 = link * link
    labels = np.full(n, -1, dtype=np.int32)
    rest = np.arange(n)  # the unlabelled points, ascending
    label = 0
    while rest.size:
        frontier, rest = rest[:1], rest[1:]
        labels[frontier] = label
        while frontier.size and rest.size:
            others = points[rest]
            hit = np.zeros(rest.size, dtype=bool)
            for lo in range(0, frontier.size, ROW_BLOCK):
                d = points[frontier[lo:lo + ROW_BLOCK], None, :] - others[None, :, :]
                d *= d
                hit |= (d[..., 0] + d[..., 1] + d[..., 2] <= r2).any(axis=0)
            frontier, rest = rest[hit], rest[~hit]
            labels[frontier] = label
        label += 1
    return labels


def trunk_slice(points: np.ndarray, z_lo: float, z_hi: float, link: float) -> np.ndarray:
    """The trunk's points among those with z_lo <= z <= z_hi (module docstring); a
    stride subsample of at most SLICE_SAMPLE points. Empty if the slice is."""
    sl = points[(points[:, 2] >= z_lo) & (points[:, 2] <= z_hi)]
    sl = sl[::max(1, len(sl) // SLICE_SAMPLE)]
    if len(sl) < 2:
        return sl
    labels = _labels(sl, link)
    counts = np.bincount(labels)
    candidates = np.flatnonzero(counts >= MIN_SHARE * counts.max())
    if len(candidates) == 1:
        return sl[labels == candidates[0]]
    centres = np.array([sl[labels == c, :2].mean(axis=0) for c in candidates])
    off_axis = np.linalg.norm(centres, axis=1)
    if off_axis.min() <= AXIS_PRIOR:
        return sl[labels == candidates[int(np.argmin(off_axis))]]
    above = points[points[:, 2] > z_hi]
    above = above[::max(1, len(above) // CROWN_SAMPLE), :2]
    spread = []
    for c in candidates:
        xy = sl[labels == c, :2]
        centre = xy.mean(axis=0)
        extent = float(np.max(np.linalg.norm(xy - centre, axis=1)))
        d = np.linalg.norm(above - centre, axis=1)
        inner, outer = RING_INNER * extent + RING_MARGIN, RING_OUTER * extent + RING_REACH
        spread.append(int(np.count_nonzero((d > inner) & (d <= outer))))
    best = candidates[int(np.argmax(spread))]  # ties: the first, the larger label order
    return sl[labels == best]
