"""Bridging occlusion gaps in space-colonization growth (issue 8).

Growth stops where a branch is hidden (behind another branch, a missed patch): the
points beyond lie farther than R from every node and are never reached. When growth
ends, the unreached points are split into clusters (connected at a few point spacings).
A cluster is joined to a skeleton node when
- the jump from the node to the cluster's nearest point is at most the bridged gap plus
  Rd (the node's deletion already consumed up to Rd of the branch ahead of it),
- the jump continues the way the node was growing (a leaf: within the bridge angle of
  its incoming edge, or twice that when the cluster runs along the jump), and
- the cluster, where it is elongated, runs along the jump (within the bridge angle);
  from a node inside a branch (a lateral hidden at its base) the cluster must be
  elongated and point back at the node.
A cluster just out of reach (within R + D/2: a hole of a few centimetres, at a junction
where no direction is defined) is joined without the direction tests. A cluster that is
a branch as a whole joins a node its axis, extended back, runs into (the entry may sit in
leaves that hide the stretch, where the points around it make no line).
The bridge is a straight chain of nodes at most D apart ending at the cluster's entry;
growth then resumes from the entry. Bridge nodes are flagged so that the analysis can
say which parts of a branch were not seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.point_clusters import linked_clusters
from pipeline.skeleton_config import SkeletonConfig
from pipeline.skeleton_refine import section_centre

CLUSTER_LINK_SPACINGS = 3.0  # unreached points closer than this many spacings: one cluster
ELONGATED = 4.0  # a cluster is elongated when its first PCA variance is this times the second
ELONGATED_WEAK = 2.0  # enough to trust the cluster's direction for a wider turn from a leaf
AXIS_WINDOW_STEPS = 3.0  # the cluster's direction is taken within this many D of the entry
CANDIDATE_NODES = 8  # nearest nodes considered per cluster point
SHORT_JUMP_STEPS = 0.5  # a jump within R + this many D needs no direction agreement
LINE_MIN_POINTS = 50  # a cluster's whole axis is trusted from this many points


@dataclass(frozen=True)
class Bridge:
    node: int  # skeleton node the bridge starts from
    chain: np.ndarray  # (K, 3) new nodes, the last one at the cluster's entry
    cluster_points: int


def principal_axis(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit first principal axis and how elongated the points are along it (first over
    second principal variance)."""
    if len(points) < 3:
        return np.zeros(3), 0.0
    centred = points - points.mean(axis=0)
    evals, evecs = np.linalg.eigh(centred.T @ centred / len(points))
    return evecs[:, 2], float(evals[2] / max(evals[1], 1e-12))


