"""A primary's path that turns into a lateral while its own line goes on in a side branch
(a primary hidden for a stretch, its far part reached from the lateral) is flagged."""

from __future__ import annotations

from pipeline.path_detour import detour_reason
from pipeline.pruning_flags import FORK_AMBIGUOUS
from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton, subtree_reach
from tests.pipeline.chain_skeleton import detour_tree, flags_along_x


def test_a_path_turning_into_a_lateral_while_its_line_goes_on_is_fork_ambiguous() -> None:
    flags, words = flags_along_x(detour_tree("line"))
    assert FORK_AMBIGUOUS in flags
    assert "turns 37 deg off its line" in words and "may continue there" in words


def test_the_same_bend_without_a_branch_on_its_line_is_not_flagged() -> None:
    for side in (None, "away"):
        flags, words = flags_along_x(detour_tree(side))
        assert "off its line" not in words
        assert FORK_AMBIGUOUS not in flags


def test_a_turn_past_the_cut_or_a_rule_turned_off_is_not_flagged() -> None:
    skel = detour_tree("line")
    st = analyse_skeleton(skel)
    branch = max((b for b in st.branches if b.kind == "primary"),
                 key=lambda b: float(b.polyline[-1][0]))
    children = skel.children()
    reach = subtree_reach(skel, children)
    cfg = AnalysisConfig()
    assert detour_reason(branch, 0.6, skel.nodes, children, reach, cfg) is not None
    assert detour_reason(branch, 0.30, skel.nodes, children, reach, cfg) is None  # cut first
    off = AnalysisConfig(flag_detour_turn_rad=0.0)
    assert detour_reason(branch, 0.6, skel.nodes, children, reach, off) is None
