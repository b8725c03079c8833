"""Skeleton side chains grown into clusters of dead leaves, not wood.

A dormant jujube keeps some dead leaves on its laterals (docs/simulator.md, "dead leaves
left on"), and a cluster of leaves in front of a branch hides it from a camera. Space
colonization grows into such a cluster as into wood: from the branch beside it a short
side chain forks into a broom of twigs, and where the cluster lies at a primary's end the
primary's path runs on into it (a longer primary moves its cut outward). What tells the
cluster from wood is the shape of the whole side chain, not one node (single nodes at
forks and thin twigs under sensor noise measure like leaves):

- it is short: every node within `leaf_cluster_max_extent` of the fork it leaves;
- it is a side chain (the branch it leaves goes on farther than it), or the branch's
  own end at least `leaf_cluster_end_min_hold` out from the main axis: a short branch's
  forked end (a young tree's primary and its lateral, whose points scatter too) stays;
- it branches: at least `leaf_cluster_min_tips` tips (a twig's or a lateral's tip is one);
- it does not fork off the tree's main axis (the trunk, a leader: the longest path from
  the root), where the leaves' branchlets do not grow and the bases of several branches
  meet (their points scatter in 3-D too);
- its points spread in 3-D: the cloud points nearest to its nodes have a covariance whose
  smallest eigenvalue is at least `leaf_cluster_min_scatter` of the largest. Blades at
  every angle fill a ball; a branch's points lie along a line (ratio about 0.01, 0.1 at
  the 90th percentile on the hard set's Kinect clouds).

Such a chain is removed with its subtree; a fork's short single-tip children are also
tried together (a cluster entered by several chains from one node). Chains are tried from
the root outward, so a whole cluster goes as one piece. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.skeleton_analysis import (
    AnalysisConfig,
    subtree_reach,
    topological_order,
    trunk_nodes,
)
from pipeline.skeleton_errors import NoTrunkError
from pipeline.space_colonization import Skeleton, child_lists

MIN_POINTS = 10  # fewer points near a chain: its scatter is not measured, it stays


@dataclass(frozen=True)
class LeafCut:
    skeleton: Skeleton  # without the removed chains (nodes re-indexed, parents first kept)
    removed_nodes: int
    removed_chains: int
    removed_length: float  # m, summed edge length removed
    new_index: np.ndarray | None = None  # old node -> new node (-1: removed); None: unchanged

    def reindex(self, old: tuple[int, ...]) -> tuple[int, ...]:
        """Node indices of the skeleton before the cut in the one after it (removed
        nodes dropped)."""
        if self.new_index is None:
            return old
        return tuple(int(self.new_index[v]) for v in old if self.new_index[v] >= 0)


def _short_subtree(nodes: np.ndarray, children: list[list[int]], start: int,
                   centre: np.ndarray, reach: float) -> list[int] | None:
    """The subtree of `start`, or None as soon as one of its nodes lies beyond `reach`
    of `centre` (so a long subtree costs only the walk to its first far node)."""
    out, stack = [], [start]
    while stack:
        v = stack.pop()
        if float(np.linalg.norm(nodes[v] - centre)) > reach:
            return None
        out.append(v)
        stack.extend(children[v])
    return out


def _main_axis(parent: np.ndarray, children: list[list[int]], reach: np.ndarray,
               outward: list[int]) -> list[int]:
    """The longest path from the root (trunk and leader of a central-leader tree; trunk and
    longest primary of an open-centre one): each step to the child with the longest way
    on (`reach`: the longest path from each node to a tip, m)."""
    path = [v for v in outward if parent[v] < 0][:1]
    while path and children[path[-1]]:
        path.append(max(children[path[-1]], key=lambda c: (reach[c], -c)))
    return path


def _scatter(points: np.ndarray) -> float:
    """Smallest over largest eigenvalue of the points' covariance."""
    ev = np.linalg.eigvalsh(np.cov((points - points.mean(axis=0)).T))
    return float(ev[0] / ev[2]) if ev[2] > 0.0 else 0.0


