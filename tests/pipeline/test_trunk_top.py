"""An open-center trunk ends where its top primary leaves the trunk's line, not at the
last side primary's fork below (pipeline/trunk_top.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton
from tests.pipeline.chain_skeleton import ChainSkeleton

TOP = 0.60  # m: where the trunk ends and the top primary leaves it
SIDE = 0.42  # m: where the side primaries leave


def _direction(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])


def _tree(top_elevation_deg: float) -> ChainSkeleton:
    """A vertical trunk to TOP; two 0.8 m side primaries leave it at SIDE (45 deg up),
    and a 1.0 m top primary leaves at TOP, `top_elevation_deg` above the horizontal."""
    b = ChainSkeleton()
    side_fork = b.chain(0, np.array([0.0, 0.0, SIDE]))
    for az in (0.0, 140.0):
        b.chain(side_fork, b.nodes[side_fork] + 0.8 * _direction(45.0, az))
    top = b.chain(side_fork, np.array([0.0, 0.0, TOP]))
    b.chain(top, b.nodes[top] + 1.0 * _direction(top_elevation_deg, 250.0))
    return b


def _top_primary(structure):  # the primary rising most steeply
    return max(structure.primaries,
               key=lambda br: float(br.polyline[-1][2] - br.polyline[0][2]))


@pytest.mark.parametrize("elevation", [65.0, 72.0])
def test_the_trunk_goes_on_to_where_the_steep_top_primary_leaves_it(elevation: float) -> None:
    skel = _tree(elevation).skeleton(trunk_radius=0.035)
    # The least-turn walk runs up the steep top primary (18-25 deg off the trunk), so
    # the length cap cuts it back to the side fork: the paper's walk alone ends there.
    off = analyse_skeleton(skel, AnalysisConfig(trunk_top_max_rise=0.0))
    assert skel.nodes[off.trunk[-1]][2] == pytest.approx(SIDE, abs=0.01)
    assert _top_primary(off).length == pytest.approx(1.0 + TOP - SIDE, abs=0.03)

    on = analyse_skeleton(skel, AnalysisConfig())
    assert skel.nodes[on.trunk[-1]][2] == pytest.approx(TOP, abs=0.025)
    top = _top_primary(on)
    assert top.length == pytest.approx(1.0, abs=0.03)
    # ... so its cut sits at 2/3 of its own length, not (TOP - SIDE)/3 short of that.
    cut = next(p for p in on.pruning_points if p.branch_id == top.id)
    true_cut = np.array([0.0, 0.0, TOP]) + (2.0 / 3.0) * _direction(elevation, 250.0)
    assert float(np.linalg.norm(cut.position - true_cut)) < 0.03
    # The side primaries keep their beginnings and lengths.
    sides = [br for br in on.primaries if br is not top]
    assert len(sides) == 2
    for br in sides:
        assert br.polyline[0][2] == pytest.approx(SIDE, abs=0.01)
        assert br.length == pytest.approx(0.8, abs=0.03)


def test_a_top_primary_that_goes_on_along_the_trunk_keeps_the_top() -> None:
    # Rising within 5 deg of the trunk's line there is no definite place it leaves.
    skel = _tree(86.0).skeleton(trunk_radius=0.035)
    on = analyse_skeleton(skel, AnalysisConfig())
    off = analyse_skeleton(skel, AnalysisConfig(trunk_top_max_rise=0.0))
    assert on.trunk == off.trunk


def test_the_trunk_does_not_go_on_past_a_branch_leaving_it() -> None:
    # A 30 cm lateral leaving the top primary's stretch along the trunk 8 cm above the
    # side fork: a branch leaves there, so the trunk's way up stops at that node.
    b = _tree(65.0)
    at = int(np.argmin([abs(n[2] - (SIDE + 0.08)) + 10 * np.hypot(n[0], n[1])
                        for n in b.nodes]))
    b.chain(at, b.nodes[at] + 0.3 * _direction(20.0, 60.0))
    on = analyse_skeleton(b.skeleton(trunk_radius=0.035), AnalysisConfig())
    assert b.nodes[on.trunk[-1]][2] <= SIDE + 0.08 + 1e-6


def test_a_central_leader_tree_is_left_alone() -> None:
    skel = _tree(65.0).skeleton(trunk_radius=0.035)
    cfg = AnalysisConfig(form="central-leader")
    from dataclasses import replace

    assert (analyse_skeleton(skel, cfg).trunk
            == analyse_skeleton(skel, replace(cfg, trunk_top_max_rise=0.0)).trunk)
