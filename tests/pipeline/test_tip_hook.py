"""A primary's path hooking off its line near the tip (pipeline.tip_hook)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.skeleton_analysis import AnalysisConfig
from pipeline.tip_hook import tip_hook, tip_hook_reason
from tests.pipeline.chain_skeleton import LINE, ChainSkeleton, flags_along_x

CFG = AnalysisConfig()
ARGS = (CFG.flag_hook_turn_rad, CFG.flag_hook_window, CFG.flag_hook_min_tail,
        CFG.flag_hook_max_tail)


def _path(length: float, hook: float, turn_deg: float, step: float = 0.04) -> np.ndarray:
    """A straight primary `length` m along x, then `hook` m turned `turn_deg` off it, with
    vertices about `step` apart (as the skeleton's nodes)."""
    straight = np.outer(np.linspace(0.0, length, round(length / step) + 1), [1, 0, 0])
    t = math.radians(turn_deg)
    n = max(round(hook / step), 1)
    bent = straight[-1] + np.outer(np.linspace(hook / n, hook, n), [math.cos(t), 0, math.sin(t)])
    return np.vstack([straight, bent])


def test_a_straight_primary_has_no_hook() -> None:
    turn, _ = tip_hook(_path(0.8, 0.0, 0.0)[:-1], CFG.flag_hook_window, 0.05, 0.25)
    assert turn == pytest.approx(0.0, abs=1e-9)
    assert tip_hook_reason(_path(0.8, 0.12, 0.0), *ARGS) is None


def test_a_tail_down_a_lateral_is_a_hook() -> None:
    # Hard tree 645: 13 cm down a lateral, 54 deg off the primary's line.
    path = _path(0.6, 0.12, -60.0)
    turn, tail = tip_hook(path, CFG.flag_hook_window, 0.05, 0.25)
    assert math.degrees(turn) == pytest.approx(60.0, abs=0.5)
    assert tail == pytest.approx(0.12, abs=1e-6)
    reason = tip_hook_reason(path, *ARGS)
    assert reason is not None and "last 12 cm turn 60 deg" in reason


@pytest.mark.parametrize(("hook", "turn_deg"), [
    (0.12, 30.0),  # a gentle turn: the primary's own bend
    (0.03, 80.0),  # the tip's own wobble, under flag_hook_min_tail
    (0.40, 80.0),  # a long turned part: a bend of the primary, over flag_hook_max_tail
])
def test_a_gentle_short_or_long_turn_is_no_hook(hook: float, turn_deg: float) -> None:
    assert tip_hook_reason(_path(0.6, hook, turn_deg), *ARGS) is None


def test_a_primary_curving_steadily_is_no_hook() -> None:
    # A 0.8 m primary bending on a 0.5 m radius (about 90 deg in all): each stretch turns
    # gently, however much the whole does.
    a = np.linspace(0.0, 0.8 / 0.5, 21)
    path = np.column_stack([0.5 * np.sin(a), np.zeros_like(a), 0.5 * (1.0 - np.cos(a))])
    turn, _ = tip_hook(path, CFG.flag_hook_window, 0.05, 0.25)
    assert math.degrees(turn) < 30.0
    assert tip_hook_reason(path, *ARGS) is None


def test_zero_turns_it_off() -> None:
    assert tip_hook_reason(_path(0.6, 0.12, -80.0), 0.0, *ARGS[1:]) is None


def _hooked_tree(lateral: bool) -> ChainSkeleton:
    """A trunk to 0.6 m and three primaries from its top; the first runs 0.6 m along
    LINE, 4 cm past a node from which (`lateral`) a 20 cm lateral leaves 50 deg below
    it: the path, least turn weighed with length, takes the lateral."""
    b = ChainSkeleton()
    top_node = b.chain(0, np.array([0.0, 0.0, 0.6]))
    top = b.nodes[top_node]
    fork = b.chain(top_node, top + 0.56 * LINE)
    b.chain(fork, top + 0.60 * LINE)
    if lateral:
        elevation = math.atan2(LINE[2], LINE[0]) - math.radians(50.0)
        down = np.array([math.cos(elevation), 0.0, math.sin(elevation)])
        b.chain(fork, top + 0.56 * LINE + 0.20 * down)
    for azimuth in (2.2, 4.2):
        b.chain(top_node, top + 0.8 * np.array([np.cos(azimuth), np.sin(azimuth), 0.5]))
    return b


def test_a_primary_whose_path_took_a_lateral_at_its_tip_is_fork_ambiguous() -> None:
    flags, words = flags_along_x(_hooked_tree(lateral=True).skeleton())
    assert "fork_ambiguous" in flags and "hook at the tip" in words
    flags, words = flags_along_x(_hooked_tree(lateral=False).skeleton())
    assert "hook at the tip" not in words
