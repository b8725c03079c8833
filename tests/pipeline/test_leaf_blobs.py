"""Detached clusters of dead leaves are left out of the skeleton's growth; detached branch
pieces (thin or thick), a tangle of twigs and the tree itself are not."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pipeline.cylinder_mesh import MeshConfig
from pipeline.leaf_blobs import find_leaf_blobs
from pipeline.pipe_model import ModelConfig
from pipeline.skeleton_analysis import AnalysisConfig
from pipeline.space_colonization import SkeletonConfig
from pipeline.tree_analysis import analyse_tree
from tests.pipeline.leaf_scenes import leaf_ball, tube
from tests.pipeline.synthetic_tree import jujube_tree, sample_cloud

CFG = SkeletonConfig()
TOP = np.array([0.0, 0.0, 0.4])
OUT = np.array([np.sqrt(0.5), 0.0, np.sqrt(0.5)])


def _wood(seed: int) -> np.ndarray:
    """A trunk 0-0.4 m and a 0.6 m primary rising at 45 degrees from its top."""
    return np.concatenate([tube(np.zeros(3), TOP, 0.03, 2000, seed),
                           tube(TOP, TOP + 0.6 * OUT, 0.015, 1500, seed + 1)])


BESIDE = TOP + 0.3 * OUT + np.array([0.0, 0.10, 0.0])  # 10 cm off the primary's middle


def _leaves(centre: np.ndarray, seed: int) -> np.ndarray:
    """30 blades within 4 cm of `centre`: one linked cluster."""
    return leaf_ball(centre, seed, leaves=30, radius=0.04, per_leaf=40)


def test_a_detached_leaf_ball_is_a_blob_and_the_wood_is_not() -> None:
    wood, leaves = _wood(1), _leaves(BESIDE, seed=2)
    blobs = find_leaf_blobs(np.concatenate([wood, leaves]), CFG)
    assert blobs.blobs == 1
    assert not blobs.mask[:len(wood)].any()
    assert blobs.mask[len(wood):].all()


def _seen_cap(seed: int) -> np.ndarray:
    """The side of a 5 cm leaf ball beside the primary that a camera on -y sees: its
    points more than 2 cm in front of its centre."""
    ball = leaf_ball(BESIDE, seed, leaves=40, radius=0.05, per_leaf=40)
    return ball[(ball - BESIDE) @ np.array([0.0, -1.0, 0.0]) > 0.02]


@pytest.mark.parametrize("seed", [10, 11, 12, 13])
def test_the_side_of_a_leaf_ball_one_camera_sees_is_a_blob(seed: int) -> None:
    # A gap cluster's points on the hard sets are the near side of the ball as a view saw
    # it: a cap a few centimetres deep, its smallest principal variance 5-9 % of the
    # largest (hard tree 122: 110 points, 5 % and 21 %), which the first thresholds (10 %,
    # 25 %) did not take. The cap of a 5 cm ball in front of its centre (by 2 cm): a blob,
    # and the wood stays wood.
    cap = _seen_cap(seed)
    wood = _wood(1)
    blobs = find_leaf_blobs(np.concatenate([wood, cap]), CFG)
    assert blobs.blobs >= 1
    assert not blobs.mask[:len(wood)].any()
    assert blobs.mask[len(wood):].mean() > 0.4


def test_the_first_volume_thresholds_missed_most_one_sided_caps() -> None:
    first = replace(CFG, leaf_blob_min_scatter=0.10, leaf_blob_min_spread=0.25)
    found = 0
    for seed in (10, 11, 12, 13):
        found += find_leaf_blobs(np.concatenate([_wood(1), _seen_cap(seed)]), first).blobs
    assert found <= 1


def test_a_detached_thin_branch_piece_is_not_a_blob() -> None:
    piece = tube(BESIDE, BESIDE + np.array([0.0, 0.12, 0.05]), 0.01, 400, seed=3)
    blobs = find_leaf_blobs(np.concatenate([_wood(1), piece]), CFG)
    assert blobs.blobs == 0 and not blobs.mask.any()


def test_a_detached_thick_branch_piece_is_not_a_blob_by_the_tube_test() -> None:
    # 10 cm of a 3 cm-radius branch seen all round fills a volume by its variances alone.
    piece = tube(BESIDE, BESIDE + np.array([0.0, 0.10, 0.0]), 0.03, 800, seed=4)
    cloud = np.concatenate([_wood(1), piece])
    assert find_leaf_blobs(cloud, CFG).blobs == 0
    assert find_leaf_blobs(cloud, replace(CFG, leaf_blob_min_fill=0.0)).blobs == 1


def _twig_tangle(centre: np.ndarray, seed: int, twigs: int = 25) -> np.ndarray:
    """Thin straight twigs (3 mm, 4-8 cm long) crossing at random within 4 cm of `centre`."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(twigs):
        a = centre + rng.normal(size=3) * 0.02
        u = rng.normal(size=3)
        out.append(tube(a, a + rng.uniform(0.04, 0.08) * u / np.linalg.norm(u), 0.003, 60,
                        seed=int(rng.integers(1 << 30))))
    return np.concatenate(out)


