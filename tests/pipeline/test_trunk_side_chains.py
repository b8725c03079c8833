"""A thick trunk grown as two parallel chains: the chain on the trunk's surface is trunk,
not a primary (hard trees 19, 40, 48 had such a 'primary' starting at the trunk's foot);
a primary it leads into starts where it leaves the trunk, flagged shared_base."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.pruning_flags import SHARED_BASE, flag_pruning_points
from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton
from pipeline.skeleton_fit import fit_points
from pipeline.space_colonization import Skeleton
from tests.pipeline.synthetic_tree import direction

STEP = 0.04
TRUNK_RADIUS = 0.06  # an old tree's trunk


class _Builder:
    def __init__(self) -> None:
        self.nodes: list[np.ndarray] = [np.zeros(3)]
        self.parent: list[int] = [-1]

    def run(self, start: int, direction: np.ndarray, length: float,
            jitter: float = 0.0, seed: int = 0) -> list[int]:
        rng = np.random.default_rng(seed)
        d = direction / np.linalg.norm(direction)
        out, cur = [], start
        for _ in range(round(length / STEP)):
            self.nodes.append(self.nodes[cur] + STEP * d + rng.normal(0.0, jitter, 3))
            self.parent.append(cur)
            cur = len(self.nodes) - 1
            out.append(cur)
        return out

    def node(self, parent: int, position: np.ndarray) -> int:
        self.nodes.append(np.asarray(position, float))
        self.parent.append(parent)
        return len(self.nodes) - 1

    def skeleton(self) -> Skeleton:
        return Skeleton(np.array(self.nodes), np.array(self.parent),
                        parameters={"trunk_radius": TRUNK_RADIUS})


def _old_tree(side_out: float, side_angle_deg: float = 0.0, seed: int = 0
              ) -> tuple[Skeleton, list[int], list[int]]:
    """Trunk 0.68 m along z with two 0.8 m primaries at its top. From its second node a
    chain steps one trunk radius sideways and runs up the trunk's surface (tilted by
    `side_angle_deg` off the trunk's axis) for 0.52 m, to 0.62 m, then leaves at 40 deg
    elevation for `side_out` m (0: it ends on the trunk). Returns the skeleton, the side
    chain's nodes beside the trunk and its nodes off it."""
    b = _Builder()
    trunk = b.run(0, np.array([0.0, 0.0, 1.0]), 0.68, 0.002, seed)
    b.run(trunk[-1], direction(0, 45), 0.80, 0.002, seed + 1)
    b.run(trunk[-1], direction(180, 45), 0.80, 0.002, seed + 2)
    step_out = [b.node(trunk[1], b.nodes[trunk[1]] + np.array([0.0, TRUNK_RADIUS, 0.02]))]
    tilt = math.radians(side_angle_deg)
    up = np.array([0.0, math.sin(tilt), math.cos(tilt)])
    beside = step_out + b.run(step_out[-1], up, 0.52, 0.002, seed + 3)
    off = b.run(beside[-1], direction(90, 40), side_out, 0.002, seed + 4) if side_out else []
    return b.skeleton(), beside, off


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_chain_on_the_trunk_is_no_primary(seed: int) -> None:
    skel, beside, _ = _old_tree(0.0, seed=seed)
    # The premise: without the rule it is a 0.58 m candidate, taken as a primary.
    plain = analyse_skeleton(skel, AnalysisConfig(trunk_side_width=0.0))
    assert len(plain.primaries) == 3
    st = analyse_skeleton(skel)
    assert len(st.primaries) == 2
    assert all(st.labels[v] == "trunk" for v in beside[1:])


