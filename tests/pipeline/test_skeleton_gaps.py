"""Growth across occlusion gaps, laterals grown, and the reached / bridged record."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.skeleton_metrics import against_reference, sample_polylines
from pipeline import gap_bridging as gb
from pipeline.space_colonization import SkeletonConfig, grow_skeleton
from tests.pipeline.synthetic_tree import (
    TrueTree,
    axis_distance,
    jujube_tree,
    sample_cloud,
    straight_branch,
)

HOLE_START = 0.5  # m along the branch


def branch_with_hole(hole: float, seed: int = 0) -> np.ndarray:
    """A 1.2 m vertical branch of 2 cm radius with no points for `hole` metres of its
    axis from HOLE_START (hidden behind another branch)."""
    cloud = sample_cloud(straight_branch(1.2, 0.02), seed=seed, n_holes=0)
    hidden = (cloud[:, 2] > HOLE_START) & (cloud[:, 2] < HOLE_START + hole)
    return cloud[~hidden]


def quality(tree: TrueTree, cloud: np.ndarray, cfg: SkeletonConfig | None = None):
    skel = grow_skeleton(cloud, cfg)
    axes, radii = sample_polylines([b.axis for b in tree.branches],
                                   [b.radius for b in tree.branches])
    return skel, against_reference(cloud, skel.nodes, skel.parent, axes, radii)


@pytest.mark.parametrize("hole", [0.06, 0.14])
def test_a_hidden_stretch_is_bridged_and_growth_goes_on(hole: float) -> None:
    cloud = branch_with_hole(hole)
    skel = grow_skeleton(cloud)
    assert skel.nodes[:, 2].max() > 1.15  # reached the far end
    assert skel.unreached_points == 0
    assert skel.bridged is not None and skel.bridged.any()
    in_gap = skel.nodes[skel.bridged]
    # The bridge runs through the hole, along the axis.
    assert np.all(in_gap[:, 2] > HOLE_START - 0.06)
    assert np.all(in_gap[:, 2] < HOLE_START + hole + 0.06)
    assert np.max(np.linalg.norm(in_gap[:, :2], axis=1)) < 0.01
    # Every node above the hole descends from a bridged node.
    top = int(np.argmax(skel.nodes[:, 2]))
    path = []
    while top >= 0:
        path.append(top)
        top = int(skel.parent[top])
    assert skel.bridged[path].any()
    assert not skel.bridged[skel.nodes[:, 2] < HOLE_START - 0.06].any()


def test_a_long_hidden_stretch_is_not_bridged() -> None:
    cloud = branch_with_hole(0.40)
    skel = grow_skeleton(cloud)
    above = cloud[:, 2] > HOLE_START + 0.40
    assert skel.nodes[:, 2].max() < HOLE_START + 0.05  # stopped at the hole
    assert skel.bridged_count == 0
    assert skel.unreached_points == int(above.sum())
    assert skel.unreached_fraction == pytest.approx(above.sum() / len(cloud))


def test_bridging_can_be_switched_off() -> None:
    skel = grow_skeleton(branch_with_hole(0.10), SkeletonConfig(bridge_gaps=False))
    assert skel.bridged_count == 0
    assert skel.nodes[:, 2].max() < HOLE_START + 0.05
    assert skel.unreached_points > 0


def test_a_tree_with_laterals_and_holes_is_grown_whole() -> None:
    # Sparse (Kinect at the far side of the tree) with 12 holes of 8 cm: the literal
    # growth stops at the holes and leaves half of the wood without skeleton.
    tree = jujube_tree()
    cloud = sample_cloud(tree, seed=11, density=30_000, n_holes=12, hole_radius=0.04)
    skel, q = quality(tree, cloud)
    assert q.completeness >= 0.95
    assert q.precision >= 0.98
    laterals = TrueTree(tuple(b for b in tree.branches if b.kind == "lateral"))
    _, ql = quality(laterals, cloud)
    assert ql.completeness >= 0.95, "laterals"
    assert skel.bridged_count > 0
    _, literal = quality(tree, cloud, SkeletonConfig(bridge_gaps=False, revive_rounds=0))
    assert literal.completeness < 0.8


def test_skeleton_stays_on_the_wood() -> None:
    tree = jujube_tree()
    cloud = sample_cloud(tree, seed=12, density=30_000, n_holes=12, hole_radius=0.04)
    skel = grow_skeleton(cloud)
    d, r = axis_distance(tree, skel.nodes)
    assert np.mean(d <= r + 0.03) >= 0.98


def test_bridged_growth_is_deterministic() -> None:
    cloud = branch_with_hole(0.14, seed=3)
    a, b = grow_skeleton(cloud), grow_skeleton(cloud.copy())
    assert np.array_equal(a.nodes, b.nodes) and np.array_equal(a.parent, b.parent)
    assert np.array_equal(a.bridged, b.bridged)
    assert a.parameters == b.parameters


def _hidden_stretch_behind_leaves(offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Unreached points beyond a 24 cm hole in a vertical branch: the branch's far part
    (0.68-1.2 m, 2 cm radius, `offset` sideways from the grown part's axis) and a ball of
    leaves beside its start, touching it. And the grown nodes below: up the axis to 0.44
    m, the last one turned sideways (as growth turns into the leaves in front)."""
    rng = np.random.default_rng(3)
    z = rng.uniform(0.68, 1.2, 1500)
    a = rng.uniform(0.0, 2.0 * np.pi, 1500)
    far = np.c_[offset + 0.02 * np.cos(a), 0.02 * np.sin(a), z]
    ball = rng.normal(size=(900, 3))
    ball = np.array([0.055 + offset, 0.0, 0.68]) + 0.04 * ball / np.linalg.norm(
        ball, axis=1)[:, None] * rng.uniform(0.3, 1.0, (900, 1))
    nodes = np.array([(0.0, 0.0, z) for z in np.arange(0.0, 0.45, 0.04)] + [(0.05, 0.0, 0.44)])
    return np.vstack([far, ball]), nodes


