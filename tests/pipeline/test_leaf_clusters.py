"""Short branching side chains grown into a cluster of dead leaves are removed from the
skeleton; wood (a tree's primaries and laterals, a forked twig) is kept."""

from __future__ import annotations

import numpy as np

from pipeline.leaf_clusters import cut_leaf_clusters
from pipeline.skeleton_analysis import AnalysisConfig
from pipeline.space_colonization import Skeleton, grow_skeleton
from tests.pipeline.leaf_scenes import leaf_ball, tube
from tests.pipeline.synthetic_tree import jujube_tree, sample_cloud

CFG = AnalysisConfig()


def _line(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


TOP = np.array([0.0, 0.0, 0.4])  # the trunk's top, where two primaries part
OUT = np.array([np.sqrt(0.5), 0.0, np.sqrt(0.5)])  # the first primary's direction
FORK = TOP + 0.3 * OUT  # where the side chain leaves the first primary


def _wood(seed: int) -> np.ndarray:
    """Points of a trunk 0-0.4 m and two primaries (0.6 and 0.7 m) rising at 45 deg from
    its top."""
    back = OUT * np.array([-1.0, 1.0, 1.0])
    return np.concatenate([tube(np.zeros(3), TOP, 0.03, 2000, seed),
                           tube(TOP, TOP + 0.6 * OUT, 0.015, 1500, seed + 1),
                           tube(TOP, TOP + 0.7 * back, 0.015, 1700, seed + 2)])


def _tree_with_side(tips: list[np.ndarray]) -> Skeleton:
    """The skeleton of _wood (a node every 4-5 cm) with a side chain leaving the first
    primary at FORK: one node halfway to the tips' centre, from which it forks into the
    tips. Nodes 0-28 are the wood."""
    back = OUT * np.array([-1.0, 1.0, 1.0])
    trunk = _line(np.zeros(3), TOP, 9)  # nodes 0-8
    first = _line(TOP, TOP + 0.6 * OUT, 11)[1:]  # 9-18, FORK is node 13
    second = _line(TOP, TOP + 0.7 * back, 11)[1:]  # 19-28: the longer, on the main axis
    nodes = [*trunk, *first, *second]
    parent = [-1, *range(8), 8, *range(9, 18), 8, *range(19, 28)]
    nodes.append((FORK + np.mean(tips, axis=0)) / 2)
    parent.append(13)
    for tip in tips:
        nodes.append(tip)
        parent.append(29)
    return Skeleton(np.array(nodes), np.array(parent))


SIDE = np.array([0.0, 1.0, 0.0])  # across the first primary


def test_a_leaf_broom_beside_a_branch_is_removed() -> None:
    centre = FORK + 0.1 * SIDE
    tips = [centre + d for d in (np.array([0.03, 0.0, 0.0]), np.array([0.0, 0.03, 0.01]),
                                 np.array([0.01, -0.0, -0.03]))]
    skel = _tree_with_side(tips)
    cloud = np.concatenate([_wood(1), leaf_ball(centre, seed=2)])
    cut = cut_leaf_clusters(skel, cloud, CFG, 0.082)
    assert cut.removed_chains == 1 and cut.removed_nodes == 4
    assert cut.skeleton.size == 29
    assert np.allclose(cut.skeleton.nodes, skel.nodes[:29])
    assert cut.reindex((3, 30, 28)) == (3, 28)


def test_a_cluster_entered_by_several_chains_from_one_fork_is_removed() -> None:
    centre = FORK + 0.1 * SIDE
    tips = [centre + d for d in (np.array([0.03, 0.0, 0.0]), np.array([-0.02, 0.0, 0.03]),
                                 np.array([0.0, 0.03, -0.02]))]
    skel = _tree_with_side(tips)
    parent = np.array(skel.parent)
    parent[30:] = 13  # each tip its own single-node chain from the fork
    kept = [*range(29), 30, 31, 32]
    skel = Skeleton(skel.nodes[kept], parent[kept])
    cloud = np.concatenate([_wood(1), leaf_ball(centre, seed=4)])
    cut = cut_leaf_clusters(skel, cloud, CFG, 0.082)
    assert cut.removed_chains == 1 and cut.removed_nodes == 3 and cut.skeleton.size == 29


def test_a_forked_twig_is_kept() -> None:
    tips = [FORK + np.array([0.02, 0.1, 0.06]), FORK + np.array([-0.02, 0.08, 0.09])]
    twigs = np.concatenate([tube(FORK, t, 0.004, 300, seed=4 + k)
                            for k, t in enumerate(tips)])
    skel = _tree_with_side(tips)
    cut = cut_leaf_clusters(skel, np.concatenate([_wood(3), twigs]), CFG, 0.082)
    assert cut.removed_chains == 0 and cut.skeleton is skel


def test_off_when_extent_is_zero() -> None:
    centre = FORK + 0.1 * SIDE
    tips = [centre + np.array([0.03, 0.0, 0.0]), centre + np.array([0.0, 0.03, 0.0])]
    skel = _tree_with_side(tips)
    cloud = np.concatenate([_wood(1), leaf_ball(centre, seed=2)])
    off = AnalysisConfig(leaf_cluster_max_extent=0.0)
    assert cut_leaf_clusters(skel, cloud, off, 0.082).removed_nodes == 0
    assert cut_leaf_clusters(skel, cloud, CFG, 0.082).removed_nodes == 3


def test_a_broom_forking_off_the_trunk_is_kept() -> None:
    """Leaves hang from laterals: what parts from the trunk is wood, however scattered."""
    tips = [TOP + np.array([0.0, 0.08, 0.02]), TOP + np.array([0.0, 0.06, 0.06])]
    skel = _tree_with_side(tips)
    parent = np.array(skel.parent)
    parent[29] = 8  # the side chain leaves the trunk's top
    skel = Skeleton(skel.nodes, parent)
    cloud = np.concatenate([_wood(1), leaf_ball(TOP + np.array([0.0, 0.08, 0.03]), 2)])
    assert cut_leaf_clusters(skel, cloud, CFG, 0.082).removed_nodes == 0


def test_a_broom_on_the_main_axis_is_kept() -> None:
    """The longest path from the root (here the longer primary; a leader) keeps its side
    chains: there the bases of branches meet, not leaves."""
    on_axis = np.array(_tree_with_side([FORK]).nodes[23])  # the longer primary, 0.28 m out
    centre = on_axis + 0.1 * SIDE
    tips = [centre + np.array([0.03, 0.0, 0.0]), centre + np.array([0.0, 0.03, 0.0])]
    skel = _tree_with_side(tips)
    parent = np.array(skel.parent)
    parent[29] = 23
    nodes = np.array(skel.nodes)
    nodes[29] = (on_axis + centre) / 2
    skel = Skeleton(nodes, parent)
    cloud = np.concatenate([_wood(1), leaf_ball(centre, seed=2)])
    assert cut_leaf_clusters(skel, cloud, CFG, 0.082).removed_nodes == 0


def _ending_in_broom(first_nodes: int) -> tuple[Skeleton, np.ndarray]:
    """_tree_with_side's skeleton with the first primary cut to `first_nodes` nodes, its
    last one forking into its own short continuation and a broom in leaves that goes on
    farther; and the cloud (the primary's points as far as its nodes go)."""
    full = _tree_with_side([FORK])
    keep = [*range(9 + first_nodes), *range(19, 29)]
    index = {old: new for new, old in enumerate(keep)}
    nodes = [full.nodes[v] for v in keep]
    parent = [index.get(int(full.parent[v]), -1) for v in keep]
    last = index[8 + first_nodes]
    nodes.append(full.nodes[8 + first_nodes] + 0.03 * OUT)  # its own end, 3 cm on
    parent.append(last)
    centre = full.nodes[8 + first_nodes] + 0.09 * OUT + 0.03 * SIDE
    nodes.append((full.nodes[8 + first_nodes] + centre) / 2)
    parent.append(last)
    for d in (np.array([0.03, 0.0, 0.0]), np.array([0.0, 0.03, 0.0])):
        nodes.append(centre + d)
        parent.append(len(keep) + 1)  # from the broom's first node
    length = 0.06 * first_nodes
    back = OUT * np.array([-1.0, 1.0, 1.0])
    cloud = np.concatenate([tube(np.zeros(3), TOP, 0.03, 2000, 1),
                            tube(TOP, TOP + length * OUT, 0.015, int(2500 * length), 2),
                            tube(TOP, TOP + 0.7 * back, 0.015, 1700, 3),
                            leaf_ball(centre, seed=2)])
    return Skeleton(np.array(nodes), np.array(parent)), cloud


def test_a_short_branch_forking_at_its_end_is_kept() -> None:
    """A chain that goes on farther than the branch beside it is that branch's own end:
    on a short branch (a young tree's primary and its lateral) it stays, however
    scattered its points; far out on a long one it is taken."""
    short, cloud = _ending_in_broom(3)  # the fork 0.18 m out from the main axis
    assert cut_leaf_clusters(short, cloud, CFG, 0.082).removed_nodes == 0
    long, cloud = _ending_in_broom(7)  # 0.42 m out
    assert cut_leaf_clusters(long, cloud, CFG, 0.082).removed_nodes == 3


def test_a_grown_tree_keeps_its_wood() -> None:
    tree = jujube_tree()
    wood = sample_cloud(tree, seed=7, density=60_000)
    skel = grow_skeleton(wood)
    cut = cut_leaf_clusters(skel, wood, CFG, 0.082)
    assert cut.removed_nodes == 0 and cut.skeleton is skel
