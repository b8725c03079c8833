"""Points the skeleton does not represent, to be grown again (issue 8: laterals).

Space colonization deletes every point within Rd of a new node. Where a lateral leaves
its primary, the primary's nodes delete its first Rd (6 cm) and pull the rest into
their own growth; a short lateral, or one whose points all fall into a refused child's
retirement, is then never grown, although its points are gone from the cloud. A
deleted point is unrepresented when it lies farther from the nearest skeleton edge than
that edge's branch radius (the median distance of the points nearest the edge's node)
plus revive_margin * D. Those in clusters of at least revive_min_points are returned:
the growth gives them back to the nodes within R, which grow toward them as forks.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from pipeline.skeleton_config import SkeletonConfig

CLUSTER_LINK_SPACINGS = 3.0  # points closer than this many spacings: one cluster
SAMPLES_PER_STEP = 4  # edge samples per D


def _edge_samples(nodes: np.ndarray, parent: np.ndarray,
                  step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along every edge (nodes included) and the node each belongs to."""
    child = np.flatnonzero(parent >= 0)
    pts, owner = [nodes], [np.arange(len(nodes))]
    if len(child):
        a, b = nodes[parent[child]], nodes[child]
        n = np.maximum((np.linalg.norm(b - a, axis=1) / step).astype(np.int64), 1)
        reps = np.repeat(np.arange(len(child)), n - 1)
        if len(reps):
            first = np.repeat(np.cumsum(n - 1) - (n - 1), n - 1)
            k = np.arange(len(reps)) - first + 1
            t = (k / n[reps])[:, None]
            pts.append(a[reps] + t * (b[reps] - a[reps]))
            owner.append(child[reps])
    return np.concatenate(pts), np.concatenate(owner)


def _group_median(values: np.ndarray, groups: np.ndarray, n_groups: int) -> np.ndarray:
    order = np.lexsort((values, groups))
    g, v = groups[order], values[order]
    start = np.searchsorted(g, np.arange(n_groups), side="left")
    stop = np.searchsorted(g, np.arange(n_groups), side="right")
    mid = (start + stop - 1) // 2
    out = np.full(n_groups, np.inf)
    has = stop > start
    out[has] = v[mid[has]]
    return out


def unrepresented_points(points: np.ndarray, candidates: np.ndarray, nodes: np.ndarray,
                         parent: np.ndarray, scales: np.ndarray, spacing: float,
                         config: SkeletonConfig) -> np.ndarray:
    """Indices of the `candidates` (bool mask) points the skeleton does not represent,
    in clusters of at least revive_min_points (module docstring). `scales` (M,)
    multiplies D per node. Sorted."""
    cfg = config
    if not candidates.any():
        return np.zeros(0, dtype=np.int64)
    samples, owner = _edge_samples(nodes, parent,
                                   cfg.step * float(scales.min()) / SAMPLES_PER_STEP)
    dist, near = cKDTree(samples).query(points)
    point_owner = owner[near]
    radius = _group_median(dist, point_owner, len(nodes))
    margin = cfg.revive_margin * cfg.step * scales[point_owner]
    far = candidates & (dist > radius[point_owner] + margin)
    idx = np.flatnonzero(far)
    if len(idx) < cfg.revive_min_points:
        return np.zeros(0, dtype=np.int64)
    pairs = cKDTree(points[idx]).query_pairs(max(CLUSTER_LINK_SPACINGS * spacing, 0.005),
                                             output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(idx), len(idx)))
    labels = connected_components(graph, directed=False)[1]
    big = np.bincount(labels) >= cfg.revive_min_points
    return idx[big[labels]]