@pytest.mark.parametrize(("offset", "joined"), [(0.0, True), (0.15, False)])
def test_a_branch_beyond_a_leaf_cluster_is_joined_by_its_own_axis(
        offset: float, joined: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    # Hard tree 30: beyond a hole under a leaf cluster, 54 cm of a primary were never
    # grown. Its nearest points were the leaves', where the points make no line, so no
    # rule joined it; the far part as a whole is a line that, extended back, runs into
    # the grown branch. A line as far to the side as a neighbouring branch is not joined.
    points, nodes = _hidden_stretch_behind_leaves(offset)
    tangents = np.diff(nodes, axis=0, prepend=nodes[:1] - [0.0, 0.0, 0.04])
    tangents /= np.linalg.norm(tangents, axis=1)[:, None]
    is_leaf = np.zeros(len(nodes), dtype=bool)
    is_leaf[-1] = True
    args = (points, np.arange(len(points)), nodes, tangents, is_leaf, np.ones(len(nodes)),
            0.005, SkeletonConfig())
    bridges = gb.find_bridges(*args)
    assert (len(bridges) == 1) == joined
    if joined:
        assert bridges[0].chain[-1][2] > 0.6  # across the hole, to the far part
        with monkeypatch.context() as m:  # the premise: no other rule joins it
            m.setattr(gb, "_continues", lambda *a, **k: False)
            assert gb.find_bridges(*args) == []


@pytest.mark.parametrize(("offset", "apart"), [(0.2, False), (0.6, True)])
def test_an_unreached_clump_beyond_reach_lies_apart_from_the_tree(offset: float,
                                                                   apart: bool) -> None:
    # A clump beside a branch, out of the growth's reach: 20 cm off, within
    # apart_distance (30 cm), it may be a part of this tree the skeleton missed; 60 cm
    # off it lies apart (a neighbour, clutter) and leaves the tree's fraction alone.
    cloud = sample_cloud(straight_branch(1.2, 0.02), seed=0, n_holes=0)
    clump = np.random.default_rng(3).normal(0.0, 0.01, (200, 3)) + np.array([offset, 0.0, 0.6])
    skel = grow_skeleton(np.vstack([cloud, clump]))
    assert skel.unreached_points == 200
    assert skel.apart_points == (200 if apart else 0)
    expected = 0.0 if apart else 200 / (len(cloud) + 200)
    assert skel.tree_unreached_fraction == pytest.approx(expected)
    wider = grow_skeleton(np.vstack([cloud, clump]), SkeletonConfig(apart_distance=1.0))
    assert wider.apart_points == 0  # the distance is the option's