def test_a_detached_tangle_of_twigs_is_not_a_blob_by_the_blade_test() -> None:
    # Fine twigs crossing in a ball fill a volume as leaves do, but each is a line.
    cloud = np.concatenate([_wood(1), _twig_tangle(BESIDE, seed=9)])
    assert find_leaf_blobs(cloud, CFG).blobs == 0
    assert find_leaf_blobs(cloud, replace(CFG, leaf_blob_min_planarity=0.0)).blobs == 1


def test_a_leaf_ball_touching_the_wood_is_not_detached() -> None:
    touching = TOP + 0.3 * OUT + np.array([0.0, 0.035, 0.0])
    blobs = find_leaf_blobs(np.concatenate([_wood(1), _leaves(touching, seed=2)]), CFG)
    assert blobs.blobs == 0


def test_the_cluster_of_the_lowest_point_is_never_a_blob() -> None:
    ball = _leaves(np.array([0.0, 0.0, 0.0]), seed=2)  # a tiny "tree" of leaves at the base
    cloud = np.concatenate([ball, ball + np.array([0.0, 0.0, 0.5])])  # the same, in the air
    blobs = find_leaf_blobs(cloud, CFG)
    assert blobs.blobs == 1 and blobs.mask[len(ball):].all()
    assert not blobs.mask[:len(ball)].any()


def test_a_denser_scan_of_the_same_scene_finds_the_same_blob() -> None:
    # Measured on a grid's centroids: four times the points (a TLS scan, a densified
    # cloud) give the same answer.
    dense_wood = np.concatenate([tube(np.zeros(3), TOP, 0.03, 8000, 11),
                                 tube(TOP, TOP + 0.6 * OUT, 0.015, 6000, 12)])
    dense_leaves = leaf_ball(BESIDE, 2, leaves=30, radius=0.04, per_leaf=160)
    blobs = find_leaf_blobs(np.concatenate([dense_wood, dense_leaves]), CFG)
    assert blobs.blobs == 1
    assert not blobs.mask[:len(dense_wood)].any()
    assert blobs.mask[len(dense_wood):].mean() > 0.9  # another draw: a blade may hang apart


def test_off_when_the_extent_is_zero() -> None:
    cloud = np.concatenate([_wood(1), _leaves(BESIDE, seed=2)])
    blobs = find_leaf_blobs(cloud, replace(CFG, leaf_blob_max_extent=0.0))
    assert blobs.blobs == 0 and not blobs.mask.any()


def _tree_with_leaves() -> tuple[np.ndarray, np.ndarray, int]:
    """A jujube tree's cloud with a leaf ball 10 cm off one primary's middle, the ball's
    centre and its point count."""
    tree = jujube_tree()
    primary = tree.of_kind("primary")[0]
    mid = primary.point_at(0.5 * primary.length)
    ahead = primary.point_at(0.5 * primary.length + 0.05) - mid
    side = np.cross(ahead, [0.0, 0.0, 1.0])
    centre = mid + 0.10 * side / np.linalg.norm(side)
    leaves = _leaves(centre, seed=2)
    return np.concatenate([sample_cloud(tree, seed=7, density=60_000), leaves]), centre, \
        len(leaves)


def test_the_skeleton_does_not_grow_into_a_detached_leaf_ball() -> None:
    cloud, centre, n_leaves = _tree_with_leaves()
    configs = (AnalysisConfig(), ModelConfig(), MeshConfig(alpha_shape=False))
    without = analyse_tree(cloud, replace(CFG, leaf_blob_max_extent=0.0), *configs)
    near = np.linalg.norm(without.skeleton.nodes - centre, axis=1) < 0.03
    assert near.any()  # the premise: space colonization grows into the leaves
    result = analyse_tree(cloud, CFG, *configs)
    assert not (np.linalg.norm(result.skeleton.nodes - centre, axis=1) < 0.03).any()
    assert result.leaf_blobs == 1 and result.leaf_blob_points > 0.9 * n_leaves
    assert result.leaf_blob_fraction == result.leaf_blob_points / len(cloud)
    assert result.unreached_fraction >= result.leaf_blob_fraction  # leaves count unreached
    assert any("dead leaves, not wood" in n for n in result.notes)
    assert len(result.structure.primaries) == len(without.structure.primaries)
