"""Branch-shaped clusters of the cloud that the skeleton never reached, near the tree
(docs/pipeline-skeleton.md, "Branches the skeleton did not reach").

A primary seen end-on from one camera and behind the trunk from the other has its base
stretch hidden: what is seen of it starts 25-50 cm out from the trunk, beyond every
bridge, and growth never reaches it (hard tree 464: a 0.82 m primary missed, the tree
OK). Its laterals and pieces make elongated clusters within reach of the tree, not
apart from it. Such a cluster means the skeleton may lack a branch and its cut; on the
hard sets it was more often a neighbour's branch reaching in, which the operator tells
at a glance, so the verdict names both. Posts and ball stands (near vertical) and wires
(near horizontal) are not counted.

A smaller or farther piece counts when its line points back at the trunk: a primary
begins on the trunk, a neighbour's branch points at its own trunk, a metre or more away.
Hard tree 510 (a new set): a 0.72 m primary whose base was hidden for 22 cm from both
views (behind another primary) was seen only as pieces of 35-67 points 25-40 cm from
the skeleton (a thin branch's sparse points part at every small gap); no piece met the
rule above and the tree was OK with that primary and its cut missing. The 10 cm piece's
line passes 2.4 cm from the trunk. Pure.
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
    aim_miss: float | None = None  # m its line passes from the trunk (an aimed piece)


def _aim_miss(piece: np.ndarray, axis: np.ndarray, length: float, trunk: np.ndarray,
              reach: float) -> float | None:
    """How far the piece's line passes from the nearest trunk node beyond the piece (the
    line extended from its end, not within it), or None when none is within `reach`."""
    if len(trunk) == 0:
        return None
    rel = trunk - piece.mean(axis=0)
    along = rel @ axis
    miss = np.linalg.norm(rel - np.outer(along, axis), axis=1)
    ahead = np.abs(along) > 0.5 * length  # the trunk lies past the piece's near end
    if not ahead.any():
        return None
    k = int(np.argmin(np.where(ahead, miss, np.inf)))
    return float(miss[k]) if miss[k] <= reach else None


def unreached_branches(points: np.ndarray, distance: np.ndarray, search_radius: float,
                       spacing: float, apart_distance: float, cfg: AnalysisConfig,
                       trunk: np.ndarray | None = None,
                       trunk_radius: float = float("nan")) -> tuple[UnreachedBranch, ...]:
    """The elongated clusters of the points farther than `search_radius` from the
    skeleton (`distance`, per point) that come within `apart_distance` of it, longest
    first; then (with `trunk`, the trunk's nodes, and its radius) the smaller pieces
    within unreached_aimed_max_distance whose line points back at the trunk.
    `spacing`: the cloud's point spacing (clusters link as the gap bridging's)."""
    aimed = trunk is not None and cfg.unreached_aimed_min_points > 0
    smallest = min((n for n in (cfg.unreached_branch_min_points,
                                cfg.unreached_aimed_min_points if aimed else 0) if n > 0),
                   default=0)
    far = np.flatnonzero(np.asarray(distance) > search_radius)
    if smallest == 0 or len(far) < smallest:
        return ()
    sub = np.asarray(points, dtype=float)[far]
    labels = linked_clusters(sub, max(CLUSTER_LINK_SPACINGS * spacing, 0.005))
    counts = np.bincount(labels)
    radius = trunk_radius if np.isfinite(trunk_radius) and trunk_radius > 0 else 0.0
    reach = cfg.unreached_aimed_miss_radii * radius + cfg.unreached_aimed_miss_margin
    found: list[UnreachedBranch] = []
    for label in np.flatnonzero(counts >= smallest):
        rows = np.flatnonzero(labels == label)
        gap = float(np.asarray(distance)[far[rows]].min())
        axis, elongation = principal_axis(sub[rows])
        length = float(np.ptp(sub[rows] @ axis))
        rise = math.asin(min(1.0, abs(float(axis[2]))))
        if not cfg.unreached_branch_min_rise_rad <= rise <= cfg.unreached_branch_max_rise_rad:
            continue
        if (cfg.unreached_branch_min_points > 0
                and len(rows) >= cfg.unreached_branch_min_points and gap <= apart_distance
                and elongation >= cfg.unreached_branch_min_elongation
                and length >= cfg.unreached_branch_min_length):
            found.append(UnreachedBranch(len(rows), length, gap, rise))
        elif (aimed and len(rows) >= cfg.unreached_aimed_min_points
              and gap <= cfg.unreached_aimed_max_distance
              and elongation >= cfg.unreached_aimed_min_elongation
              and length >= cfg.unreached_aimed_min_length):
            miss = _aim_miss(sub[rows], axis, length, np.asarray(trunk, float).reshape(-1, 3),
                             reach)
            if miss is not None:
                found.append(UnreachedBranch(len(rows), length, gap, rise, miss))
    # The aimed pieces first: they are the likelier missing primaries.
    return tuple(sorted(found, key=lambda b: (b.aim_miss is None, -b.length)))
