"""Pruning points moved onto the wood the cloud shows (pipeline/cut_on_wood.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pipeline.cut_on_wood import cut_on_wood_shift, place_cuts_on_wood
from pipeline.pruning_flags import PULLED_PATH, _moved_cut_reason
from pipeline.skeleton_analysis import AnalysisConfig, Branch, PruningPoint, TreeStructure
from tests.pipeline.seen_branch import cut_along_x, seen_half_branch

RADIUS = 0.01


def _half_cylinder(radius: float = RADIUS, seed: int = 0) -> np.ndarray:
    return seen_half_branch(radius, seed)


def _cut(position: tuple[float, float, float], radius: float | None = RADIUS,
         pid: int = 0) -> PruningPoint:
    return cut_along_x(position, radius, pid, edge_fraction=0.25)


def _axis_distance(p: np.ndarray) -> float:
    return float(np.hypot(p[1], p[2] - 1.0))


@pytest.mark.parametrize("off", [(0.0, 0.03), (0.0, -0.035), (0.025, 0.02)])
def test_a_cut_beside_the_seen_wood_is_moved_onto_it_across_the_branch(
        off: tuple[float, float]) -> None:
    # Hard sets: where growth pulled the path toward a lateral or leaves, the cut sat 1-4
    # cm beside a primary whose wood the cloud shows right there.
    points = _half_cylinder()
    cut = _cut((0.0, off[0], 1.0 + off[1]))
    shift = cut_on_wood_shift(cut, points, AnalysisConfig())
    assert shift is not None
    moved = cut.position + shift
    assert abs(shift[0]) < 1e-12  # across the branch only: its place along it stays
    assert _axis_distance(moved) <= RADIUS + 0.002  # on the wood, within a radius of the axis
    assert moved[1] < 0.0  # on the side the camera saw


@pytest.mark.parametrize("off", [(0.0, 0.0), (0.0, 0.008), (-0.006, 0.0)])
def test_a_cut_on_the_wood_stays_where_it_is(off: tuple[float, float]) -> None:
    # A cut on the axis has the seen side's median about 0.6 radii away: not moved, so
    # the skeleton's centred position (7 mm from the true axis at the median) is kept.
    cut = _cut((0.0, off[0], 1.0 + off[1]))
    assert cut_on_wood_shift(cut, _half_cylinder(), AnalysisConfig()) is None


def test_nothing_is_moved_without_seen_wood_a_radius_or_when_turned_off() -> None:
    points = _half_cylinder()
    beside = (0.0, 0.0, 1.03)
    hole = points[np.abs(points[:, 0]) > 0.02]  # a 4 cm hole in the view at the cut
    assert cut_on_wood_shift(_cut(beside), hole, AnalysisConfig()) is None
    assert cut_on_wood_shift(_cut(beside, radius=None), points, AnalysisConfig()) is None
    assert cut_on_wood_shift(_cut(beside), points,
                             AnalysisConfig(cut_on_wood_margin=-1.0)) is None
    # Wood farther than the reach (3 radii, at least 4 cm) is not this branch's.
    assert cut_on_wood_shift(_cut((0.0, 0.0, 1.06)), points, AnalysisConfig()) is None


def test_a_lateral_beside_the_cut_does_not_pull_it_off_the_primary() -> None:
    # A lateral's base 2.5 cm beside the primary at the cut: the median of the slab
    # stays on the primary's wood, which holds most of the slab's points.
    rng = np.random.default_rng(3)
    primary = _half_cylinder()
    t = rng.uniform(0.0, 0.08, 80)
    lateral = np.c_[np.full(80, 0.002), -0.005 - 0.3 * t, 1.025 + t]
    lateral += rng.normal(0.0, 0.001, lateral.shape)
    points = np.vstack([primary, lateral])
    cut = _cut((0.0, -0.01, 1.03))  # pulled up toward the lateral
    shift = cut_on_wood_shift(cut, points, AnalysisConfig())
    assert shift is not None
    assert _axis_distance(cut.position + shift) <= RADIUS + 0.003


def test_place_cuts_on_wood_moves_only_the_cuts_beside_the_wood() -> None:
    points = _half_cylinder()
    branch = Branch(1, "primary", (0, 1), 0.8, np.array([[-0.4, 0, 1.0], [0.4, 0, 1.0]]))
    on, beside = _cut((0.0, 0.0, 1.0), pid=0), _cut((0.01, 0.0, 1.03), pid=1)
    structure = TreeStructure(labels=("trunk", "primary"), trunk=(0,), beginning_points=(0,),
                              branches=(branch, branch), pruning_points=(on, beside),
                              rejected=())
    out, moved = place_cuts_on_wood(structure, points, AnalysisConfig())
    assert list(moved) == [1] and 0.02 < float(np.linalg.norm(moved[1])) < 0.04
    assert out.pruning_points[0] is on
    new = out.pruning_points[1]
    assert new.position[0] == pytest.approx(0.01)
    assert (new.edge, new.edge_fraction, new.distance_from_branch_start) == (
        beside.edge, beside.edge_fraction, beside.distance_from_branch_start)
    assert _axis_distance(new.position) <= RADIUS + 0.002
    # Nothing to move: the same structure back.
    same, none = place_cuts_on_wood(out, points, AnalysisConfig())
    assert not none and same is out


def test_a_cut_moved_beyond_the_tolerance_is_flagged_in_words() -> None:
    cfg = AnalysisConfig()  # tolerance: the radius (1 cm) + flag_off_wood_margin (1 cm)
    assert _moved_cut_reason(None, RADIUS, cfg) is None
    assert _moved_cut_reason(np.array([0.0, 0.0, 0.015]), RADIUS, cfg) is None
    reason = _moved_cut_reason(np.array([0.0, 0.014, 0.018]), RADIUS, cfg)
    assert reason is not None and "2.3 cm beside the wood" in reason and "moved" in reason
    assert _moved_cut_reason(np.array([0.0, 0.0, 0.03]), RADIUS,
                             AnalysisConfig(flag_off_wood_margin=0.0)) is None


def _flagged_cut(points: np.ndarray, position: tuple[float, float, float]
                 ) -> tuple[PruningPoint, PruningPoint]:
    """(the cut as moved, as flagged) through the whole analysis step on a straight
    primary along x whose seen side is `points`."""
    from pipeline.pruning_flags import flag_pruning_points
    from pipeline.skeleton_fit import fit_points
    from pipeline.space_colonization import Skeleton

    nodes = np.c_[np.linspace(-0.1, 0.1, 6), np.zeros(6), np.full(6, 1.0)]
    nodes[:, 1:] += np.asarray(position[1:]) - np.array([0.0, 1.0])  # the path's offset
    skeleton = Skeleton(nodes=nodes, parent=np.arange(-1, 5))
    branch = Branch(1, "primary", tuple(range(6)), 0.2, nodes)
    cut = replace(_cut(position), edge=(2, 3), edge_fraction=0.5)
    structure = TreeStructure(labels=("trunk",) + ("primary",) * 5, trunk=(0,),
                              beginning_points=(0,), branches=(branch, branch),
                              pruning_points=(cut,), rejected=())
    cfg = AnalysisConfig()
    moved_structure, moved = place_cuts_on_wood(structure, points, cfg)
    fit = fit_points(skeleton, points, 0.082)
    flagged = flag_pruning_points(moved_structure, skeleton, points, fit, 0.082, None, cfg,
                                  moved_cuts=moved)
    return moved_structure.pruning_points[0], flagged.pruning_points[0]


def test_a_cut_within_the_tolerance_stays_unflagged_and_one_beyond_is_moved_and_flagged(
        ) -> None:
    # Hard tree 463 (OK): its cut sat 1.3 cm from its 8 mm primary's seen wood, inside the
    # "on the branch" tolerance (radius + 1 cm): it stays where the path put it, with no
    # flag (moved silently, such a cut could land on a lateral: hard tree 7 with 1 % of
    # its points dropped). A cut 3.5 cm off is moved onto the wood and flagged
    # pulled_path, once, with the words of the move.
    points = _half_cylinder()
    near, near_flagged = _flagged_cut(points, (0.0, 0.0, 1.015))
    assert np.allclose(near.position, (0.0, 0.0, 1.015))
    assert PULLED_PATH not in near_flagged.flags
    far, far_flagged = _flagged_cut(points, (0.0, 0.0, 1.035))
    assert _axis_distance(far.position) <= RADIUS + 0.002
    assert far_flagged.flags.count(PULLED_PATH) == 1
    assert any("moved onto that wood" in r for r in far_flagged.flag_reasons)


@pytest.mark.parametrize("off", [0.012, 0.018, 0.022, 0.026, 0.03, 0.034, -0.02, -0.03])
def test_every_moved_cut_is_flagged(off: float) -> None:
    # The default margin is the flag's tolerance: no cut moves without saying so.
    moved, flagged = _flagged_cut(_half_cylinder(), (0.0, 0.0, 1.0 + off))
    was_moved = not np.allclose(moved.position, (0.0, 0.0, 1.0 + off))
    assert was_moved or abs(off) < 0.03  # 3 cm off a 1 cm branch's seen side: moved
    if was_moved:
        assert PULLED_PATH in flagged.flags
        assert any("moved onto that wood" in r for r in flagged.flag_reasons)
    assert AnalysisConfig().cut_on_wood_margin >= AnalysisConfig().flag_off_wood_margin
