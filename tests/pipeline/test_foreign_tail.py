"""A primary's path that runs on, past its highest point, down into wood getting thicker
(another tree's branch met at this one's tip, hard tree 45) ends at its highest point and
is flagged; a drooping primary that thins, or one ending in a thick blob, is kept whole."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.cylinder_mesh import MeshConfig
from pipeline.foreign_tail import foreign_tail
from pipeline.pipe_model import ModelConfig
from pipeline.pruning_flags import FAR_END_UNSEEN
from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton
from pipeline.space_colonization import Skeleton, SkeletonConfig
from pipeline.tree_analysis import analyse_tree
from tests.pipeline.synthetic_tree import TrueTree, _branch, jujube_tree, sample_cloud

STEP = 0.04


def _chain(start: np.ndarray, direction: np.ndarray, length: float) -> np.ndarray:
    d = direction / np.linalg.norm(direction)
    return start + STEP * np.outer(np.arange(1, round(length / STEP) + 1), d)


def _skeleton(tail_direction: np.ndarray, tail_length: float) -> tuple[Skeleton, int, int]:
    """Trunk 0.4 m, a primary 0.6 m at 45 deg from its top, another 0.8 m the other way,
    and `tail_length` m on from the first primary's tip. Returns the skeleton, the first
    primary's tip node and the tail's first node."""
    trunk = _chain(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.4)
    first = _chain(trunk[-1], np.array([1.0, 0.0, 1.0]), 0.6)
    tail = _chain(first[-1], tail_direction, tail_length)
    other = _chain(trunk[-1], np.array([-1.0, 0.0, 1.0]), 0.8)
    nodes = np.vstack([np.zeros(3), trunk, first, tail, other])
    n_t, n_f, n_l = len(trunk), len(first), len(tail)
    parent = np.arange(-1, len(nodes) - 1)
    parent[1 + n_t + n_f + n_l] = n_t  # the other primary from the trunk's top
    return Skeleton(nodes, parent), n_t + n_f, n_t + n_f + 1


def _radii(skel: Skeleton, tip: int, tail_radii: np.ndarray) -> np.ndarray:
    r = np.full(skel.size, 0.008)
    r[: 11] = 0.035
    r[tip + 1: tip + 1 + len(tail_radii)] = tail_radii
    return r


DOWN = np.array([1.0, 0.0, -math.tan(math.radians(40.0))])


def test_running_down_into_thickening_wood_ends_the_primary() -> None:
    skel, tip, first_tail = _skeleton(DOWN, 0.64)
    n = skel.size - first_tail - 20  # the tail's nodes
    measured = _radii(skel, tip, np.linspace(0.003, 0.02, n))
    # The premise: without the measured radii the path runs down the tail.
    plain = analyse_skeleton(skel)
    assert any(first_tail in b.nodes for b in plain.primaries)
    st = analyse_skeleton(skel, measured_radius=measured)
    branch = next(b for b in st.primaries if tip in b.nodes)
    assert branch.nodes[-1] == tip
    assert branch.tail_cut == pytest.approx(0.64, abs=0.02)
    assert branch.length == pytest.approx(0.6, abs=0.02)


@pytest.mark.parametrize("case", ["thins", "blob at the end", "level"])
def test_a_drooping_or_level_primary_is_kept_whole(case: str) -> None:
    direction = np.array([1.0, 0.0, 0.0]) if case == "level" else DOWN
    skel, tip, first_tail = _skeleton(direction, 0.64)
    n = skel.size - first_tail - 20
    tail = np.linspace(0.006, 0.003, n)  # a drooping tip thins
    if case == "blob at the end":
        tail[-2:] = 0.025  # dead leaves on its tip: a jump, not a steady thickening
    if case == "level":
        tail = np.linspace(0.003, 0.02, n)  # thickening but not coming down
    st = analyse_skeleton(skel, measured_radius=_radii(skel, tip, tail))
    branch = next(b for b in st.primaries if tip in b.nodes)
    assert branch.tail_cut == 0.0
    assert branch.nodes[-1] == skel.size - 21  # the tail's last node


def test_the_rule_needs_measured_radii() -> None:
    skel, tip, _ = _skeleton(DOWN, 0.64)
    radii = np.full(skel.size, np.nan)
    assert foreign_tail(skel.nodes, list(range(tip - 14, skel.size - 20)), radii,
                        AnalysisConfig()) is None


def test_a_neighbours_branch_met_at_a_primary_tip_is_cut_off_in_the_cloud() -> None:
    # The cloud: the synthetic jujube, and from 4 cm past the tip of its first primary a
    # neighbour's branch seen from its own tip, coming down 50 cm and thickening from 4 to
    # 22 mm.
    tree = jujube_tree()
    primary = tree.of_kind("primary")[0]
    tip = primary.axis[-1]
    ahead = primary.axis[-1] - primary.axis[-2]
    ahead[2] = 0.0
    ahead /= np.linalg.norm(ahead)
    start = tip + 0.04 * ahead
    axis = np.array([start + s * (math.cos(math.radians(45)) * ahead
                                  + np.array([0, 0, -math.sin(math.radians(45))]))
                     for s in np.linspace(0.0, 0.75, 12)])
    neighbour = _branch("lateral", axis, 0.004, 0.022)
    cloud = sample_cloud(TrueTree((*tree.branches, neighbour)), seed=5, density=80_000)
    result = analyse_tree(cloud, SkeletonConfig(), AnalysisConfig(), ModelConfig(),
                          MeshConfig(alpha_shape=False))
    low = result.skeleton.nodes[:, 2] < tip[2] - 0.25  # the neighbour's lower part
    far = np.linalg.norm(result.skeleton.nodes[:, :2] - tip[:2], axis=1) > 0.15
    assert (low & far).any()  # the premise: the skeleton grew down the neighbour's branch
    branch = max(result.structure.primaries,
                 key=lambda b: -float(np.linalg.norm(b.polyline[-1] - tip)))
    assert float(np.linalg.norm(branch.polyline[-1] - tip)) < 0.08
    assert branch.tail_cut > 0.3
    point = next(p for p in result.structure.pruning_points if p.branch_id == branch.id)
    assert FAR_END_UNSEEN in point.flags
