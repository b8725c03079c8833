"""A primary's path that runs on, past its highest point, down into wood getting thicker
(another tree's branch met at this one's tip), down across an occlusion gap (a
neighbour's crown, hard trees 15 and 45), or along a dead-straight level run (a trellis
wire, hard trees 18, 20, 27) ends before it and is flagged; a drooping primary that thins,
one ending in a thick blob, one drooping after a gap by less than tail_min_descent and a
level primary that curves are kept whole."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.cylinder_mesh import MeshConfig
from pipeline.foreign_tail import bridged_descent, foreign_tail, level_run_start, path_end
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


def test_running_down_into_thickening_wood_that_thins_again_ends_the_primary() -> None:
    # Hard tree 45 with 1 % of its points dropped: past the apex the path ran 56 cm down
    # a neighbour's branch thickening from 5 to 20 mm, then on into that tree's thinner
    # wood; judged at its end (4 mm) it was no thicker than at the apex.
    skel, tip, first_tail = _skeleton(DOWN, 0.64)
    n = skel.size - first_tail - 20
    k = int(0.7 * n)
    tail = np.concatenate([np.linspace(0.003, 0.02, k), np.linspace(0.018, 0.003, n - k)])
    st = analyse_skeleton(skel, measured_radius=_radii(skel, tip, tail))
    branch = next(b for b in st.primaries if tip in b.nodes)
    assert branch.nodes[-1] == tip
    assert branch.tail_cut == pytest.approx(0.64, abs=0.02)


@pytest.mark.parametrize("case", ["thins", "blob at the end", "level"])
def test_a_drooping_or_level_primary_is_kept_whole(case: str) -> None:
    # "level": nearly level (5 degrees up), so not a wire (test_a_wire_...).
    direction = np.array([1.0, 0.0, math.tan(math.radians(5.0))]) if case == "level" else DOWN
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


def test_a_dead_straight_level_run_past_a_primary_tip_is_a_wire() -> None:
    skel, tip, first_tail = _skeleton(np.array([1.0, 0.0, 0.0]), 0.4)
    # The premise: with the test off the path runs on along the wire.
    off = analyse_skeleton(skel, AnalysisConfig(wire_min_length=0.0))
    branch = next(b for b in off.primaries if tip in b.nodes)
    assert first_tail in branch.nodes and branch.tail_cut == 0.0
    st = analyse_skeleton(skel, measured_radius=np.full(skel.size, 0.004))
    branch = next(b for b in st.primaries if tip in b.nodes)
    assert branch.nodes[-1] == tip  # ended where the level run begins
    assert branch.tail_cut == pytest.approx(0.4, abs=0.02)
    assert "level" in branch.tail_reason
    # A limb that thick (3 cm measured along the run) is no wire: kept whole.
    thick = analyse_skeleton(skel, measured_radius=np.full(skel.size, 0.03))
    assert next(b for b in thick.primaries if tip in b.nodes).tail_cut == 0.0


def test_a_primary_that_came_down_to_a_wire_ends_at_its_highest_point() -> None:
    # From the primary's tip 30 cm down at 40 degrees, then 40 cm along a level wire.
    trunk = _chain(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.4)
    first = _chain(trunk[-1], np.array([1.0, 0.0, 1.0]), 0.6)
    down = _chain(first[-1], DOWN, 0.44)
    wire = _chain(down[-1], np.array([0.0, 1.0, 0.0]), 0.4)
    other = _chain(trunk[-1], np.array([-1.0, 0.0, 1.0]), 0.8)
    nodes = np.vstack([np.zeros(3), trunk, first, down, wire, other])
    parent = np.arange(-1, len(nodes) - 1)
    parent[len(nodes) - len(other)] = len(trunk)
    st = analyse_skeleton(Skeleton(nodes, parent))
    tip = len(trunk) + len(first)
    branch = next(b for b in st.primaries if tip in b.nodes)
    assert branch.nodes[-1] == tip
    assert "came" in branch.tail_reason and "down to a dead-straight level run" in \
        branch.tail_reason


def test_a_level_primary_that_curves_is_kept_whole() -> None:
    # Level, but bending sideways on a 0.25 m radius: every 20 cm of it is more than
    # wire_max_offset (1 cm) from straight. (On a 0.5 m radius its last 20 cm are within
    # 1 cm of a line: that end is taken for a wire, flagged.)
    trunk = _chain(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.4)
    first = _chain(trunk[-1], np.array([1.0, 0.0, 1.0]), 0.6)
    angles = np.linspace(0.0, 1.6, 11)[1:]  # 0.4 m of arc
    bend = first[-1] + 0.25 * np.stack([np.sin(angles), 1.0 - np.cos(angles),
                                        np.zeros_like(angles)], axis=1)
    other = _chain(trunk[-1], np.array([-1.0, 0.0, 1.0]), 0.8)
    nodes = np.vstack([np.zeros(3), trunk, first, bend, other])
    parent = np.arange(-1, len(nodes) - 1)
    parent[len(nodes) - len(other)] = len(trunk)
    st = analyse_skeleton(Skeleton(nodes, parent))
    branch = next(b for b in st.primaries if len(trunk) + len(first) in b.nodes)
    assert branch.tail_cut == 0.0
    assert branch.nodes[-1] == len(trunk) + len(first) + len(bend)


def _bridged(skel: Skeleton, nodes: list[int]) -> Skeleton:
    mask = np.zeros(skel.size, dtype=bool)
    mask[nodes] = True
    return Skeleton(skel.nodes, skel.parent, bridged=mask)


def test_coming_down_past_a_bridged_gap_ends_the_primary_before_the_gap() -> None:
    skel, tip, first_tail = _skeleton(DOWN, 0.64)
    kept_whole = analyse_skeleton(skel)  # thinning, no gap: a drooping primary
    assert next(b for b in kept_whole.primaries if tip in b.nodes).tail_cut == 0.0
    st = analyse_skeleton(_bridged(skel, [first_tail, first_tail + 1]))
    branch = next(b for b in st.primaries if tip in b.nodes)
    assert branch.nodes[-1] == tip
    assert branch.tail_cut == pytest.approx(0.64, abs=0.02)
    assert "occlusion gap" in branch.tail_reason


def test_a_short_droop_after_a_gap_or_a_gap_below_the_top_is_kept() -> None:
    cfg = AnalysisConfig()
    skel, tip, first_tail = _skeleton(DOWN, 0.2)  # 13 cm down: under tail_min_descent
    path = list(range(tip - 14, skel.size - 20))
    bridged = np.zeros(skel.size, dtype=bool)
    bridged[first_tail] = True
    assert bridged_descent(skel.nodes, path, bridged, cfg) is None
    skel, tip, first_tail = _skeleton(DOWN, 0.64)
    path = list(range(tip - 14, skel.size - 20))
    low_gap = np.zeros(skel.size, dtype=bool)
    low_gap[tip - 10] = True  # a gap in the primary's rising part, 24 cm before its top
    assert bridged_descent(skel.nodes, path, low_gap, cfg) is None


def test_level_run_start_finds_a_long_straight_level_end() -> None:
    cfg = AnalysisConfig()
    rise = np.stack([np.linspace(0, 0.3, 8), np.zeros(8), np.linspace(0, 0.3, 8)], axis=1)
    level = rise[-1] + np.stack([np.linspace(0.04, 0.32, 8), np.zeros(8), np.zeros(8)], axis=1)
    nodes = np.vstack([rise, level])
    assert level_run_start(nodes, list(range(len(nodes))), cfg) == 7  # rise[-1]: the run's start
    short = nodes[:11]  # 12 cm of level: under wire_min_length
    assert level_run_start(short, list(range(len(short))), cfg) is None
    on = np.vstack([nodes, nodes[-1] + [[0.0, 0.04, 0.04], [0.0, 0.08, 0.08]]])
    assert level_run_start(on, list(range(len(on))), cfg) is None  # rises again: not its end
    assert level_run_start(nodes, list(range(len(nodes))),
                           AnalysisConfig(wire_min_length=0.0)) is None


def test_a_big_trees_droop_after_a_gap_is_kept() -> None:
    # 41 cm down past the top after a gap: a jujube's primary is ended; on a tree whose
    # skeleton was scaled 2x (a big trunk), 41 cm is under the scaled 50 cm: kept.
    skel, tip, first_tail = _skeleton(DOWN, 0.64)
    path = list(range(tip - 14, skel.size - 20))
    bridged = np.zeros(skel.size, dtype=bool)
    bridged[first_tail] = True
    cfg = AnalysisConfig()
    assert path_end(skel.nodes, path, None, bridged, cfg) is not None
    assert path_end(skel.nodes, path, None, bridged, cfg, scale=2.0) is None
