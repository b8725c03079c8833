"""A primary leaving a thick trunk at a shallow angle forks late in the skeleton: it begins
where its first straight part, extended back, crosses the trunk's axis
(pipeline/primary_start.py; hard tree 15: 17 cm late, the cut 8.5 cm off, unflagged)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.primary_start import axis_start
from pipeline.pruning_flags import SHARED_BASE, flag_pruning_points
from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton
from pipeline.skeleton_fit import fit_points
from pipeline.space_colonization import Skeleton
from tests.pipeline.synthetic_tree import direction

STEP = 0.04
RADIUS = 0.055  # an old tree's trunk
TOP = 0.72


def _line(nodes: list[np.ndarray], parent: list[int], start: int, first: np.ndarray,
          d: np.ndarray, length: float, rng: np.random.Generator) -> list[int]:
    """Nodes from `first` on along unit `d`, `length` long, hung below `start`."""
    out, cur = [], start
    for i in range(round(length / STEP)):
        nodes.append(first + i * STEP * d + rng.normal(0.0, 0.002, 3))
        parent.append(cur)
        cur = len(nodes) - 1
        out.append(cur)
    return out


def _tree(leave_z: float, angle_deg: float, seed: int = 0, radius: float = RADIUS,
          top_primary: bool = True
          ) -> tuple[Skeleton, list[int], list[int], np.ndarray, np.ndarray]:
    """A vertical trunk to TOP with a 0.9 m primary at its top (45 deg off the trunk) and
    a 1.0 m primary whose axis leaves the trunk's at `leave_z`, `angle_deg` off it: its
    skeleton chain forks off only at the trunk's top (one chain for both below). Returns
    the skeleton, the trunk's nodes, the shallow primary's nodes, its true start and the
    vector from there to its tip (its true length and direction)."""
    rng = np.random.default_rng(seed)
    nodes: list[np.ndarray] = [np.zeros(3)]
    parent = [-1]
    trunk = [0, *_line(nodes, parent, 0, np.array([0.0, 0.0, STEP]), np.array([0.0, 0, 1]),
                       TOP - STEP / 2, rng)]
    if top_primary:
        _line(nodes, parent, trunk[-1], nodes[trunk[-1]] + STEP * direction(180, 45),
              direction(180, 45), 0.9, rng)
    a = math.radians(angle_deg)
    d = np.array([0.0, math.sin(a), math.cos(a)])
    start = np.array([0.0, 0.0, leave_z])
    # The chain resumes on the primary's axis a step above the trunk's top.
    s0 = (float(nodes[trunk[-1]][2]) + STEP - leave_z) / d[2]
    shallow = _line(nodes, parent, trunk[-1], start + s0 * d, d, 1.0 - s0, rng)
    skel = Skeleton(np.array(nodes), np.array(parent), parameters={"trunk_radius": radius})
    return skel, trunk, shallow, start, d * (s0 + (len(shallow) - 1) * STEP)


@pytest.mark.parametrize(("leave_z", "angle_deg", "seed"),
                         [(0.52, 14.0, 0), (0.55, 18.0, 1), (0.60, 25.0, 2)])
def test_a_shallow_primary_begins_where_its_axis_meets_the_trunks(
        leave_z: float, angle_deg: float, seed: int) -> None:
    skel, trunk, shallow, start, span = _tree(leave_z, angle_deg, seed)
    st = analyse_skeleton(skel)
    branch = next(b for b in st.primaries if shallow[-1] in b.nodes)
    # The premise: the skeleton forks at the trunk's top, 12-20 cm above the true start.
    plain = analyse_skeleton(skel, AnalysisConfig(axis_start_fit_length=0.0))
    late = next(b for b in plain.primaries if shallow[-1] in b.nodes)
    assert late.polyline[0][2] > leave_z + 0.10
    # 2 mm node noise tilts the fitted line: at 14 deg that moves the crossing ~3 cm.
    assert np.linalg.norm(branch.polyline[0] - start) < 0.045
    assert branch.fork_node == trunk[-1] and branch.fork == trunk[-1]
    assert branch.nodes[0] in trunk and st.labels[branch.nodes[0]] == "trunk"
    assert branch.length == pytest.approx(float(np.linalg.norm(span)), abs=0.04)
    point = next(p for p in st.pruning_points if p.branch_id == branch.id)
    true_cut = start + (2.0 / 3.0) * span
    error = float(np.linalg.norm(point.position - true_cut))
    late_cut = next(p for p in plain.pruning_points if p.branch_id == late.id)
    # What it fixes: a start 12-20 cm late puts the cut a third of that too far out.
    assert error < 0.02 and error < 0.5 * float(np.linalg.norm(late_cut.position - true_cut))


def test_the_top_primary_at_the_trunks_fork_keeps_its_start() -> None:
    skel, trunk, _, _, _ = _tree(0.52, 14.0)
    st = analyse_skeleton(skel)
    # The 45 deg primary meets the axis at the fork itself: nothing to move.
    steep = next(b for b in st.primaries if b.polyline[-1][0] < -0.3)
    assert steep.fork_node is None and steep.nodes[0] == trunk[-1]


def test_a_primary_about_parallel_to_the_trunk_keeps_its_start() -> None:
    # 6 deg off the trunk: its line runs along the axis, with no definite crossing.
    skel, trunk, shallow, _, _ = _tree(0.30, 6.0, radius=0.055)
    branch = next(b for b in analyse_skeleton(skel).primaries if shallow[-1] in b.nodes)
    assert branch.fork_node is None and branch.nodes[0] == trunk[-1]


def test_a_line_missing_the_trunks_axis_keeps_the_start() -> None:
    skel, trunk, shallow, _, _ = _tree(0.52, 14.0)
    nodes = skel.nodes.copy()
    nodes[shallow] += np.array([0.12, 0.0, 0.0])  # its line passes 2 trunk radii beside
    path = [trunk[-1], *shallow]
    assert axis_start(nodes, list(trunk), path, RADIUS, AnalysisConfig()) is None
    assert axis_start(skel.nodes, list(trunk), path, RADIUS, AnalysisConfig()) is not None


def test_off_without_a_trunk_radius_or_when_switched_off() -> None:
    skel, trunk, shallow, _, _ = _tree(0.52, 14.0)
    path = [trunk[-1], *shallow]
    assert axis_start(skel.nodes, list(trunk), path, float("nan"), AnalysisConfig()) is None
    off = AnalysisConfig(axis_start_fit_length=0.0)
    assert axis_start(skel.nodes, list(trunk), path, RADIUS, off) is None


def test_no_more_than_axis_start_max_drop_below_the_fork() -> None:
    skel, trunk, shallow, _, _ = _tree(0.52, 14.0)
    path = [trunk[-1], *shallow]
    assert axis_start(skel.nodes, list(trunk), path, RADIUS,
                      AnalysisConfig(axis_start_max_drop=0.10)) is None


def test_two_moved_starts_inside_the_trunk_are_no_shared_base() -> None:
    # Two shallow primaries in opposite directions, both forking at the top: moved down,
    # their first parts both lie inside the trunk, which is no sign of a shared base.
    skel, trunk, shallow, _, _ = _tree(0.52, 14.0, top_primary=False)
    nodes, parent = list(skel.nodes), list(skel.parent)
    a = math.radians(14.0)
    d = np.array([0.0, -math.sin(a), math.cos(a)])
    s0 = (float(nodes[trunk[-1]][2]) + STEP - 0.55) / d[2]
    other = _line(nodes, parent, trunk[-1], np.array([0.0, 0.0, 0.55]) + s0 * d, d,
                  1.0 - s0, np.random.default_rng(5))
    skel2 = Skeleton(np.array(nodes), np.array(parent), parameters={"trunk_radius": RADIUS})
    # Wide enough that their first two nodes past the fork count as beside each other:
    # measured from the fork that is 12 cm (no flag), from the moved starts 32 cm.
    cfg = AnalysisConfig(flag_shared_base_width=2.5)
    st = analyse_skeleton(skel2, cfg)
    moved = [b for b in st.primaries if b.fork_node is not None]
    assert {shallow[-1], other[-1]} <= {b.nodes[-1] for b in moved}
    points = skel2.nodes + np.array([0.0, 0.0, 0.001])
    flagged = flag_pruning_points(st, skel2, points, fit_points(skel2, points, 0.08), 0.08,
                                  config=cfg)
    for p in flagged.pruning_points:
        assert SHARED_BASE not in p.flags, p.flag_reasons


# Hard tree 46's trunk (radius 6.6 cm) and the start of its primary 2 (skeleton nodes, m):
# from the fork at 0.47 m the path went 5 cm sideways, 9 cm up the trunk's surface, then
# out; the truth has the primary leave the trunk's axis at 0.49 m.
_TRUNK_46 = [[0.001, 0.054, 0.03], [0.003, 0.054, 0.096], [0.005, 0.054, 0.151],
             [0.007, 0.054, 0.191], [0.009, 0.052, 0.231], [0.013, 0.05, 0.271],
             [0.015, 0.048, 0.311], [0.012, 0.045, 0.351], [0.014, 0.039, 0.39],
             [0.018, 0.035, 0.43], [0.015, 0.035, 0.47], [0.018, 0.034, 0.51],
             [0.021, 0.032, 0.549], [0.025, -0.014, 0.579], [0.027, -0.012, 0.626]]
_PRIMARY_46 = [[0.0, -0.01, 0.484], [0.011, -0.059, 0.474], [0.0, -0.074, 0.517],
               [0.02, -0.069, 0.564], [0.017, -0.1, 0.592], [0.017, -0.125, 0.624],
               [0.016, -0.149, 0.656], [0.016, -0.175, 0.689], [0.016, -0.199, 0.721],
               [0.015, -0.223, 0.755], [0.016, -0.246, 0.788]]


def test_a_first_part_along_the_trunks_surface_is_not_extended() -> None:
    nodes = np.array(_TRUNK_46 + _PRIMARY_46)
    trunk = list(range(len(_TRUNK_46)))
    path = [10, *range(len(_TRUNK_46), len(nodes))]  # from the fork at 0.47 m
    radius = 0.066
    # Fitted past the part within a trunk radius of the axis, the line is the primary's
    # own: the start stays within a few cm of the fork (truth: 0.49 m).
    begin = axis_start(nodes, trunk, path, radius, AnalysisConfig())
    assert begin is None or abs(float(begin[0][2]) - 0.49) < 0.04
    # What that prevents: the line through the bend pointed 14 cm down the trunk; the
    # residual check alone only just catches it (RMS 1.05 cm against 1 cm).
    loose = AnalysisConfig(axis_start_clear_radii=0.0, axis_start_max_residual=0.05)
    begin = axis_start(nodes, trunk, path, radius, loose)
    assert begin is not None and float(begin[0][2]) < 0.40
    assert axis_start(nodes, trunk, path, radius,
                      AnalysisConfig(axis_start_clear_radii=0.0)) is None
