"""Hang a primary's far part back onto the primary where the path detoured into a lateral
(docs/pipeline-skeleton.md, "Detours").

Where a primary is hidden for a stretch, growth reaches its far part from a lateral that
leaves just before the hidden stretch, and the far part hangs off that lateral
(pipeline.path_detour finds the pattern: the path turns off its line while a side
subtree goes on along it). Here that side subtree is re-parented onto the path's node
where the path turned: the new edge spans the hidden stretch and is marked bridged, so
the primary is measured along its own line, and its cut stays flagged (gap_bridged).
Only parents change: node indices stay. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pipeline.path_detour import find_detour
from pipeline.polyline import arc_lengths
from pipeline.skeleton_analysis import AnalysisConfig, TreeStructure, subtree_reach
from pipeline.space_colonization import Skeleton


@dataclass(frozen=True)
class Rehung:
    skeleton: Skeleton
    moved: tuple[int, ...]  # first nodes of the side subtrees re-parented

    @property
    def spans(self) -> np.ndarray:
        """m, the length of each new (bridged) edge."""
        return self.skeleton.edge_lengths()[list(self.moved)]


def rehang_detours(skeleton: Skeleton, structure: TreeStructure,
                   cfg: AnalysisConfig) -> Rehung:
    """The skeleton with every primary's detour side subtree hung from the turn."""
    if not cfg.rehang_detours:
        return Rehung(skeleton, ())
    children = skeleton.children()
    reach = subtree_reach(skeleton, children)
    parent = skeleton.parent.copy()
    grown_bridged = (np.zeros(skeleton.size, dtype=bool) if skeleton.bridged is None
                     else skeleton.bridged)
    bridged = grown_bridged.copy()
    moved: list[int] = []
    for p in structure.pruning_points:
        branch = structure.branches[p.branch_id]
        d = find_detour(branch, p.distance_from_branch_start, skeleton.nodes, children,
                        reach, cfg)
        if (d is None or d.vertex == 0 or branch.nodes[d.vertex] == d.top
                or d.side < cfg.rehang_min_side):
            continue
        arc = arc_lengths(branch.polyline)
        first = int(np.searchsorted(arc, d.at - cfg.flag_detour_window))
        if grown_bridged[list(branch.nodes[first:branch.nodes.index(d.top) + 1])].any():
            # The grower bridged a hidden stretch there (from a window before the turn to
            # the side's top): the path's turn is that bridge's misalignment, not a
            # lateral taken (hard trees 106 and 177: the path was on the primary's far
            # part already, and the side a lateral of it).
            continue
        anchor = branch.nodes[d.vertex]  # an ancestor of d.top: no cycle is made
        parent[d.side_start] = anchor
        bridged[d.side_start] = True
        moved.append(d.side_start)
    if not moved:
        return Rehung(skeleton, ())
    return Rehung(replace(skeleton, parent=parent, bridged=bridged), tuple(moved))
