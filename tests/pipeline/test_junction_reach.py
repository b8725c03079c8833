"""A crowded junction: the trunk's nodes above the first primary's fork are pulled
sideways, the trunk walk stops there, and the real top (where two more primaries part)
lies 24 cm up the pulled chain (hard tree 30: 21.6 cm; its top primary took in 19 cm of
trunk, an unflagged cut 8.2 cm off). `junction_reach` = 0.25 m carries the trunk there."""

from __future__ import annotations

import numpy as np

from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton
from pipeline.space_colonization import Skeleton
from tests.pipeline.synthetic_tree import direction

STEP = 0.04


def _junction_tree() -> tuple[Skeleton, int]:
    """Trunk to 0.36 m, a primary there; the trunk's chain goes on pulled 3-4 cm toward
    +x and back onto the axis at a fork 0.24 m (path) above, where two primaries part.
    Returns the skeleton and that fork's node."""
    nodes: list[np.ndarray] = [np.zeros(3)]
    parent = [-1]

    def chain(start: int, points: list[np.ndarray]) -> list[int]:
        out, cur = [], start
        for p in points:
            nodes.append(np.asarray(p, float))
            parent.append(cur)
            cur = len(nodes) - 1
            out.append(cur)
        return out

    def line(start: int, d: np.ndarray, length: float) -> list[int]:
        base = nodes[start]
        return chain(start, [base + (i + 1) * STEP * d for i in range(round(length / STEP))])

    trunk = line(0, np.array([0.0, 0.0, 1.0]), 0.36)
    top = trunk[-1]
    line(top, direction(180, 40), 0.9)
    z = float(nodes[top][2])
    pulled = chain(top, [np.array([0.035, 0.0, z + 0.03]), np.array([0.04, 0.0, z + 0.065]),
                         np.array([0.04, 0.0, z + 0.11]), np.array([0.03, 0.0, z + 0.15]),
                         np.array([0.015, 0.0, z + 0.19]), np.array([0.0, 0.0, z + 0.225])])
    fork = pulled[-1]
    line(fork, direction(90, 45), 0.9)
    line(fork, direction(-60, 50), 0.9)
    return Skeleton(np.array(nodes), np.array(parent)), fork


def test_the_trunk_reaches_a_junction_24_cm_up_a_pulled_chain() -> None:
    skel, fork = _junction_tree()
    st = analyse_skeleton(skel)
    assert st.trunk[-1] == fork
    assert len(st.primaries) == 3
    # With the former 0.20 m the fork is out of reach: the trunk ends at the first
    # primary's fork and one of the two top primaries takes in the pulled chain.
    short = analyse_skeleton(skel, AnalysisConfig(junction_reach=0.20))
    assert short.trunk[-1] != fork
    assert fork not in short.trunk
