"""Trunk, primaries, laterals and pruning points on synthetic trees with known truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.pipe_model import pipe_radii
from pipeline.skeleton_analysis import (
    AnalysisConfig,
    TreeStructure,
    analyse_skeleton,
    attach_radii,
)
from pipeline.skeleton_errors import NoTrunkError
from pipeline.space_colonization import Skeleton, grow_skeleton
from tests.pipeline.grown_trees import jujube_skeleton
from tests.pipeline.synthetic_tree import (
    TrueBranch,
    TrueTree,
    axis_distance,
    jujube_tree,
    sample_cloud,
    straight_branch,
)

# On the worker that holds the grown_trees cache (tests/conftest.py, docs/testing.md).
pytestmark = pytest.mark.xdist_group("grown_trees")


@pytest.fixture(scope="module", params=[0, 1, 2])
def analysed(request: pytest.FixtureRequest) -> tuple[TrueTree, Skeleton, TreeStructure]:
    skel = jujube_skeleton(request.param)  # shared with other modules (grown_trees)
    return jujube_tree(), skel, analyse_skeleton(skel)


def arc_position(branch: TrueBranch, point: np.ndarray) -> tuple[float, float]:
    """Arc length of the nearest axis point, and the distance to it."""
    s = np.linspace(0.0, branch.length, 4000)
    pts = np.array([branch.point_at(x) for x in s])
    d = np.linalg.norm(pts - point, axis=1)
    k = int(np.argmin(d))
    return float(s[k]), float(d[k])


def match(tree: TrueTree, polyline: np.ndarray) -> int:
    """Index (in tree.branches) of the true primary the polyline mostly follows."""
    scores = []
    for b in tree.of_kind("primary"):
        d, _ = axis_distance(TrueTree((b,)), polyline)
        scores.append(np.mean(d < 0.03))
    return int(np.argmax(scores))


def test_exactly_the_true_primaries_are_found(
        analysed: tuple[TrueTree, Skeleton, TreeStructure]) -> None:
    tree, _, st = analysed
    assert len(st.primaries) == 3
    matched = sorted(match(tree, b.polyline) for b in st.primaries)
    assert matched == [0, 1, 2]
    for b in st.primaries:
        true = tree.of_kind("primary")[match(tree, b.polyline)]
        d, _ = axis_distance(TrueTree((true,)), b.polyline[1:])
        assert np.mean(d < 0.03) > 0.9  # the path follows that primary, not a lateral
        assert abs(b.length - true.length) < 0.06


def test_the_short_stub_is_rejected_by_the_50_cm_rule(
        analysed: tuple[TrueTree, Skeleton, TreeStructure]) -> None:
    tree, skel, st = analysed
    stub = tree.of_kind("stub")[0]
    lengths = [r.length for r in st.rejected]
    assert any(abs(length - stub.length) < 0.06 for length in lengths)
    # Without the rule the stub would count as a primary.
    loose = analyse_skeleton(skel, AnalysisConfig(min_primary_length=0.2))
    assert len(loose.primaries) == 4


def test_trunk_runs_from_root_to_the_top_fork(
        analysed: tuple[TrueTree, Skeleton, TreeStructure]) -> None:
    tree, skel, st = analysed
    trunk = tree.of_kind("trunk")[0]
    top = skel.nodes[st.trunk[-1]]
    assert abs(top[2] - trunk.axis[-1, 2]) < 0.06
    d, _ = axis_distance(TrueTree((trunk,)), skel.nodes[list(st.trunk)][:-2])
    assert d.max() < 0.02
    assert st.branches[0].kind == "trunk" and st.branches[0].id == 0
    assert all(st.labels[v] == "trunk" for v in st.trunk)
    assert set(st.labels) == {"trunk", "primary", "lateral"}


def test_pruning_points_sit_at_two_thirds_of_the_true_primaries(
        analysed: tuple[TrueTree, Skeleton, TreeStructure]) -> None:
    tree, _, st = analysed
    assert len(st.pruning_points) == 3
    for pp in st.pruning_points:
        branch = st.branches[pp.branch_id]
        true = tree.of_kind("primary")[match(tree, branch.polyline)]
        s, d = arc_position(true, pp.position)
        assert abs(s - 2.0 / 3.0 * true.length) < 0.03
        radius = float(np.interp(s / true.length, np.linspace(0, 1, len(true.radius)),
                                 true.radius))
        assert d < radius + 0.01
        tangent = true.point_at(min(s + 0.02, true.length)) - true.point_at(max(s - 0.02, 0))
        assert float(pp.direction @ tangent) / np.linalg.norm(tangent) > 0.9
        assert math.isclose(np.linalg.norm(pp.direction), 1.0)
        # At 2/3 of the found length, or moved at most cut_max_shift to clear a fork.
        cfg = AnalysisConfig()
        assert abs(pp.distance_from_branch_start - 2.0 / 3.0 * pp.branch_length) <= (
            cfg.cut_max_shift + 1e-9)


def test_scored_selection_finds_the_same_primaries(
        analysed: tuple[TrueTree, Skeleton, TreeStructure]) -> None:
    tree, skel, _ = analysed
    st = analyse_skeleton(skel, AnalysisConfig(primary_selection="scored"))
    assert sorted(match(tree, b.polyline) for b in st.primaries) == [0, 1, 2]


def test_radii_attach_to_pruning_points(
        analysed: tuple[TrueTree, Skeleton, TreeStructure]) -> None:
    _, skel, st = analysed
    assert all(pp.branch_radius is None for pp in st.pruning_points)
    radii = pipe_radii(skel, 0.038)
    with_r = attach_radii(st, radii)
    assert all(0.003 <= pp.branch_radius < 0.038 for pp in with_r.pruning_points)
    direct = analyse_skeleton(skel, radii=radii).pruning_points
    assert [p.branch_radius for p in direct] == [p.branch_radius for p in with_r.pruning_points]


def y_skeleton() -> Skeleton:
    """Hand-built: trunk 0.4 m up, then two 0.6 m straight primaries from the top and a
    0.2 m spur from an inner trunk node."""
    nodes = [[0, 0, 0.1 * i] for i in range(5)]  # 0..4, trunk top at z = 0.4
    parent = [-1, 0, 1, 2, 3]
    for sign in (1.0, -1.0):
        prev = 4
        for k in range(1, 7):
            nodes.append([sign * 0.1 * k * math.sin(math.radians(45)), 0.0,
                          0.4 + 0.1 * k * math.cos(math.radians(45))])
            parent.append(prev)
            prev = len(nodes) - 1
    prev = 2
    for k in range(1, 3):
        nodes.append([0.0, 0.1 * k, 0.2])
        parent.append(prev)
        prev = len(nodes) - 1
    return Skeleton(np.array(nodes, dtype=float), np.array(parent))


def test_hand_built_skeleton_gives_exact_pruning_points() -> None:
    st = analyse_skeleton(y_skeleton())
    assert st.trunk == (0, 1, 2, 3, 4)
    assert st.beginning_points == (2, 4)
    assert [round(b.length, 9) for b in st.primaries] == [0.6, 0.6]
    assert [round(r.length, 9) for r in st.rejected] == [0.2]
    for pp, sign in zip(st.pruning_points, (1.0, -1.0), strict=True):
        expect = np.array([sign * 0.4 * math.sin(math.radians(45)), 0.0,
                           0.4 + 0.4 * math.cos(math.radians(45))])
        assert np.allclose(pp.position, expect)
        assert np.allclose(pp.direction, [sign * math.sqrt(0.5), 0.0, math.sqrt(0.5)])
    assert st.labels[-1] == "lateral" and st.labels[-7] == "primary"


def test_straight_branch_is_all_trunk_and_has_no_pruning_point() -> None:
    skel = grow_skeleton(sample_cloud(straight_branch(), seed=3, n_holes=0))
    st = analyse_skeleton(skel)
    assert st.primaries == () and st.pruning_points == ()
    assert len(st.trunk) == skel.size


def test_one_node_skeleton_raises() -> None:
    with pytest.raises(NoTrunkError):
        analyse_skeleton(Skeleton(np.zeros((1, 3)), np.array([-1])))


def _three_primaries(nodes: list[np.ndarray], parent: list[int], top: int,
                     step: float) -> None:
    """Three 0.72 m primaries at 45 deg from node `top`, nodes every `step`. In place."""
    for azimuth in (0.0, 2.1, 4.2):
        cur = top
        d = np.array([math.cos(azimuth), math.sin(azimuth), 1.0]) / math.sqrt(2.0)
        for _ in range(18):
            nodes.append(nodes[cur] + step * d)
            parent.append(cur)
            cur = len(nodes) - 1


def test_a_root_off_the_trunk_axis_does_not_end_the_trunk() -> None:
    # The root sits on the lowest slice's centroid, here 3 cm off the axis of the trunk
    # above it: its one edge leans 37 deg, more than trunk_max_turn, from the trunk's
    # (hard tree 5: the trunk ended 4 cm up, its first primary took in 22 cm of trunk).
    # The turn is measured only with a full chord behind.
    step = 0.04
    nodes = [np.array([0.0, 0.03, 0.03]), np.array([0.0, 0.0, 0.07])]
    parent = [-1, 0]
    for _ in range(7):  # the trunk, up to z = 0.35
        nodes.append(nodes[-1] + [0.0, 0.0, step])
        parent.append(len(nodes) - 2)
    top = len(nodes) - 1
    _three_primaries(nodes, parent, top, step)
    st = analyse_skeleton(Skeleton(np.array(nodes), np.array(parent)))
    assert st.trunk[-1] == top
    assert len(st.primaries) == 3
    assert all(b.length == pytest.approx(0.72, abs=0.01) for b in st.primaries)


@pytest.mark.parametrize("form", ["open-center", "central-leader"])
def test_a_short_chain_beside_the_trunk_at_the_root_is_not_taken_for_it(form: str) -> None:
    # Hard tree 40 tilted 3 deg: the root had two children, the trunk (reaching 1.9 m)
    # and a 13 cm chain grown beside it that rose a little more steeply; the trunk walk
    # took the chain, ended 16 cm up, and the leader became a 1.75 m "primary" with a
    # cut on it. A child leading on under trunk_spur_share of its farthest sibling is
    # not followed.
    step = 0.04
    nodes = [np.zeros(3)]
    parent = [-1]
    for _ in range(9):  # the trunk, up to z = 0.36, leaning 4 deg
        nodes.append(nodes[-1] + step * np.array([0.07, 0.0, 1.0]) / math.hypot(0.07, 1.0))
        parent.append(len(nodes) - 1 - 1)
    top = len(nodes) - 1
    for k in range(3):  # the side chain: straight up from the root, 3 x 4.3 cm
        nodes.append(np.array([0.0, 0.0, 0.043 * (k + 1)]))
        parent.append(0 if k == 0 else len(nodes) - 2)
    _three_primaries(nodes, parent, top, step)
    skel = Skeleton(np.array(nodes), np.array(parent))
    st = analyse_skeleton(skel, AnalysisConfig(form=form))
    assert st.trunk[:2] == (0, 1)
    if form == "open-center":
        assert st.trunk[-1] == top and len(st.primaries) == 3
    else:  # the leader goes on up one of the three
        assert len(st.trunk) > 10
    before = analyse_skeleton(skel, AnalysisConfig(form=form, trunk_spur_share=0.0))
    assert before.trunk[1] == top + 1  # the chain, without the share rule


def test_a_chain_hopping_across_a_thick_trunk_does_not_end_it() -> None:
    # New tree 159 (an old tree, trunk radius 5.4 cm, step 5.4 cm): 0.18 m up the chain
    # stepped 3.4 cm across the trunk and 1.1 cm up, beside a 3.6 cm leaf spur, then went
    # straight up it again. Over two edges that is a 37 deg turn, over three 16 deg: the
    # trunk ended at the hop, the trunk above went into one primary, and the tree's other
    # primaries became its laterals (1 primary of 3).
    step = 0.054
    nodes = [np.array([-0.003, -0.002, 0.03]), np.array([-0.007, 0.005, 0.082]),
             np.array([-0.01, -0.003, 0.12]), np.array([-0.012, 0.011, 0.177])]
    parent = [-1, 0, 1, 2]
    hop_from = len(nodes) - 1
    nodes.append(np.array([-0.015, 0.004, 0.213]))  # the spur, a leaf
    parent.append(hop_from)
    nodes.append(np.array([-0.014, -0.023, 0.188]))  # across the trunk
    parent.append(hop_from)
    for _ in range(6):  # straight up again, to z = 0.51
        nodes.append(nodes[-1] + [0.0, 0.0, step])
        parent.append(len(nodes) - 2)
    top = len(nodes) - 1
    _three_primaries(nodes, parent, top, 0.04)
    skel = Skeleton(np.array(nodes), np.array(parent), parameters={"trunk_radius": 0.054})
    st = analyse_skeleton(skel)
    assert st.trunk[-1] == top
    assert len(st.primaries) == 3
    assert all(b.length == pytest.approx(0.72, abs=0.01) for b in st.primaries)
    # The premise: over turn_window edges the hop turns more than trunk_max_turn.
    cfg = AnalysisConfig()
    incoming = skel.nodes[hop_from] - skel.nodes[1]
    two_on = skel.nodes[hop_from + 3] - skel.nodes[hop_from]
    cos = incoming @ two_on / (np.linalg.norm(incoming) * np.linalg.norm(two_on))
    assert math.acos(cos) > cfg.trunk_max_turn_rad
    # On a trunk of 2 cm radius a 3.4 cm step is no hop inside it: the trunk ends there.
    thin = Skeleton(skel.nodes, skel.parent, parameters={"trunk_radius": 0.02})
    assert analyse_skeleton(thin).trunk[-1] == hop_from


def test_a_trunk_turning_into_its_one_branch_still_ends_there() -> None:
    # The hop's longer look is for a chain that goes straight on after it: a trunk whose
    # chain turns 50 deg and keeps that way (a primary rising from a stub's top) ends at
    # the turn as before.
    step = 0.04
    nodes = [np.zeros(3)]
    parent = [-1]
    for _ in range(9):  # the trunk, up to z = 0.36
        nodes.append(nodes[-1] + [0.0, 0.0, step])
        parent.append(len(nodes) - 2)
    bend = len(nodes) - 1
    d = np.array([math.sin(math.radians(50)), 0.0, math.cos(math.radians(50))])
    for _ in range(15):
        nodes.append(nodes[-1] + step * d)
        parent.append(len(nodes) - 2)
    st = analyse_skeleton(Skeleton(np.array(nodes), np.array(parent)))
    assert st.trunk[-1] == bend