def cut_leaf_clusters(skeleton: Skeleton, points: np.ndarray, cfg: AnalysisConfig,
                      max_distance: float = np.inf) -> LeafCut:
    """The skeleton without side chains grown into leaf clusters (module docstring).
    `max_distance`: only cloud points this close to their nearest node (the search
    radius) describe it."""
    nodes, parent = skeleton.nodes, skeleton.parent
    reach = cfg.leaf_cluster_max_extent
    if reach <= 0 or skeleton.size < 3 or len(points) == 0:
        return LeafCut(skeleton, 0, 0, 0.0)
    children = child_lists(parent)
    forks = [v for v in range(skeleton.size) if len(children[v]) >= 2]
    if not forks:
        return LeafCut(skeleton, 0, 0, 0.0)
    distance, nearest = cKDTree(nodes).query(np.asarray(points, float).reshape(-1, 3))
    near = distance <= max_distance
    nearest, pts = np.asarray(nearest)[near], np.asarray(points, float).reshape(-1, 3)[near]
    order = np.argsort(nearest, kind="stable")
    starts = np.searchsorted(nearest[order], np.arange(skeleton.size + 1))
    removed = np.zeros(skeleton.size, dtype=bool)
    chains = 0
    outward = topological_order(parent, children)
    is_fork = np.zeros(skeleton.size, dtype=bool)
    is_fork[forks] = True
    try:  # leaves hang from laterals' branchlets: what forks off the main axis is wood
        is_fork[list(trunk_nodes(skeleton, cfg))] = False
    except NoTrunkError:
        return LeafCut(skeleton, 0, 0, 0.0)  # the analysis says why
    way_on = subtree_reach(skeleton, children)
    axis = _main_axis(parent, children, way_on, outward)
    is_fork[axis] = False
    edge = np.linalg.norm(nodes - nodes[np.maximum(parent, 0)], axis=1)
    way_on = way_on + edge
    held = np.zeros(skeleton.size)  # skeleton length from the main axis out to each node
    on_axis = np.zeros(skeleton.size, dtype=bool)
    on_axis[axis] = True
    for v in outward:
        if parent[v] >= 0 and not on_axis[v]:
            held[v] = held[parent[v]] + edge[v]
    for f in (v for v in outward if is_fork[v]):
        if removed[f]:
            continue
        shorts = {c: _short_subtree(nodes, children, c, nodes[f], reach) for c in children[f]}
        # Each short child on its own, then the short single-tip children together (a
        # cluster entered by several chains from one fork).
        groups = [[c] for c, side in shorts.items() if side is not None
                  and sum(1 for v in side if not children[v]) >= cfg.leaf_cluster_min_tips]
        singles = [c for c, side in shorts.items() if side is not None and [c] not in groups]
        if len(singles) >= cfg.leaf_cluster_min_tips:
            groups.append(singles)
        for group in groups:
            side = [v for c in group for v in shorts[c] or []]
            tips = sum(1 for v in side if not children[v])
            if tips < cfg.leaf_cluster_min_tips or any(removed[side]):
                continue
            others = [k for k in children[f] if k not in group]
            if (not others or max(way_on[k] for k in others) <= max(way_on[group])) and \
                    held[f] < cfg.leaf_cluster_end_min_hold:
                continue  # a short branch's own forked end (a young tree's primary)
            idx = np.concatenate([order[starts[v]:starts[v + 1]] for v in side])
            if len(idx) < MIN_POINTS or _scatter(pts[idx]) < cfg.leaf_cluster_min_scatter:
                continue
            removed[side] = True
            chains += 1
    if not removed.any():
        return LeafCut(skeleton, 0, 0, 0.0)
    gone = np.flatnonzero(removed)
    length = float(np.linalg.norm(nodes[gone] - nodes[parent[gone]], axis=1).sum())
    cut, new_index = skeleton.without(removed)
    return LeafCut(cut, int(removed.sum()), chains, length, new_index)
