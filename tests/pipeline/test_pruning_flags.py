"""Pruning-point flags: each one produced by a scene that warrants it, none on a clean
tree; the confidence follows the flags."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.pruning_flags import (
    FAR_END_UNSEEN,
    FORK_AMBIGUOUS,
    GAP_BRIDGED,
    Box,
    _near_clutter_cut,
    _off_wood_reason,
    _pulled_path_reason,
    _thick_cut_reason,
    flag_pruning_points,
    taper_ratio,
)
from pipeline.skeleton_analysis import (
    AnalysisConfig,
    Branch,
    PruningPoint,
    TreeStructure,
    analyse_skeleton,
)
from pipeline.skeleton_fit import fit_points
from pipeline.space_colonization import Skeleton, SkeletonConfig, grow_skeleton
from tests.pipeline.seen_branch import cut_along_x, seen_half_branch
from tests.pipeline.synthetic_tree import (
    TrueTree,
    axis_distance,
    direction,
    line_branch,
    sample_cloud,
)
from tests.pipeline.tapered_tree import tapered_tree

# On the worker that holds the grown_trees cache (tests/conftest.py, docs/testing.md).
pytestmark = pytest.mark.xdist_group("grown_trees")

R = SkeletonConfig().search_radius
WIDE = ((-3.0, -3.0, -1.0), (3.0, 3.0, 4.0))


def _flagged(points: np.ndarray, box: Box | None = WIDE,
             edit: Callable[[Skeleton], Skeleton] | None = None,
             grown: Skeleton | None = None) -> tuple[Skeleton, TreeStructure]:
    """Flags on the skeleton grown from `points` (or `grown`, already grown from them)."""
    skel = grow_skeleton(points) if grown is None else grown
    if edit is not None:
        skel = edit(skel)
    st = analyse_skeleton(skel)
    return skel, flag_pruning_points(st, skel, points, fit_points(skel, points, R), R, box)


@pytest.fixture(scope="module")
def clean() -> tuple[np.ndarray, Skeleton, TreeStructure]:
    points = sample_cloud(tapered_tree(), seed=0, density=100_000)
    skel, st = _flagged(points)
    return points, skel, st


def _longest_primary_tip(st: TreeStructure) -> np.ndarray:
    return max(st.primaries, key=lambda b: b.length).polyline[-1]


def test_a_clean_tree_has_no_flag(clean: tuple[np.ndarray, Skeleton, TreeStructure]) -> None:
    _, _, st = clean
    assert len(st.pruning_points) == 3
    for p in st.pruning_points:
        assert p.flags == () and p.flag_reasons == () and p.confidence == 1.0


def test_clean_primaries_taper(clean: tuple[np.ndarray, Skeleton, TreeStructure]) -> None:
    points, skel, st = clean
    fit = fit_points(skel, points, R)
    ratios = [taper_ratio(b, fit) for b in st.primaries]
    # True radii 2.0 -> 0.4 cm: the measured tip is well under the start.
    assert all(r is not None and r < 0.45 for r in ratios), ratios


def test_a_primary_ending_thick_is_far_end_unseen() -> None:
    # jujube_tree's primaries end at 8 mm, tapering only to 40 % of their start: as if the
    # rest were hidden.
    from tests.pipeline.grown_trees import jujube_cloud, jujube_skeleton

    # The cloud and skeleton other modules grow too, made once (grown_trees).
    _, st = _flagged(jujube_cloud(0), grown=jujube_skeleton(0))
    assert all(FAR_END_UNSEEN in p.flags for p in st.pruning_points)
    assert all("thick" in p.flag_reasons[0] for p in st.pruning_points)


def test_a_tip_at_the_pass_through_box_is_far_end_unseen(
        clean: tuple[np.ndarray, Skeleton, TreeStructure]) -> None:
    points, _, st = clean
    tip = _longest_primary_tip(st)
    # Cut the cloud 25 cm inside the longest primary's tip, as a pass-through box would.
    axis = int(np.argmax(np.abs(tip[:2])))
    sign = float(np.sign(tip[axis]))
    limit = tip[axis] - sign * 0.25
    lo, hi = [-3.0, -3.0, -1.0], [3.0, 3.0, 4.0]
    (hi if sign > 0 else lo)[axis] = limit
    box = (tuple(lo), tuple(hi))
    inside = np.all((points >= lo) & (points <= hi), axis=1)
    _, cut = _flagged(points[inside], box)
    flagged = [p for p in cut.pruning_points if FAR_END_UNSEEN in p.flags]
    assert len(flagged) == 1
    assert "pass-through box" in flagged[0].flag_reasons[0]
    assert flagged[0].confidence < 1.0
    assert all(p.flags == () for p in cut.pruning_points if p is not flagged[0])


def test_unreached_points_beyond_a_tip_are_far_end_unseen(
        clean: tuple[np.ndarray, Skeleton, TreeStructure]) -> None:
    points, _, st = clean
    branch = max(st.primaries, key=lambda b: b.length)
    tree = tapered_tree()
    primary = min(tree.of_kind("primary"),
                  key=lambda b: float(np.linalg.norm(b.axis[-1] - branch.polyline[-1])))
    # Hide 14 cm of the primary at 55-69 % of its length (behind another branch): the
    # skeleton stops at the gap; the far part stays in the cloud, unreached.
    gap_a = primary.point_at(0.55 * primary.length)
    gap_b = primary.point_at(0.69 * primary.length)
    d = gap_b - gap_a
    t = np.clip((points - gap_a) @ d / (d @ d), -1.0, 2.0)
    near_axis = np.linalg.norm(points - (gap_a + t[:, None] * d), axis=1) < 0.05
    hidden = near_axis & (t >= 0.0) & (t <= 1.0)
    _, cut = _flagged(points[~hidden])
    on = [p for p in cut.pruning_points
          if axis_distance(TrueTree((primary,)), p.position[None])[0][0] < 0.05]
    assert len(on) == 1
    if GAP_BRIDGED in on[0].flags:  # a skeleton that bridges the gap says so instead
        return
    assert FAR_END_UNSEEN in on[0].flags
    assert "unreached points" in on[0].flag_reasons[0]


def test_bridged_nodes_flag_their_branch_only(
        clean: tuple[np.ndarray, Skeleton, TreeStructure]) -> None:
    points, skel, st = clean
    branch = st.primaries[0]
    mask = np.zeros(skel.size, dtype=bool)
    mask[branch.nodes[len(branch.nodes) // 2]] = True
    _, out = _flagged(points, edit=lambda s: replace(s, bridged=mask))
    for p in out.pruning_points:
        mine = out.branches[p.branch_id].nodes[-1] == branch.nodes[-1]
        assert (GAP_BRIDGED in p.flags) == mine
    # No bridging information (None) or none bridged: no flag.
    _, none = _flagged(points, edit=lambda s: replace(s, bridged=np.zeros(s.size, bool)))
    assert all(GAP_BRIDGED not in p.flags for p in none.pruning_points)


@pytest.mark.parametrize(("offset", "flagged"), [(0.06, True), (0.12, False)])
def test_dead_leaves_left_out_beside_a_primary_flag_it_only(
        clean: tuple[np.ndarray, Skeleton, TreeStructure], offset: float,
        flagged: bool) -> None:
    # Leaves left out of the growth (pipeline/leaf_blobs.py) hide part of the branch they
    # lie beside: within flag_leaf_blob_distance (8 cm) of its path, gap_bridged.
    points, skel, st = clean
    branch = st.primaries[0]
    path = skel.nodes[list(branch.nodes)]
    mid = len(path) // 2
    ahead = path[mid + 1] - path[mid]
    side = np.cross(ahead, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    blob = path[mid] + offset * side + np.random.default_rng(3).normal(0, 0.003, (40, 3))
    blob = blob[np.linalg.norm(blob - path[mid], axis=1) >= offset - 0.005]  # none nearer
    out = flag_pruning_points(st, skel, points, fit_points(skel, points, R), R, WIDE,
                              leaf_blob_points=blob)
    for p in out.pruning_points:
        mine = out.branches[p.branch_id].nodes[-1] == branch.nodes[-1]
        assert (GAP_BRIDGED in p.flags) == (mine and flagged)
        if mine and flagged:
            assert any("dead leaves" in r and "beside it" in r for r in p.flag_reasons)


def test_a_primary_splitting_in_two_equal_arms_is_fork_ambiguous() -> None:
    top = np.array([0.0, 0.0, 0.45])
    trunk = line_branch(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.45, 0.038, 0.032, "trunk", n=6)
    stem = line_branch(top, direction(0, 45), 0.40, 0.020, 0.015, "primary", n=6)
    arms = [line_branch(stem.axis[-1], direction(az, 45), 0.45, 0.012, 0.004, "primary", n=6)
            for az in (35.0, -35.0)]
    other = line_branch(top, direction(180, 45), 0.90, 0.020, 0.004, "primary", n=6)
    points = sample_cloud(TrueTree((trunk, stem, *arms, other)), seed=3, density=100_000)
    _, st = _flagged(points)
    split = [p for p in st.pruning_points if p.position[0] > 0]
    straight = [p for p in st.pruning_points if p.position[0] < 0]
    assert len(split) == 1 and len(straight) == 1
    assert FORK_AMBIGUOUS in split[0].flags
    assert "two continuations" in " ".join(split[0].flag_reasons)
    assert split[0].confidence == pytest.approx(0.6)
    assert straight[0].flags == ()


def _chain_skeleton(paths: list[list[tuple[float, float, float]]],
                    trunk_top: float) -> Skeleton:
    """A trunk from the ground to `trunk_top`, then one chain per path of waypoints from
    its top (4 cm steps), trunk radius 3.7 cm recorded as the skeleton stage measures it."""
    nodes, parent = [np.zeros(3)], [-1]

    def chain(start: int, end: np.ndarray) -> int:
        a = nodes[start]
        n = max(2, int(np.ceil(np.linalg.norm(end - a) / 0.04)) + 1)
        for q in a + np.linspace(0.0, 1.0, n)[1:, None] * (end - a):
            parent.append(start)
            nodes.append(q)
            start = len(nodes) - 1
        return start

    top = chain(0, np.array([0.0, 0.0, trunk_top]))
    for path in paths:
        v = top
        for w in path:
            v = chain(v, np.array(w))
    return Skeleton(np.array(nodes), np.array(parent), parameters={"trunk_radius": 0.037})


def _shared_flags(skel: Skeleton) -> list[tuple[str, ...]]:
    points = skel.nodes + np.random.default_rng(0).normal(0.0, 0.002, skel.nodes.shape)
    st = analyse_skeleton(skel)
    flagged = flag_pruning_points(st, skel, points, fit_points(skel, points, R), R, WIDE)
    return [p.flags for p in flagged.pruning_points]


def test_primaries_grown_up_the_trunk_side_by_side_are_shared_base() -> None:
    # The trunk goes on to 0.7 m but was grown as three parallel chains from 0.35 m, one
    # toward each primary. The trunk follows one chain to its top (that primary is right);
    # the other two take in 20-25 cm of trunk each and their cuts move a third of that.
    paths = [[(0.03, 0.0, 0.45), (0.03, 0.0, 0.7), (0.8, 0.0, 1.2)],
             [(-0.02, 0.03, 0.45), (-0.02, 0.03, 0.6), (-0.5, 0.6, 1.1)],
             [(-0.02, -0.03, 0.45), (-0.02, -0.03, 0.55), (-0.4, -0.7, 1.0)]]
    flags = _shared_flags(_chain_skeleton(paths, 0.35))
    assert len(flags) == 3 and sum("shared_base" in f for f in flags) == 2


def test_primaries_parting_at_the_trunk_top_are_not_shared_base() -> None:
    paths = [[(0.8, 0.0, 1.2)], [(-0.5, 0.6, 1.1)], [(-0.4, -0.7, 1.0)]]
    flags = _shared_flags(_chain_skeleton(paths, 0.6))
    assert len(flags) == 3 and all("shared_base" not in f for f in flags)


def _trunk_then_primary(top_radius: float) -> tuple[Skeleton, TreeStructure, SimpleNamespace]:
    """A 60 cm trunk of 6 cm radius (nodes every 6 cm), its last four nodes measured at
    `top_radius`, and a primary beginning at its top."""
    from pipeline.skeleton_analysis import Branch

    trunk_nodes = np.column_stack([np.zeros(11), np.zeros(11), np.linspace(0.0, 0.6, 11)])
    tip = np.array([[0.0, 0.1, 0.8], [0.0, 0.2, 1.0]])
    skel = Skeleton(np.vstack([trunk_nodes, tip]), np.array([-1, *range(10), 10, 11]),
                    parameters={"trunk_radius": 0.06})
    radius = np.r_[np.full(7, 0.06), np.full(4, top_radius), 0.02, 0.01]
    primary = Branch(1, "primary", (10, 11, 12), 0.45, skel.nodes[[10, 11, 12]])
    trunk = Branch(0, "trunk", tuple(range(11)), 0.6, trunk_nodes)
    st = TreeStructure(("trunk",) * 11 + ("primary",) * 2, tuple(range(11)), (10,),
                       (trunk, primary), (), ())
    return skel, st, SimpleNamespace(node_radius=radius)


@pytest.mark.parametrize(("top_radius", "thin_m"), [(0.025, 0.24), (0.05, 0.0)])
def test_a_trunk_top_as_thin_as_a_branch_is_measured(top_radius: float, thin_m: float) -> None:
    # The trunk path ran 24 cm up a primary (4 edges of 6 cm at 2.5 cm radius); a trunk
    # tapering to 5 cm is still trunk.
    from pipeline.pruning_flags import thin_trunk_top
    from pipeline.skeleton_analysis import AnalysisConfig

    skel, st, fit = _trunk_then_primary(top_radius)
    got = thin_trunk_top(st.branches[1], st, skel, fit, AnalysisConfig())  # type: ignore[arg-type]
    assert got == pytest.approx(thin_m)


def test_a_thin_trunk_top_counts_when_the_fork_itself_measures_thick() -> None:
    # Standard tree 9 with 1 % of its points dropped: the trunk path ran 24 cm up a
    # primary at 15-19 mm, but the fork node at its top measured 26 mm (the points of
    # the branches parting there): the thin run ends one node below the top.
    from pipeline.pruning_flags import thin_trunk_top
    from pipeline.skeleton_analysis import AnalysisConfig

    skel, st, fit = _trunk_then_primary(0.025)
    fit.node_radius[10] = 0.05  # the fork
    got = thin_trunk_top(st.branches[1], st, skel, fit, AnalysisConfig())  # type: ignore[arg-type]
    assert got == pytest.approx(0.24)
    fit.node_radius[7:10] = 0.05  # a tapering trunk, a thick fork: nothing thin
    assert thin_trunk_top(st.branches[1], st, skel, fit, AnalysisConfig()) == 0.0  # type: ignore[arg-type]


def test_a_primary_beside_a_cut_post_is_flagged_even_off_the_junction() -> None:
    # Held-out hard tree 63: with the post's top removed, the primary's path turned into a
    # lateral 8 cm short of where its own continuation was cut off; passing that close to
    # a clutter junction is as unsure as passing through it.
    path = np.array([(0.0, 0.0, 1.0), (0.2, 0.0, 1.05), (0.4, 0.0, 1.1), (0.5, 0.2, 1.2)])
    stub = np.array([(0.48, 0.0, 1.12), (0.8, 0.0, 1.15)])  # nodes 4, 5: toward the post
    skel = Skeleton(np.vstack([path, stub]), np.array([-1, 0, 1, 2, 2, 4]))
    branch = Branch(0, "primary", (0, 1, 2, 3), 0.7, path)
    assert _near_clutter_cut(branch, skel, {2}, 0.15)  # on its path
    assert _near_clutter_cut(branch, skel, {4}, 0.15)  # 8 cm beside it
    assert not _near_clutter_cut(branch, skel, {5}, 0.15)  # 40 cm away
    assert not _near_clutter_cut(branch, skel, set(), 0.15)


def _point_on(branch: Branch, s: float) -> PruningPoint:
    return PruningPoint(id=0, branch_id=branch.id, position=branch.polyline[0],
                        direction=np.array([1.0, 0.0, 0.0]), distance_from_branch_start=s,
                        branch_length=branch.length, branch_radius=None, edge=(0, 1),
                        edge_fraction=0.0)


@pytest.mark.parametrize(("bulge", "flagged"), [(0.0, False), (0.006, False), (0.03, True)])
def test_a_cut_where_the_skeleton_is_pulled_sideways_is_flagged(bulge: float,
                                                                flagged: bool) -> None:
    # Held-out hard trees 58 and 72: near the cut the path's nodes were pulled toward a
    # lateral (or leaves) whose fork was not grown, and the cut lay 1.2-2.2 cm beside the
    # wood with no flag. A path bent that far around the cut is flagged; a straight one,
    # or one bent by Kinect-noise millimetres, is not.
    x = np.arange(0.0, 0.81, 0.02)
    y = np.where(np.abs(x - 0.54) < 0.05, bulge, 0.0)  # three nodes pulled sideways
    polyline = np.c_[x, y, np.full_like(x, 1.0)]
    branch = Branch(1, "primary", tuple(range(len(x))), 0.8, polyline)
    reason = _pulled_path_reason(branch, _point_on(branch, 0.54), AnalysisConfig())
    assert (reason is not None) == flagged
    if flagged:
        assert "beside the wood" in reason
    off = AnalysisConfig(flag_pulled_rms=0.0)
    assert _pulled_path_reason(branch, _point_on(branch, 0.54), off) is None


@pytest.mark.parametrize(("at_cut", "flagged"), [(0.007, False), (0.018, False),
                                               (0.026, True)])
def test_a_cut_where_the_cloud_measures_thick_is_flagged(at_cut: float, flagged: bool) -> None:
    # Held-out hard tree 54: a lateral's base the skeleton did not fork at merged its
    # points with the primary's; the straight path between them carried the cut onto the
    # lateral (26-29 mm measured around it, the branch 7 mm elsewhere).
    x = np.arange(0.0, 0.81, 0.04)
    polyline = np.c_[x, np.zeros_like(x), np.full_like(x, 1.0)]
    skel = Skeleton(polyline, np.arange(len(x)) - 1)
    branch = Branch(1, "primary", tuple(range(len(x))), 0.8, polyline)
    radius = np.full(len(x), 0.007)
    radius[0] = 0.03  # the beginning point measures the trunk: not the branch's
    radius[np.abs(x - 0.52) < 0.03] = at_cut
    fit = SimpleNamespace(node_radius=radius)
    reason = _thick_cut_reason(branch, _point_on(branch, 0.53), skel, fit, AnalysisConfig())  # type: ignore[arg-type]
    assert (reason is not None) == flagged
    if flagged:
        assert "26 mm thick, 3.7x the branch's 7 mm" in reason and "beside the wood" in reason
    # Away from the cut the same thickening says nothing about it; 0 turns the test off.
    assert _thick_cut_reason(branch, _point_on(branch, 0.2), skel, fit, AnalysisConfig()) is None  # type: ignore[arg-type]
    off = AnalysisConfig(flag_thick_cut_ratio=0.0)
    assert _thick_cut_reason(branch, _point_on(branch, 0.53), skel, fit, off) is None  # type: ignore[arg-type]


@pytest.mark.parametrize(("off_axis", "flagged"), [(0.0, False), (0.008, False),
                                                   (-0.015, False), (0.02, True),
                                                   (-0.035, True)])
def test_a_cut_beside_the_seen_wood_is_flagged(off_axis: float, flagged: bool) -> None:
    # Trees 111-140 (generated after the other flags): at a lateral's junction two cuts
    # lay 1.6 and 2.0 cm outside a 9-10 mm primary's surface, unflagged. The seen side of
    # a branch is centred about 0.7 radii off its axis toward the camera (here -y): a cut
    # within the radius + 1 cm of that centre is not flagged, one farther is, on either
    # side (+0.02 m: 2.7 cm from it; -0.035 m: 2.8 cm).
    radius = 0.01
    points = seen_half_branch(radius)
    cut = cut_along_x((0.0, off_axis, 1.0), radius)
    reason = _off_wood_reason(cut, points, radius, AnalysisConfig())
    assert (reason is not None) == flagged
    if flagged:
        assert "beside the wood" in reason
    assert _off_wood_reason(cut, points, radius, AnalysisConfig(flag_off_wood_margin=0.0)) is None


def test_a_cut_where_no_wood_was_seen_is_flagged() -> None:
    radius = 0.01
    points = seen_half_branch(radius)
    points = points[np.abs(points[:, 0]) > 0.02]  # a 4 cm hole in the view at the cut
    reason = _off_wood_reason(cut_along_x((0.0, 0.0, 1.0), radius), points, radius,
                              AnalysisConfig())
    assert reason is not None and "0 points across the branch" in reason
    # Without a radius (no model attached) nothing is said.
    assert _off_wood_reason(cut_along_x((0.0, 0.0, 1.0), radius), points, float("nan"),
                            AnalysisConfig()) is None


def _line(a: tuple[float, float, float], b: tuple[float, float, float], n: int) -> np.ndarray:
    return np.linspace(a, b, n)


def _second_chain_up_the_trunk() -> tuple[np.ndarray, np.ndarray]:
    """A trunk path up one surface of a 6.5 cm trunk (x = 6 cm), and a chain from the
    other side at 15 cm rising to its axis at 54 cm, then leaving along its primary."""
    trunk = _line((0.06, 0.0, 0.0), (0.06, 0.0, 0.63), 16)
    second = np.vstack([_line((-0.06, 0.0, 0.15), (0.0, 0.0, 0.54), 10)[:-1],
                        _line((0.0, 0.0, 0.54), (0.0, 0.8, 1.0), 12)])
    return trunk, second


def test_a_second_chain_up_the_trunk_is_a_long_parallel_run() -> None:
    # Hard tree 46 with 1 % of its points dropped: the trunk path ran up one surface of a
    # 6.5 cm trunk; a candidate grew up the other side from 15 cm to 54 cm, then left
    # along its primary: a 0.4 m run near-parallel to the trunk within two radii of it.
    from pipeline.shared_base import trunk_parallel_run
    from pipeline.skeleton_analysis import Branch

    trunk, second = _second_chain_up_the_trunk()
    run, angle = trunk_parallel_run(Branch(1, "primary", (), 1.3, second), trunk, 0.13)
    assert 0.38 < run < 0.55 and np.degrees(angle) < 20.0
    # A primary leaving the trunk's top at 45 deg stays within two radii for a short way,
    # far off the trunk's direction.
    leaving = _line((0.06, 0.0, 0.63), (0.76, 0.0, 1.33), 20)
    run, angle = trunk_parallel_run(Branch(2, "primary", (), 1.0, leaving), trunk, 0.13)
    assert run < 0.2 and np.degrees(angle) > 40.0


def test_a_long_parallel_run_up_the_trunk_is_shared_base() -> None:
    from pipeline.pruning_flags import _trunk_parallel_reason
    from pipeline.skeleton_analysis import AnalysisConfig, Branch

    trunk, second = _second_chain_up_the_trunk()
    nodes = np.vstack([trunk, second])
    parent = np.r_[-1, np.arange(15), 3, np.arange(16, 16 + len(second) - 1)]
    skel = Skeleton(nodes, parent, parameters={"trunk_radius": 0.065})
    branch = Branch(1, "primary", tuple(range(16, len(nodes))), 1.3, second)
    st = TreeStructure(("trunk",) * 16 + ("primary",) * len(second), tuple(range(16)), (3,),
                       (Branch(0, "trunk", tuple(range(16)), 0.63, trunk), branch), (), ())
    reason = _trunk_parallel_reason(branch, st, skel, AnalysisConfig())
    assert reason is not None and "run up along the trunk" in reason
    off = AnalysisConfig(flag_parallel_trunk_length=0.0)
    assert _trunk_parallel_reason(branch, st, skel, off) is None