@pytest.mark.parametrize("seed", [0, 1])
def test_a_short_branch_off_the_trunk_chain_is_no_primary(seed: int) -> None:
    skel, _, _ = _old_tree(0.24, seed=seed)
    assert len(analyse_skeleton(skel, AnalysisConfig(trunk_side_width=0.0)).primaries) == 3
    st = analyse_skeleton(skel)
    # 0.24 m off the trunk (0.31 m from its axis): under the 50 cm rule and under
    # short_primary_ratio of the 0.8 m primaries (a 0.28 m one, 0.35 m from the axis, is
    # a short primary since the ratio is 0.4)
    assert len(st.primaries) == 2


def test_a_primary_reached_along_the_trunk_starts_where_it_leaves() -> None:
    skel, _, off = _old_tree(0.72)
    st = analyse_skeleton(skel)
    assert len(st.primaries) == 3
    branch = next(b for b in st.primaries if off[-1] in b.nodes)
    assert branch.nodes[1] == off[0]  # the part beside the trunk is not in it
    assert branch.trunk_run == pytest.approx(0.56, abs=0.05)
    assert branch.length == pytest.approx(0.72 + TRUNK_RADIUS, abs=0.04)
    # On the trunk's axis where the primary's line (40 deg elevation from one trunk radius
    # out at 0.62 m) meets it (pipeline.primary_start), the skeleton's trunk node beside.
    assert branch.polyline[0][2] == pytest.approx(0.62 - TRUNK_RADIUS * math.tan(
        math.radians(40.0)), abs=0.03)
    assert np.linalg.norm(branch.polyline[0][:2]) < 0.01
    assert st.labels[branch.nodes[0]] == "trunk"
    points = skel.nodes + np.array([0.0, 0.0, 0.001])  # any cloud: only the flags matter
    flagged = flag_pruning_points(st, skel, points, fit_points(skel, points, 0.08), 0.08)
    point = next(p for p in flagged.pruning_points if p.branch_id == branch.id)
    assert SHARED_BASE in point.flags
    assert any("beside the trunk" in r for r in point.flag_reasons)


def test_a_primary_leaving_the_trunk_chain_is_a_candidate_of_its_own() -> None:
    # The chain beside the trunk leads into one primary (0.72 m off it) and, from a node
    # on the trunk's surface 0.40 m up, a second primary leaves it (fresh tree 99). The
    # chain is trunk, so that branch leaves the trunk: a primary, not a lateral of the
    # first one, starting from the trunk's axis.
    skel, beside, off = _old_tree(0.72)
    b = _Builder()
    b.nodes, b.parent = list(skel.nodes), list(skel.parent)
    fork = beside[9]
    second = b.run(fork, direction(150, 50), 0.70, 0.002, 5)
    skeleton = b.skeleton()
    st = analyse_skeleton(skeleton)
    assert len(st.primaries) == 4
    branch = next(br for br in st.primaries if second[-1] in br.nodes)
    assert branch.nodes[1] == second[0]
    assert st.labels[branch.nodes[0]] == "trunk" and branch.nodes[0] not in beside
    assert np.linalg.norm(skeleton.nodes[branch.nodes[0]][:2]) < 0.01  # on the axis
    assert branch.length == pytest.approx(0.70 + TRUNK_RADIUS, abs=0.05)
    assert all(st.labels[v] == "primary" for v in second)
    first = next(br for br in st.primaries if off[-1] in br.nodes)
    assert not set(second) & set(first.nodes)


def test_a_steep_primary_leaving_low_on_the_trunk_is_kept_whole() -> None:
    # 25 deg off the trunk's axis: it leaves the 1.25 trunk radii sooner than a chain on
    # the trunk's surface would, so it is a primary from its fork.
    skel, beside, _ = _old_tree(0.0, side_angle_deg=25.0)
    b = _Builder()
    b.nodes, b.parent = list(skel.nodes), list(skel.parent)
    far = b.run(beside[-1], direction(90, 65), 0.30)
    st = analyse_skeleton(b.skeleton())
    branch = next(br for br in st.primaries if far[-1] in br.nodes)
    assert branch.trunk_run == 0.0
    assert branch.nodes[:2] == (2, beside[0])  # from its fork on the trunk's second node
