"""Branch-shaped clusters of the cloud that the skeleton never reached, near the tree
(docs/pipeline-skeleton.md, "Branches the skeleton did not reach").

A primary seen end-on from one camera and behind the trunk from the other has its base
stretch hidden: what is seen of it starts 25-50 cm out from the trunk, beyond every
bridge, and growth never reaches it (hard tree 464: a 0.82 m primary missed, the tree
OK). Its laterals and pieces make elongated clusters within reach of the tree, not
apart from it. Such a cluster means the skeleton may lack a branch and its cut; on the
hard sets it was more often a neighbour's branch reaching in, which the operator tells
at a glance, so the verdict names both. Posts and ball stands (near vertical) and wires
(near horizontal) are not counted. Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.gap_bridging import CLUSTER_LINK_SPACINGS, principal_axis
from pipeline.point_clusters import linked_clusters
from pipeline.skeleton_analysis import AnalysisConfig


@dataclass(frozen=True)
class UnreachedBranch:
    points: int
    length: float  # m along its principal axis
    distance: float  # m from its nearest point to the skeleton
    rise_rad: float  # its axis above the horizontal


def unreached_branches(points: np.ndarray, distance: np.ndarray, search_radius: float,
                       spacing: float, apart_distance: float,
                       cfg: AnalysisConfig) -> tuple[UnreachedBranch, ...]:
    """The elongated clusters of the points farther than `search_radius` from the
    skeleton (`distance`, per point) that come within `apart_distance` of it, longest
    first. `spacing`: the cloud's point spacing (clusters link as the gap bridging's)."""
    if cfg.unreached_branch_min_points <= 0:
        return ()
    far = np.flatnonzero(np.asarray(distance) > search_radius)
    if len(far) < cfg.unreached_branch_min_points:
        return ()
    sub = np.asarray(points, dtype=float)[far]
    labels = linked_clusters(sub, max(CLUSTER_LINK_SPACINGS * spacing, 0.005))
    counts = np.bincount(labels)
    found: list[UnreachedBranch] = []
    for label in np.flatnonzero(counts >= cfg.unreached_branch_min_points):
        rows = np.flatnonzero(labels == label)
        gap = float(np.asarray(distance)[far[rows]].min())
        if gap > apart_distance:
            continue  # apart from the tree: a neighbour, clutter
        axis, elongation = principal_axis(sub[rows])
        if elongation < cfg.unreached_branch_min_elongation:
            continue
        length = float(np.ptp(sub[rows] @ axis))
        rise = math.asin(min(1.0, abs(float(axis[2]))))
        if (length >= cfg.unreached_branch_min_length
                and cfg.unreached_branch_min_rise_rad <= rise <= cfg.unreached_branch_max_rise_rad):
            found.append(UnreachedBranch(len(rows), length, gap, rise))
    return tuple(sorted(found, key=lambda b: -b.length))
