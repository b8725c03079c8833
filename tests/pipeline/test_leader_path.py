"""The central leader scored as one whole path (pipeline/leader_path.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.leader_path import chord_directions, whole_path_values
from pipeline.skeleton_analysis import analyse_skeleton, topological_order
from pipeline.skeleton_analysis_config import AnalysisConfig
from pipeline.space_colonization import Skeleton
from tests.pipeline.chain_skeleton import ChainSkeleton


def twin_chain_leader() -> tuple[Skeleton, int, int]:
    """Hard tree 841's leader: a thick stem grown as two chains side by side from 0.35 m.
    Chain A drifts 3.5 cm to the side over its first 0.4 m, then goes straight on to the
    leader's top at 1.7 m; chain B rises straight to 1.0 m, then turns 60 deg into a
    scaffold 0.68 m long, so that both lead on about as far and B turns a little less at
    the fork. Returns the skeleton, A's top node and B's scaffold tip."""
    b = ChainSkeleton()
    fork = b.chain(0, np.array([0.0, 0.0, 0.35]))
    first = len(b.nodes)
    drift = b.chain(b.chain(fork, np.array([-0.005, 0.0, 0.45])), np.array([-0.035, 0.0, 0.75]))
    a_top = b.chain(drift, np.array([-0.035, 0.0, 1.7]))
    chain_a = list(range(first, a_top + 1))
    b_bend = b.chain(fork, np.array([0.0, 0.0, 1.0]))
    b.chain(b_bend, np.array([0.0, 0.0, 1.0]) + 0.68 * np.array(
        [np.sin(np.pi / 3), 0.0, np.cos(np.pi / 3)]))
    b_tip = len(b.nodes) - 1
    for z, azimuth in ((0.9, 2.0), (1.2, 4.0)):  # two scaffolds parting from A
        at = min(chain_a, key=lambda v: abs(b.nodes[v][2] - z))
        b.run(at, np.array([np.cos(azimuth), np.sin(azimuth), 0.6]), 0.5)
    return b.skeleton(trunk_radius=0.05), a_top, b_tip


def test_the_fork_by_fork_walk_runs_up_the_twin_that_turns_into_a_scaffold() -> None:
    # Why near-ties are broken by the whole path: the walk's choice at the low fork.
    skel, _, b_tip = twin_chain_leader()
    walk = analyse_skeleton(skel, AnalysisConfig(form="central-leader", leader_tie_margin=0.0))
    assert walk.trunk[-1] == b_tip


def test_a_near_tie_broken_by_the_whole_path_goes_up_the_straight_twin_to_the_top() -> None:
    skel, a_top, _ = twin_chain_leader()
    st = analyse_skeleton(skel, AnalysisConfig(form="central-leader"))
    assert st.trunk[-1] == a_top
    assert skel.nodes[st.trunk[-1]][2] == pytest.approx(1.7)
    # The scaffold the other twin turns into is a primary; the leader carries no cut.
    tips = {int(b.nodes[-1]) for b in st.primaries}
    assert len(st.primaries) == 3 and a_top not in tips


def test_a_whole_path_pays_for_its_turning() -> None:
    # A 0.9 m scaffold 45 deg off the leader 0.3 m below its top: longer than the
    # leader above it, but a turn of 0.79 rad costs more than the 0.6 m it adds.
    b = ChainSkeleton()
    low = b.chain(0, np.array([0.0, 0.0, 1.2]))
    up = b.run(low, np.array([0.0, 0.0, 1.0]), 0.3)
    side = b.run(low, np.array([1.0, 0.0, 1.0]), 0.9)
    nodes = np.array(b.nodes)
    parent = np.array(b.parent)
    children = [np.flatnonzero(parent == v) for v in range(len(nodes))]
    order = topological_order(parent, children)

    def values(turn_cost: float) -> np.ndarray:
        return whole_path_values(nodes, parent, children, order, lambda v: children[v],
                                 turn_cost, 0.2)

    assert values(1.0)[up[0]] > values(1.0)[side[0]]
    assert values(1.0)[0] == pytest.approx(1.5, abs=0.01)  # the straight path: its length
    # Length alone (no cost for turning) prefers the scaffold.
    assert values(0.0)[up[0]] < values(0.0)[side[0]]


def test_chord_directions_follow_the_course_not_one_nodes_sideways_pull() -> None:
    b = ChainSkeleton()
    b.chain(0, np.array([0.0, 0.0, 1.0]))
    nodes = np.array(b.nodes)
    nodes[12] += np.array([0.02, 0.0, 0.0])  # one node pulled 2 cm toward a junction
    parent = np.array(b.parent)
    children = [np.flatnonzero(parent == v) for v in range(len(nodes))]
    d = chord_directions(nodes, parent, topological_order(parent, children), 0.2)
    assert np.allclose(d[0], [0.0, 0.0, 1.0])
    worst = np.degrees(np.arccos(np.clip(d[1:, 2], -1.0, 1.0))).max()
    assert 0.0 < worst < 7.0  # a 2 cm pull over a 20 cm chord: under 6 deg