def _cluster_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Centre and axis of a cluster that is a branch as a whole (elongated), else None."""
    axis, ratio = principal_axis(points)
    return (points.mean(axis=0), axis) if ratio > ELONGATED else None


def _continues(line: tuple[np.ndarray, np.ndarray], node: np.ndarray, tangent: np.ndarray,
               u: np.ndarray, cos_max: float, reach: float) -> bool:
    """The cluster's whole axis, extended back, passes within `reach` of the node, and
    both the jump and the node's own direction run along it: the hidden stretch of one
    branch. Its entry can sit in a leaf cluster that hides the stretch (the simulated
    gap's two clusters, 10 cm in front of the branch toward each camera, joined to the
    far part), where the points around the entry are no line at all (hard tree 30: 54 cm
    of a primary beyond the hole were never grown)."""
    centre, axis = line
    rel = node - centre
    off = float(np.linalg.norm(rel - (rel @ axis) * axis))
    return (off <= reach and abs(float(axis @ u)) >= cos_max
            and abs(float(axis @ tangent)) >= cos_max)


def _joined(entry_row: int, node: int, sub: np.ndarray, members: np.ndarray,
            nodes: np.ndarray, tangents: np.ndarray, is_leaf: np.ndarray,
            scales: np.ndarray, whole: tuple[np.ndarray, np.ndarray] | None,
            cfg: SkeletonConfig) -> float | None:
    """The jump's length when the cluster may be joined to `node` at that entry point
    (module docstring), else None."""
    cos_max = math.cos(cfg.bridge_max_angle_rad)
    cos_wide = math.cos(min(2.0 * cfg.bridge_max_angle_rad, math.pi / 2))
    jump_vec = sub[entry_row] - nodes[node]
    jump = float(np.linalg.norm(jump_vec))
    if jump < 1e-9:
        return None
    u = jump_vec / jump
    if jump <= (cfg.search_radius + SHORT_JUMP_STEPS * cfg.step) * scales[node]:
        return jump  # a small hole: whatever lies just beyond reach continues the tree
    if whole is not None and _continues(whole, nodes[node], tangents[node], u, cos_max,
                                        cfg.search_radius * scales[node]):
        return jump  # the branch beyond the gap, extended back, runs into the node
    near_entry = members[np.linalg.norm(sub[members] - sub[entry_row], axis=1)
                         < AXIS_WINDOW_STEPS * cfg.step * scales[node]]
    axis, ratio = principal_axis(sub[near_entry])
    elongated = ratio > ELONGATED
    along = abs(float(axis @ u)) >= cos_max
    if is_leaf[node]:
        turn = float(tangents[node] @ u)
        # Straight on; or a cluster running along the jump, within twice the angle (a
        # leaf's last edges swing where growth ran out of points).
        if (turn >= cos_max and (along or not elongated)) or \
                (ratio > ELONGATED_WEAK and along and turn >= cos_wide):
            return jump
        return None
    return jump if elongated and along else None


def find_bridges(points: np.ndarray, unreached: np.ndarray, nodes: np.ndarray,
                 tangents: np.ndarray, is_leaf: np.ndarray, scales: np.ndarray,
                 spacing: float, config: SkeletonConfig) -> list[Bridge]:
    """One bridge per cluster of `unreached` point indices that may be joined (module
    docstring), in cluster order; `scales` (M,) multiplies the lengths per node.
    Deterministic."""
    cfg = config
    min_pts = cfg.bridge_min_points
    if len(unreached) < min_pts or cfg.bridge_max_gap <= 0:
        return []
    sub = points[unreached]
    labels = linked_clusters(sub, max(CLUSTER_LINK_SPACINGS * spacing, 0.005))
    max_jump = (cfg.bridge_max_gap + cfg.deletion_radius) * scales
    node_tree = cKDTree(nodes)
    k = min(CANDIDATE_NODES, len(nodes))
    dist, idx = node_tree.query(sub, k=k, distance_upper_bound=float(max_jump.max()))
    dist, idx = dist.reshape(len(sub), k), idx.reshape(len(sub), k)
    finite = np.isfinite(dist)
    finite[finite] = dist[finite] <= max_jump[idx[finite]]
    dist[~finite] = np.inf
    bridges: list[Bridge] = []
    counts = np.bincount(labels)
    for label in np.flatnonzero(counts >= min_pts):
        members = np.flatnonzero(labels == label)
        d, n = dist[members], idx[members]
        ok = np.isfinite(d)
        if not ok.any():
            continue
        best: tuple[float, int, int] | None = None  # (jump, node, entry member)
        whole = _cluster_line(sub[members]) if len(members) >= LINE_MIN_POINTS else None
        for node in np.unique(n[ok]).tolist():
            rows, cols = np.nonzero(n == node)
            j = int(np.argmin(d[rows, cols]))
            entry_row = int(members[rows[j]])
            jump = _joined(entry_row, node, sub, members, nodes, tangents, is_leaf, scales,
                           whole, cfg)
            if jump is None:
                continue
            if best is None or (jump, node) < best[:2]:
                best = (jump, node, entry_row)
        if best is None:
            continue
        jump, node, entry_row = best
        step = cfg.step * scales[node]
        entry_pts = sub[members[np.linalg.norm(sub[members] - sub[entry_row], axis=1)
                                < 0.5 * step]]
        # On the axis where the cluster's section allows a circle fit (the recentring
        # of growth), else the middle of the points around the entry.
        entry = entry_pts.mean(axis=0)
        ball = unreached[members[np.linalg.norm(sub[members] - entry, axis=1)
                                 < cfg.deletion_radius * scales[node]]]
        direction = entry - nodes[node]
        direction /= max(float(np.linalg.norm(direction)), 1e-12)
        entry = section_centre(entry + 0.5 * step * direction, direction, ball, points,
                               cfg, float(scales[node])) - 0.5 * step * direction
        gap = float(np.linalg.norm(entry - nodes[node]))
        steps = max(1, math.ceil(gap / step))
        t = np.arange(1, steps + 1)[:, None] / steps
        bridges.append(Bridge(node, nodes[node] + t * (entry - nodes[node]), len(members)))
    return bridges


def apart_points(points: np.ndarray, unreached: np.ndarray, nodes: np.ndarray,
                 scales: np.ndarray, spacing: float, config: SkeletonConfig) -> int:
    """How many of the `unreached` point indices lie in clusters (the bridging's own)
    with no point within reach of a node: `apart_distance`, or the longest bridge jump
    (bridge_max_gap + Rd, times the node's scale) where that is longer. Such a cluster
    is no hidden part of this tree the growth or a bridge could have joined, nor what
    the far-end flag looks for beyond a tip, but something apart from it (a neighbour's
    crown, a post, weeds). The clusters within reach that were not joined may be this
    tree's own missed parts. Deterministic."""
    if len(unreached) == 0 or len(nodes) == 0:
        return 0
    sub = points[unreached]
    labels = linked_clusters(sub, max(CLUSTER_LINK_SPACINGS * spacing, 0.005))
    jump = (config.bridge_max_gap + config.deletion_radius) * np.asarray(scales, float)
    reach = np.maximum(config.apart_distance, jump)
    dist, idx = cKDTree(nodes).query(sub, distance_upper_bound=float(reach.max()))
    within = np.isfinite(dist)
    within[within] = dist[within] <= reach[idx[within]]
    near_cluster = np.zeros(int(labels.max()) + 1, dtype=bool)
    near_cluster[labels[within]] = True
    return int(np.count_nonzero(~near_cluster[labels]))
