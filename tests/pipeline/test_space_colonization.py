"""Space-colonization skeleton on synthetic jujube-like clouds with known axes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pipeline.skeleton_errors import CloudTooSmallError, InvalidCloudError
from pipeline.space_colonization import Skeleton, SkeletonConfig, choose_root, grow_skeleton
from tests.pipeline.grown_trees import jujube_cloud, jujube_skeleton
from tests.pipeline.synthetic_tree import (
    TrueTree,
    axis_distance,
    jujube_tree,
    sample_cloud,
    straight_branch,
)

# On the worker that holds the grown_trees cache (tests/conftest.py, docs/testing.md).
pytestmark = pytest.mark.xdist_group("grown_trees")


@pytest.fixture(scope="module", params=[0, 1])
def grown(request: pytest.FixtureRequest) -> tuple[TrueTree, np.ndarray, Skeleton]:
    # Shared with the other modules that grow the same cloud (grown_trees).
    seed = request.param
    return jujube_tree(), jujube_cloud(seed), jujube_skeleton(seed)


def axis_coverage(tree: TrueTree, skeleton: Skeleton, index: int, tol: float = 0.02) -> float:
    """Fraction of a true axis within tol of a skeleton node, outside junction zones
    (the axis inside another branch, or within 1 cm of its surface, is not observable)."""
    branch = tree.branches[index]
    others = TrueTree(tuple(b for i, b in enumerate(tree.branches) if i != index))
    s = np.linspace(0.0, branch.length, 400)
    samples = np.array([branch.point_at(x) for x in s])
    d_other, r_other = axis_distance(others, samples)
    visible = d_other > r_other + 0.01
    d, _ = cKDTree(skeleton.nodes).query(samples[visible])
    return float(np.mean(d < tol))


def test_nodes_lie_near_the_true_axes(grown: tuple[TrueTree, np.ndarray, Skeleton]) -> None:
    tree, _, skel = grown
    d, _ = axis_distance(tree, skel.nodes)
    assert d.mean() < 0.01
    assert np.percentile(d, 95) < 0.02


def test_trunk_and_primary_axes_are_covered(
        grown: tuple[TrueTree, np.ndarray, Skeleton]) -> None:
    tree, _, skel = grown
    for i, b in enumerate(tree.branches):
        if b.kind in ("trunk", "primary"):
            assert axis_coverage(tree, skel, i) >= 0.95, (i, b.kind)


def test_growth_converges_and_reaches_every_point(
        grown: tuple[TrueTree, np.ndarray, Skeleton]) -> None:
    _, _, skel = grown
    assert skel.stop_reason == "converged"
    assert skel.unreached_points == 0
    assert skel.parent[0] == -1 and np.all(skel.parent[1:] >= 0)
    assert np.all(skel.parent[1:] < np.arange(1, skel.size))  # parents come first


def test_root_is_on_the_trunk_axis(grown: tuple[TrueTree, np.ndarray, Skeleton]) -> None:
    _, cloud, skel = grown
    assert np.linalg.norm(skel.nodes[0, :2]) < 0.006
    paper_root = choose_root(cloud, SkeletonConfig(root_mode="lowest_point"))
    assert np.linalg.norm(paper_root[:2]) > 0.025  # the lowest point is on the surface


def test_literal_paper_rule_cannot_grow_a_thick_trunk() -> None:
    # An axis node of a 3.8 cm trunk sees every point more than 22.5 deg off its mean
    # direction: the open point the empty_sector parameter resolves.
    cloud = sample_cloud(jujube_tree(), seed=2, density=60_000)
    skel = grow_skeleton(cloud, SkeletonConfig(empty_sector="stop", bridge_gaps=False,
                                              revive_rounds=0))
    assert skel.stop_reason == "stalled"
    assert skel.size == 1


def test_no_node_grows_near_duplicate_children() -> None:
    cfg = SkeletonConfig(recentre="none")
    skel = grow_skeleton(sample_cloud(jujube_tree(), seed=3, density=60_000), cfg)
    for kids in skel.children():
        for i in range(len(kids)):
            for j in range(i + 1, len(kids)):
                gap = np.linalg.norm(skel.nodes[kids[i]] - skel.nodes[kids[j]])
                assert gap >= cfg.duplicate_fraction * cfg.step - 1e-9


def test_growth_is_deterministic() -> None:
    cloud = sample_cloud(jujube_tree(), seed=4, density=40_000)
    a, b = grow_skeleton(cloud), grow_skeleton(cloud.copy())
    assert np.array_equal(a.nodes, b.nodes) and np.array_equal(a.parent, b.parent)


def test_single_straight_branch_gives_one_chain() -> None:
    tree = straight_branch(1.0, 0.02)
    skel = grow_skeleton(sample_cloud(tree, seed=5, n_holes=0))
    assert all(len(k) <= 1 for k in skel.children())
    assert abs(skel.edge_lengths().sum() - 1.0) < 0.04
    d, _ = axis_distance(tree, skel.nodes)
    assert d.max() < 0.01


def test_tree_lying_on_its_side_terminates_with_a_skeleton() -> None:
    tree = jujube_tree(with_stub=False)
    cloud = sample_cloud(tree, seed=6, density=50_000)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # 90 deg about x
    lying = cloud @ rot.T
    lying[:, 2] -= lying[:, 2].min()
    skel = grow_skeleton(lying)
    # The stated result: growth from the lowest slice (here a branch lying lowest) ends;
    # whatever it could not reach is counted, not looped on.
    assert skel.stop_reason == "converged"
    assert skel.size >= 2
    assert skel.size > 50 or skel.unreached_points > 0.1 * len(lying)


@pytest.mark.parametrize("cloud", [np.zeros((0, 3)), np.zeros((10, 3)), np.array([])])
def test_too_small_clouds_raise(cloud: np.ndarray) -> None:
    with pytest.raises(CloudTooSmallError):
        grow_skeleton(cloud)


@pytest.mark.parametrize("cloud", [np.zeros((30, 2)), np.full((30, 3), np.nan)])
def test_malformed_clouds_raise(cloud: np.ndarray) -> None:
    with pytest.raises(InvalidCloudError):
        grow_skeleton(cloud)


def test_unreachable_points_are_reported_not_looped_on() -> None:
    rng = np.random.default_rng(7)
    near = rng.normal(0.0, 0.01, (200, 3)) + np.array([0.0, 0.0, 0.05])
    far = rng.normal(0.0, 0.01, (100, 3)) + np.array([2.0, 0.0, 1.0])
    skel = grow_skeleton(np.vstack([near, far]))
    assert skel.unreached_points == 100
    assert skel.stop_reason in ("converged", "stalled")


def test_caps_stop_the_growth() -> None:
    cloud = sample_cloud(jujube_tree(), seed=8, density=30_000)
    capped = grow_skeleton(cloud, SkeletonConfig(max_iterations=3))
    assert capped.stop_reason == "iteration_cap" and capped.iterations == 3
    small = grow_skeleton(cloud, SkeletonConfig(max_nodes=10))
    assert small.stop_reason == "node_cap" and small.size <= 10 + 4  # + tip extensions


def test_config_defaults_are_the_papers() -> None:
    cfg = SkeletonConfig()
    assert (cfg.search_radius, cfg.step, cfg.deletion_radius) == (0.082, 0.04, 0.06)
    assert math.isclose(cfg.sector_half_angle_rad, math.radians(22.5))
