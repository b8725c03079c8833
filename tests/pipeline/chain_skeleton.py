"""Skeletons built chain by chain, nodes 4 cm apart as the skeleton stage grows them
(tests only)."""

from __future__ import annotations

import numpy as np

from pipeline.pruning_flags import flag_pruning_points
from pipeline.skeleton_analysis import analyse_skeleton
from pipeline.skeleton_fit import fit_points
from pipeline.space_colonization import Skeleton

R = 0.082
WIDE = ((-5.0, -5.0, -1.0), (5.0, 5.0, 5.0))


class ChainSkeleton:
    """Nodes and parents, grown from a root at the origin by straight chains."""

    def __init__(self) -> None:
        self.nodes, self.parent = [np.zeros(3)], [-1]

    def chain(self, start: int, end: np.ndarray) -> int:
        """A straight chain from node `start` to `end`; its last node."""
        a = self.nodes[start]
        n = max(2, int(np.ceil(np.linalg.norm(end - a) / 0.04)) + 1)
        for q in a + np.linspace(0.0, 1.0, n)[1:, None] * (end - a):
            self.parent.append(start)
            self.nodes.append(q)
            start = len(self.nodes) - 1
        return start

    def skeleton(self, trunk_radius: float = 0.03) -> Skeleton:
        return Skeleton(np.array(self.nodes), np.array(self.parent),
                        parameters={"trunk_radius": trunk_radius})


def flags_along_x(skel: Skeleton) -> tuple[tuple[str, ...], str]:
    """The flags and reasons, in words, of the pruning point farthest along +x (the
    primary a test built there), the skeleton's nodes as its cloud (2 mm noise)."""
    points = skel.nodes + np.random.default_rng(0).normal(0.0, 0.002, skel.nodes.shape)
    st = analyse_skeleton(skel)
    flagged = flag_pruning_points(st, skel, points, fit_points(skel, points, R), R, WIDE)
    point = max(flagged.pruning_points, key=lambda p: float(p.position[0]))
    return point.flags, " ".join(point.flag_reasons)
