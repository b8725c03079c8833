"""Young trees: primaries under the paper's 50 cm rule are kept as short primaries with
their cut flagged (never dropped silently), and the trunk does not run up a steep short
primary; beside long primaries a stub stays rejected."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.pruning_flags import UNDER_LENGTH_RULE, flag_pruning_points
from pipeline.skeleton_analysis import (
    AnalysisConfig,
    TreeStructure,
    _short_primary,
    analyse_skeleton,
)
from pipeline.skeleton_fit import fit_points
from pipeline.space_colonization import Skeleton, SkeletonConfig, grow_skeleton
from pipeline.tree_analysis import _rejected_notes
from tests.pipeline.synthetic_tree import (
    TrueTree,
    axis_distance,
    direction,
    line_branch,
    sample_cloud,
)

R = SkeletonConfig().search_radius
WIDE = ((-3.0, -3.0, -1.0), (3.0, 3.0, 4.0))


def young_tree() -> TrueTree:
    """A 2-3 year jujube (docs/simulator.md, hard set 'young'): trunk 0.35 m of radius
    1.8 cm; two primaries from its top, one rising 70 deg (within 30 deg of the trunk,
    so a least-turn walk runs up it, and trunk and primary together stay under the
    0.8 m length cap) and one at 40 deg, and one from 0.21 m up: 0.32-0.42 m long, 9 mm
    tapering to 4 mm."""
    top = np.array([0.0, 0.0, 0.35])
    trunk = line_branch(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.35, 0.018, 0.015, "trunk")
    return TrueTree((
        trunk,
        line_branch(top, direction(0, 70), 0.36, 0.009, 0.004, "primary"),
        line_branch(top, direction(180, 40), 0.42, 0.009, 0.004, "primary"),
        line_branch(np.array([0.0, 0.0, 0.21]), direction(90, 35), 0.32, 0.009, 0.004, "primary"),
    ))


@pytest.fixture(scope="module")
def young() -> tuple[TrueTree, np.ndarray, Skeleton]:
    tree = young_tree()
    points = sample_cloud(tree, seed=5, density=150_000, n_holes=0)
    return tree, points, grow_skeleton(points)


def _matched(tree: TrueTree, st: TreeStructure) -> set[int]:
    found = set()
    for b in st.primaries:
        shares = [float(np.mean(axis_distance(TrueTree((t,)), b.polyline[1:])[0] < 0.03))
                  for t in tree.of_kind("primary")]
        if max(shares) > 0.8:
            found.add(int(np.argmax(shares)))
    return found


def test_young_primaries_are_kept_and_their_cuts_flagged(
        young: tuple[TrueTree, np.ndarray, Skeleton]) -> None:
    tree, points, skel = young
    st = analyse_skeleton(skel)
    assert len(st.primaries) == 3 and _matched(tree, st) == {0, 1, 2}
    assert all(b.under_length_rule for b in st.primaries)
    # The trunk stops at its top (0.35 m), not up the steep primary.
    assert abs(skel.nodes[st.trunk[-1], 2] - 0.35) < 0.06
    flagged = flag_pruning_points(st, skel, points, fit_points(skel, points, R), R, WIDE)
    for p in flagged.pruning_points:
        assert UNDER_LENGTH_RULE in p.flags
        assert "under the 50 cm primary rule" in " ".join(p.flag_reasons)
        assert p.confidence <= 0.5


def test_the_paper_rule_alone_finds_no_primary_on_a_young_tree(
        young: tuple[TrueTree, np.ndarray, Skeleton]) -> None:
    _, _, skel = young
    st = analyse_skeleton(skel, AnalysisConfig(short_primary_min_length=0.0))
    assert st.primaries == ()
    assert len([r for r in st.rejected if r.length > 0.2]) >= 2


def test_a_stub_beside_long_primaries_stays_rejected_and_is_noted() -> None:
    top = np.array([0.0, 0.0, 0.45])
    tree = TrueTree((
        line_branch(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.45, 0.038, 0.032, "trunk"),
        line_branch(top, direction(0, 45), 0.95, 0.02, 0.005, "primary"),
        line_branch(top, direction(180, 45), 1.0, 0.02, 0.005, "primary"),
        line_branch(np.array([0.0, 0.0, 0.25]), direction(90, 30), 0.30, 0.012, 0.006, "stub"),
    ))
    skel = grow_skeleton(sample_cloud(tree, seed=2, density=100_000, n_holes=0))
    st = analyse_skeleton(skel)
    assert len(st.primaries) == 2 and not any(b.under_length_rule for b in st.primaries)
    assert any(abs(r.length - 0.30) < 0.08 for r in st.rejected)
    notes = _rejected_notes(st, AnalysisConfig())
    assert len(notes) == 1 and "no cut" in notes[0]


def _tree_with_side_scaffold(long: float, side: float, seed: int) -> Skeleton:
    """Trunk 0.45 m; two primaries of `long` from its top; a scaffold of `side` from
    0.25 m up (a central leader's shorter scaffold beside one long one)."""
    top = np.array([0.0, 0.0, 0.45])
    tree = TrueTree((
        line_branch(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.45, 0.038, 0.032, "trunk"),
        line_branch(top, direction(0, 45), long, 0.02, 0.005, "primary"),
        line_branch(top, direction(180, 45), long, 0.02, 0.005, "primary"),
        line_branch(np.array([0.0, 0.0, 0.25]), direction(90, 30), side, 0.012, 0.005,
                    "primary"),
    ))
    return grow_skeleton(sample_cloud(tree, seed=seed, density=100_000, n_holes=0))


def test_a_scaffold_near_the_rule_beside_a_long_one_is_a_short_primary() -> None:
    # 0.47 m beside 1.1 m (ratio ~0.43, under short_primary_ratio 0.5): near the 50 cm
    # rule, so short_primary_near_ratio (0.35) applies: kept, its cut flagged.
    skel = _tree_with_side_scaffold(1.1, 0.47, seed=3)
    st = analyse_skeleton(skel)
    short = [b for b in st.primaries if b.under_length_rule]
    assert len(st.primaries) == 3 and len(short) == 1
    assert 0.40 <= short[0].length < 0.5
    off = analyse_skeleton(skel, AnalysisConfig(short_primary_near_length=0.0,
                                                short_primary_ratio=0.5))
    assert len(off.primaries) == 2  # the plain ratio rule at 0.5 rejects it
    assert any(0.40 <= r.length < 0.5 for r in off.rejected)


def test_a_scaffold_near_the_rule_beside_much_longer_ones_stays_rejected() -> None:
    # 0.45 m beside 1.7 m (ratio ~0.27): a stub or a dead branch, no cut.
    st = analyse_skeleton(_tree_with_side_scaffold(1.7, 0.45, seed=4))
    assert len(st.primaries) == 2 and not any(b.under_length_rule for b in st.primaries)
    assert any(0.38 <= r.length < 0.5 for r in st.rejected)


def test_a_young_scaffold_at_two_fifths_of_the_longest_is_a_short_primary() -> None:
    # A young central leader's scaffolds of 0.21-0.34 m beside a longer first one (hard
    # trees 146, 169, 405, ...): 0.24 m beside 0.55 m (ratio ~0.44) is kept, its cut
    # flagged; at the earlier ratio 0.5 it was taken for a stub.
    skel = _tree_with_side_scaffold(0.55, 0.24, seed=6)
    st = analyse_skeleton(skel)
    short = [b for b in st.primaries if abs(b.length - 0.24) < 0.06]
    assert len(st.primaries) == 3 and len(short) == 1 and short[0].under_length_rule
    before = analyse_skeleton(skel, AnalysisConfig(short_primary_ratio=0.5))
    assert len(before.primaries) == 2


def test_a_junction_side_path_keeps_the_stricter_ratio() -> None:
    # Side paths at a junction (junction_reach) at 0.4 of the longest added false
    # primaries on the hard sets: they keep junction_side_ratio = 0.5.
    cfg = AnalysisConfig()
    assert _short_primary(0.22, 0.5, cfg)  # a candidate from the trunk: 0.44 >= 0.4
    assert not _short_primary(0.22, 0.5, cfg, ratio=cfg.junction_side_ratio)
    assert _short_primary(0.26, 0.5, cfg, ratio=cfg.junction_side_ratio)
