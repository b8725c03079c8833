"""How the cloud's points sit around the skeleton: each point's nearest node, its distance
along and across that node's axis, and a measured radius per node. Shared by the
tree-likeness test and the pruning-point flags (pure)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.exact_stats import median
from pipeline.space_colonization import Skeleton

MIN_POINTS_PER_NODE = 6  # fewer points: the node's radius is not measured (NaN)


@dataclass(frozen=True, eq=False)
class SkeletonFit:
    nearest: np.ndarray  # (N,) nearest skeleton node of every cloud point
    distance: np.ndarray  # (N,) distance to that node, m
    radial: np.ndarray  # (N,) distance across the node's axis (its local tangent), m
    node_radius: np.ndarray  # (M,) median radial distance of the node's points, NaN if few
    node_points: np.ndarray  # (M,) points nearest to each node within max_distance
    node_tree: cKDTree
    near: np.ndarray  # (N,) bool: within max_distance of the nearest node


def node_tangents(skeleton: Skeleton) -> np.ndarray:
    """Unit tangent at every node: parent to first child (or the one edge it has)."""
    nodes, parent = skeleton.nodes, skeleton.parent
    n = skeleton.size
    first_child = np.full(n, -1, dtype=np.int64)
    kids = np.flatnonzero(parent >= 0)[::-1]  # reversed: the first child is written last
    first_child[parent[kids]] = kids
    ahead = np.where(first_child[:, None] >= 0, nodes[np.maximum(first_child, 0)], nodes)
    behind = np.where(parent[:, None] >= 0, nodes[np.maximum(parent, 0)], nodes)
    t = ahead - behind
    norm = np.linalg.norm(t, axis=1)
    t[norm < 1e-12] = (0.0, 0.0, 1.0)
    return t / np.maximum(norm, 1e-12)[:, None]


def fit_points(skeleton: Skeleton, points: np.ndarray,
               max_distance: float = np.inf) -> SkeletonFit:
    """Only points within `max_distance` of their node (the search radius: points the node
    could have reached) measure its radius; a neighbour's points would inflate it."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    tree = cKDTree(skeleton.nodes)
    distance, nearest = tree.query(pts)
    nearest = np.asarray(nearest, dtype=np.int64)
    tangent = node_tangents(skeleton)[nearest]
    offset = pts - skeleton.nodes[nearest]
    along = np.einsum("ij,ij->i", offset, tangent)
    radial = np.linalg.norm(offset - along[:, None] * tangent, axis=1)
    near = distance <= max_distance
    counts = np.bincount(nearest[near], minlength=skeleton.size)
    radius = np.full(skeleton.size, np.nan)
    order = np.argsort(nearest[near], kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)])
    sorted_radial = radial[near][order]
    for node in np.flatnonzero(counts >= MIN_POINTS_PER_NODE):
        radius[node] = median(sorted_radial[starts[node]:starts[node + 1]])  # np.median's
    return SkeletonFit(nearest, np.asarray(distance), radial, radius, counts, tree, near)
