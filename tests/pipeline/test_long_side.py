"""A primary carrying a "lateral" as long as most of its own rest is shared_base: that
side may be a primary, the path below it trunk (pipeline/long_side.py)."""

from __future__ import annotations

import numpy as np

from pipeline.long_side import long_side_reason
from pipeline.pruning_flags import SHARED_BASE
from pipeline.skeleton_analysis import AnalysisConfig, analyse_skeleton, subtree_reach
from pipeline.space_colonization import Skeleton
from tests.pipeline.chain_skeleton import ChainSkeleton, flags_along_x


def _tree(side_length: float) -> Skeleton:
    """A trunk to 0.5 m and three primaries from its top; the first (along +x, 1.3 m)
    carries a side branch of `side_length` 0.4 m along it."""
    b = ChainSkeleton()
    top_node = b.chain(0, np.array([0.0, 0.0, 0.5]))
    top = b.nodes[top_node]
    line = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0)
    junction = b.chain(top_node, top + 0.4 * line)
    b.chain(junction, top + 1.3 * line)
    side = np.array([0.2, 1.0, 0.6]) / np.linalg.norm([0.2, 1.0, 0.6])
    b.chain(junction, b.nodes[junction] + side_length * side)
    for azimuth in (2.2, 4.2):
        b.chain(top_node, top + 1.0 * np.array([np.cos(azimuth), np.sin(azimuth), 0.7]))
    return b.skeleton()


def test_a_side_as_long_as_the_primarys_rest_is_shared_base() -> None:
    flags, words = flags_along_x(_tree(0.9))
    assert SHARED_BASE in flags
    assert "may be a primary and the path below it trunk" in words


def test_a_short_lateral_is_not() -> None:
    flags, words = flags_along_x(_tree(0.4))
    assert SHARED_BASE not in flags and "may be a primary" not in words


def test_the_rule_reads_its_thresholds() -> None:
    skel = _tree(0.9)
    st = analyse_skeleton(skel)
    branch = max((b for b in st.branches if b.kind == "primary"),
                 key=lambda b: float(b.polyline[-1][0]))
    children = skel.children()
    reach = subtree_reach(skel, children)
    args = (branch, st.labels, skel.nodes, children, reach)
    assert long_side_reason(*args, AnalysisConfig()) is not None
    assert long_side_reason(*args, AnalysisConfig(flag_long_side_length=1.0)) is None
    assert long_side_reason(*args, AnalysisConfig(flag_long_side_share=1.2)) is None
    assert long_side_reason(*args, AnalysisConfig(flag_long_side_min_along=0.5)) is None
    assert long_side_reason(*args, AnalysisConfig(flag_long_side_length=0.0)) is None
