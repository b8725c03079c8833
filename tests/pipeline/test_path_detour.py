"""A primary's path that turns into a lateral while its own line goes on in a side branch
(a primary hidden for a stretch, its far part reached from the lateral) is flagged."""

from __future__ import annotations

import numpy as np

from pipeline.path_detour import detour_reason
from pipeline.pruning_flags import FORK_AMBIGUOUS
from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton, subtree_reach
from pipeline.space_colonization import Skeleton
from tests.pipeline.chain_skeleton import ChainSkeleton, flags_along_x

LINE = np.array([1.0, 0.0, 0.5]) / np.linalg.norm([1.0, 0.0, 0.5])  # the primary's line
LATERAL = np.array([0.5, 0.0, 1.0]) / np.linalg.norm([0.5, 0.0, 1.0])  # 37 deg off it


def _tree(side: str | None) -> Skeleton:
    """A trunk to 0.6 m and three primaries from its top. The first runs 0.35 m along
    LINE, then turns up a lateral for 0.55 m; `side`: from the lateral 12 cm past the
    turn, a branch back onto LINE and on along it to 0.5 m ("line"), or away ("away")."""
    b = ChainSkeleton()
    top_node = b.chain(0, np.array([0.0, 0.0, 0.6]))
    top = b.nodes[top_node]
    turn = top + 0.35 * LINE
    at_turn = b.chain(top_node, turn)
    first = b.chain(at_turn, turn + 0.12 * LATERAL)
    b.chain(first, turn + 0.55 * LATERAL)
    if side == "line":
        back = b.chain(first, turn + 0.30 * LINE)
        b.chain(back, turn + 0.50 * LINE)
    elif side == "away":
        b.chain(first, turn + 0.12 * LATERAL + 0.40 * np.array([0.0, 1.0, 0.0]))
    for azimuth in (2.2, 4.2):
        b.chain(top_node, top + 0.8 * np.array([np.cos(azimuth), np.sin(azimuth), 0.5]))
    return b.skeleton()


def test_a_path_turning_into_a_lateral_while_its_line_goes_on_is_fork_ambiguous() -> None:
    flags, words = flags_along_x(_tree("line"))
    assert FORK_AMBIGUOUS in flags
    assert "turns 37 deg off its line" in words and "may continue there" in words


def test_the_same_bend_without_a_branch_on_its_line_is_not_flagged() -> None:
    for side in (None, "away"):
        flags, words = flags_along_x(_tree(side))
        assert "off its line" not in words
        assert FORK_AMBIGUOUS not in flags


def test_a_turn_past_the_cut_or_a_rule_turned_off_is_not_flagged() -> None:
    skel = _tree("line")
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
