"""Primaries at forks (least change of direction with length), the fork_ambiguous record,
and the central-leader form, on hand-built skeletons with known truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pipeline.skeleton_analysis import (
    AnalysisConfig,
    _continuation_scores,
    analyse_skeleton,
    subtree_reach,
    trunk_nodes,
)
from pipeline.space_colonization import Skeleton, grow_skeleton
from tests.pipeline.synthetic_tree import (
    TrueTree,
    axis_distance,
    direction,
    line_branch,
    sample_cloud,
)

STEP = 0.04


class _Builder:
    """Nodes every STEP along straight runs; each run starts from a given node."""

    def __init__(self) -> None:
        self.nodes: list[np.ndarray] = [np.zeros(3)]
        self.parent: list[int] = [-1]

    def run(self, start: int, direction: tuple[float, float, float], length: float) -> list[int]:
        d = np.asarray(direction, float)
        d /= np.linalg.norm(d)
        out, cur = [], start
        for _ in range(round(length / STEP)):
            self.nodes.append(self.nodes[cur] + STEP * d)
            self.parent.append(cur)
            cur = len(self.nodes) - 1
            out.append(cur)
        return out

    def skeleton(self) -> Skeleton:
        return Skeleton(np.array(self.nodes), np.array(self.parent))


def _open_center_with_lateral() -> tuple[Skeleton, list[int], list[int]]:
    """Trunk 0.4 m; two primaries 0.72 m from its top at 45 deg elevation; on the first,
    at 0.48 m, a 0.40 m lateral parts 60 deg sideways (longer than the primary's last
    0.24 m, so the longest path runs into it)."""
    b = _Builder()
    trunk = b.run(0, (0, 0, 1), 0.40)
    top = trunk[-1]
    first = b.run(top, direction(0, 45), 0.48)
    rest = b.run(first[-1], direction(0, 45), 0.24)
    lateral = b.run(first[-1], direction(70, 20), 0.40)
    b.run(top, direction(180, 45), 0.72)
    return b.skeleton(), first + rest, lateral


def _primary_on(st, first_node: int):  # the primary starting with this node
    return next(br for br in st.primaries if br.nodes[1] == first_node)


def test_longest_path_runs_into_the_lateral_continuation_does_not() -> None:
    skel, primary, lateral = _open_center_with_lateral()
    longest = analyse_skeleton(skel, AnalysisConfig(primary_selection="longest"))
    cont = analyse_skeleton(skel, AnalysisConfig(primary_selection="continuation"))
    # The scene warrants the test: the paper's rule takes the lateral.
    assert _primary_on(longest, primary[0]).nodes[-1] == lateral[-1]
    branch = _primary_on(cont, primary[0])
    assert branch.nodes[1:] == tuple(primary)
    assert branch.length == pytest.approx(0.72, abs=1e-6)
    assert cont.labels[lateral[-1]] == "lateral"
    cut = next(p for p in cont.pruning_points if p.branch_id == branch.id)
    # 2/3 of 0.72 m is the lateral's fork: the cut keeps cut_fork_clearance (3 cm) inward.
    assert cut.distance_from_branch_start == pytest.approx(0.45, abs=1e-6)
    want = skel.nodes[branch.nodes[0]] + 0.45 * np.asarray(direction(0, 45))
    assert np.linalg.norm(cut.position - want) < 1e-6
    assert cut.flags == () and not branch.ambiguous_forks  # a clear fork


def test_a_cut_falling_on_a_fork_moves_clear_of_it_along_the_primary() -> None:
    skel, primary, _ = _open_center_with_lateral()
    at_fork = analyse_skeleton(skel, AnalysisConfig(cut_fork_clearance=0.0))
    moved = analyse_skeleton(skel)
    fork = skel.nodes[primary[11]]  # the lateral leaves 0.48 m out, at 2/3 of 0.72 m
    before = next(p for p in at_fork.pruning_points if p.branch_id == 1)
    after = next(p for p in moved.pruning_points if p.branch_id == 1)
    assert np.linalg.norm(before.position - fork) < 1e-6  # the paper's 2/3: in the crotch
    assert np.linalg.norm(after.position - fork) == pytest.approx(0.03, abs=1e-6)
    assert after.edge[1] == primary[11]  # on the primary's edge just before the fork
    # A fork out of reach leaves the 2/3 point where it is.
    far = analyse_skeleton(skel, AnalysisConfig(cut_max_shift=0.02))
    assert next(p for p in far.pruning_points if p.branch_id == 1).distance_from_branch_start \
        == pytest.approx(0.48, abs=1e-6)


def test_nodes_pulled_toward_a_lateral_before_its_fork_do_not_turn_the_primary() -> None:
    """Where a lateral leaves, space colonization pulls the last nodes before the fork
    toward the lateral's points (hard trees 16, 23, 38, 40: the fork node sits on the
    lateral). The chord over the last two edges then points along the lateral, and the
    primary's own continuation seems to turn 40 deg; over 25 cm it does not."""
    b = _Builder()
    top = b.run(0, (0, 0, 1), 0.40)[-1]
    u, w = np.asarray(direction(0, 30)), np.asarray(direction(50, 35))
    base = b.run(top, tuple(u), 0.40)
    pulled = b.run(base[-1], tuple(u + w), STEP)  # half way toward the lateral
    fork = b.run(pulled[-1], tuple(w), STEP)  # the fork node, on the lateral
    lateral = b.run(fork[-1], tuple(w), 0.34)
    rest = b.run(fork[-1], tuple(u), 0.40)
    b.run(top, direction(180, 45), 0.80)
    skel = b.skeleton()
    short = analyse_skeleton(skel, AnalysisConfig(continuation_back_length=0.0))
    assert _primary_on(short, base[0]).nodes[-1] == lateral[-1]  # the scene warrants it
    st = analyse_skeleton(skel)
    branch = _primary_on(st, base[0])
    assert branch.nodes[-1] == rest[-1]
    assert st.labels[lateral[-1]] == "lateral"
    assert not branch.ambiguous_forks


def test_continuation_is_the_default() -> None:
    assert AnalysisConfig().primary_selection == "continuation"


def test_a_fork_of_two_equal_continuations_is_ambiguous() -> None:
    b = _Builder()
    top = b.run(0, (0, 0, 1), 0.40)[-1]
    stem = b.run(top, direction(0, 45), 0.40)
    b.run(stem[-1], direction(20, 45), 0.40)  # two continuations, 14 deg either side, as long
    b.run(stem[-1], direction(-20, 45), 0.40)
    b.run(top, direction(180, 45), 0.80)
    st = analyse_skeleton(b.skeleton())
    split = _primary_on(st, stem[0])
    assert split.ambiguous_forks == (stem[-1],)
    straight = next(br for br in st.primaries if br is not split)
    assert straight.ambiguous_forks == ()
    # The paper's rule has no notion of it but the fork is recorded all the same.
    longest = analyse_skeleton(b.skeleton(), AnalysisConfig(primary_selection="longest"))
    assert _primary_on(longest, stem[0]).ambiguous_forks == (stem[-1],)


def _central_leader() -> tuple[Skeleton, list[int], list[list[int]]]:
    """A 2.0 m vertical leader with three 0.6 m scaffolds at 0.5, 0.9 and 1.3 m."""
    b = _Builder()
    leader = b.run(0, (0, 0, 1), 0.52)
    scaffolds = [b.run(leader[-1], direction(0, 30), 0.60)]
    leader += b.run(leader[-1], (0, 0, 1), 0.40)
    scaffolds.append(b.run(leader[-1], direction(120, 30), 0.60))
    leader += b.run(leader[-1], (0, 0, 1), 0.40)
    scaffolds.append(b.run(leader[-1], direction(240, 30), 0.60))
    leader += b.run(leader[-1], (0, 0, 1), 0.68)
    return b.skeleton(), [0, *leader], scaffolds


def test_central_leader_keeps_the_leader_as_trunk_and_cuts_the_scaffolds() -> None:
    skel, leader, scaffolds = _central_leader()
    st = analyse_skeleton(skel, AnalysisConfig(form="central-leader"))
    assert st.trunk == tuple(leader)
    assert all(st.labels[v] == "trunk" for v in leader)
    assert sorted(br.nodes[1:] for br in st.primaries) == sorted(tuple(s) for s in scaffolds)
    assert len(st.pruning_points) == 3
    on_leader = set(leader)
    for p in st.pruning_points:  # no cut on the leader
        assert p.edge[0] not in on_leader and p.edge[1] not in on_leader
        assert p.distance_from_branch_start == pytest.approx(0.40, abs=1e-6)


def test_open_center_rule_cuts_the_leader_of_a_central_leader_tree() -> None:
    skel, leader, _ = _central_leader()
    st = analyse_skeleton(skel, AnalysisConfig(form="open-center"))
    # The open-center trunk stops within 0.8 m: the upper leader becomes a "primary".
    assert len(st.trunk) < len(leader)
    assert any(st.labels[v] == "primary" for v in leader[-5:])


def test_a_grown_central_leader_tree_keeps_its_leader_uncut() -> None:
    leader = line_branch(np.zeros(3), (0, 0, 1), 2.0, 0.040, 0.006, "trunk", n=21)
    scaffolds = [line_branch(leader.point_at(h), direction(az, 30), 0.7, 0.016, 0.004, "primary")
                 for h, az in ((0.5, 0.0), (0.9, 120.0), (1.3, 240.0))]
    skel = grow_skeleton(sample_cloud(TrueTree((leader, *scaffolds)), seed=0,
                                      density=100_000))
    st = analyse_skeleton(skel, AnalysisConfig(form="central-leader"))
    assert skel.nodes[st.trunk[-1]][2] > 1.9  # the trunk runs up the whole leader
    assert len(st.primaries) == 3
    assert all(abs(b.length - 0.7) < 0.05 for b in st.primaries)
    for p in st.pruning_points:  # each cut on its scaffold, 0.47 m out: none on the leader
        d, _ = axis_distance(TrueTree((leader,)), p.position[None])
        assert 0.35 < d[0] < 0.45
    # The open-center rules cut the leader itself.
    oc = analyse_skeleton(skel, AnalysisConfig(form="open-center"))
    assert any(axis_distance(TrueTree((leader,)), p.position[None])[0][0] < 0.02
               for p in oc.pruning_points)


def test_the_leader_stays_straight_past_a_long_scaffold_near_its_top() -> None:
    # Hard tree 7: past a bend of the leader (where the trunk walk stops), a 0.65 m
    # scaffold leaves near the top, where the skeleton's leader above it leads on far
    # less (its top partly hidden). By the primaries' rule the scaffold scored better and
    # the leader ran up it: the scaffold lost, its cut never placed.
    b = _Builder()
    leader = b.run(0, (0, 0, 1), 0.80)
    leader += b.run(leader[-1], direction(0, 50), 0.20)  # a 40 deg bend
    top = b.run(leader[-1], direction(0, 80), 0.20)
    scaffold = b.run(leader[-1], direction(180, 45), 0.64)
    lower = b.run(leader[len(leader) // 2], direction(180, 30), 0.60)
    st = analyse_skeleton(b.skeleton(), AnalysisConfig(form="central-leader"))
    assert st.trunk == (0, *leader, *top)
    assert sorted(br.nodes[1:] for br in st.primaries) == sorted([tuple(scaffold),
                                                                  tuple(lower)])
    # With the primaries' turn weight (and no whole-path tie-break, which now keeps the
    # leader there too) the scaffold is taken for the leader.
    old = analyse_skeleton(b.skeleton(), AnalysisConfig(form="central-leader",
                                                        leader_turn_weight=2.0,
                                                        leader_tie_margin=0.0))
    assert old.trunk[-1] == scaffold[-1]


def test_the_leader_is_not_lost_to_a_scaffold_that_turns_less_at_a_low_junction() -> None:
    # Hard tree 45 with 1 % of its points dropped: just below a junction 0.45 m up, the
    # leader's last nodes leaned toward a scaffold, so over the trunk walk's short chord
    # the scaffold turned less than the leader's own continuation; the walk ran up the
    # scaffold and the leader above it became one long "primary" (one cut for six
    # scaffolds). The continuation score from the beginning edge, with its longer chord
    # and the lead length, keeps the leader.
    b = _Builder()
    leader = b.run(0, (0, 0, 1), 0.32)
    # The last 12 cm lean 15 deg toward the scaffold.
    leader += b.run(leader[-1], direction(0, 75), 0.12)
    junction = leader[-1]
    low = b.run(junction, direction(0, 70), 0.68)  # 20 deg off vertical, on that side
    leader += b.run(junction, (0, 0, 1), 0.52)
    mid = b.run(leader[-1], direction(120, 30), 0.60)
    leader += b.run(leader[-1], (0, 0, 1), 0.52)
    high = b.run(leader[-1], direction(240, 30), 0.60)
    leader += b.run(leader[-1], (0, 0, 1), 0.40)
    skel = b.skeleton()
    nodes = skel.nodes
    # The premise: over two edges back, the scaffold's way turns less than the leader's.
    chord = nodes[junction] - nodes[leader[leader.index(junction) - 2]]

    def turn(to: int) -> float:
        u, v = chord / np.linalg.norm(chord), nodes[to] - nodes[junction]
        return float(np.degrees(np.arccos(u @ v / np.linalg.norm(v))))

    above = leader[leader.index(junction) + 2]
    assert turn(low[1]) < turn(above)
    st = analyse_skeleton(skel, AnalysisConfig(form="central-leader"))
    assert st.trunk == (0, *leader)
    assert sorted(br.nodes[1:] for br in st.primaries) == sorted(
        [tuple(low), tuple(mid), tuple(high)])


def test_the_leader_does_not_end_in_a_spur_where_its_chain_crosses_a_thick_trunk() -> None:
    # A new tree (130, hard set ids 111-140, a 6 cm trunk): 0.30 m up, the chain sat on
    # the trunk's surface, 4 cm off its axis; the leader went on through a child that
    # crossed the trunk (6 cm sideways, 2.5 cm down) and then up, while a 3 cm spur went
    # straight on. The turn weight made the spur the leader's continuation: the trunk
    # ended 0.33 m up and the whole leader was one "primary", its scaffolds laterals.
    b = _Builder()
    low = b.run(0, (0, -0.16, 1), 0.28)
    surface = low[-1]
    b.nodes.append(b.nodes[surface] + np.array([0.0, 0.01, 0.026]))  # the spur, a leaf
    b.parent.append(surface)
    spur = len(b.nodes) - 1
    b.nodes.append(b.nodes[surface] + np.array([0.008, 0.058, -0.025]))  # across
    b.parent.append(surface)
    across = len(b.nodes) - 1
    leader = [across, *b.run(across, (0, 0, 1), 0.40)]
    scaffolds = [b.run(leader[-1], direction(0, 30), 0.60)]
    leader += b.run(leader[-1], (0, 0, 1), 0.40)
    scaffolds.append(b.run(leader[-1], direction(120, 30), 0.60))
    leader += b.run(leader[-1], (0, 0, 1), 0.60)
    skel = b.skeleton()
    st = analyse_skeleton(skel, AnalysisConfig(form="central-leader"))
    assert spur not in st.trunk
    assert st.trunk == (0, *low, *leader)
    assert sorted(br.nodes[1:] for br in st.primaries) == sorted(tuple(x) for x in scaffolds)
    # The premise: by the score alone (the spur leads on only 3 cm) the spur wins.
    cfg = AnalysisConfig(form="central-leader")
    leader_cfg = replace(cfg, continuation_turn_weight=cfg.leader_turn_weight)
    score, lead = _continuation_scores(skel.nodes, skel.children(),
                                       subtree_reach(skel, skel.children()), [0, *low],
                                       leader_cfg)
    kids = list(skel.children()[surface])
    assert score[kids.index(spur)] > score[kids.index(across)]
    assert lead[kids.index(spur)] < 0.05


def test_a_path_drawn_onto_a_laterals_base_for_a_stretch_keeps_to_the_primary() -> None:
    """The skeleton can run along a lateral's base for a stretch before the fork where
    the primary's own continuation leaves it: a chord 25 cm back is then mostly on the
    lateral, the continuation seems the turn and the path runs up the lateral. Here the
    path runs 24 cm half way toward a lateral 40 deg to the side: a chord 40 cm back
    (continuation_back_length, default) still holds the primary's direction."""
    b = _Builder()
    top = b.run(0, (0, 0, 1), 0.40)[-1]
    u, w = np.asarray(direction(0, 25)), np.asarray(direction(40, 55))
    base = b.run(top, tuple(u), 0.45)
    drawn = b.run(base[-1], tuple(u + w), 0.24)  # along the lateral's base
    lateral = b.run(drawn[-1], tuple(w), 0.45)
    rest = b.run(drawn[-1], tuple(u - 0.3 * w), 0.50)  # the primary, back toward its line
    b.run(top, direction(180, 45), 0.80)
    skel = b.skeleton()
    before = analyse_skeleton(skel, AnalysisConfig(continuation_back_length=0.25))
    assert _primary_on(before, base[0]).nodes[-1] == lateral[-1]  # the scene warrants it
    st = analyse_skeleton(skel)
    assert _primary_on(st, base[0]).nodes[-1] == rest[-1]


def test_a_fork_near_the_tip_with_a_short_straighter_rival_is_ambiguous() -> None:
    # Hard tree 220: 20 cm from its tip the path took a 20 cm lateral turning off its line
    # over the primary's own last 13 cm, which goes on straighter; the rival was under
    # fork_ambiguity_min_length (15 cm), so the fork was not ambiguous and the cut,
    # 9.3 cm off, carried no flag. A rival counts from half the taken lead.
    b = _Builder()
    top = b.run(0, (0, 0, 1), 0.40)[-1]
    stem = b.run(top, direction(0, 45), 0.80)
    lateral = b.run(stem[-1], direction(60, 45), 0.20)
    b.run(stem[-1], direction(10, 45), 0.12)  # the primary's own tip, straighter, shorter
    b.run(top, direction(180, 45), 0.90)
    st = analyse_skeleton(b.skeleton())
    branch = _primary_on(st, stem[0])
    assert lateral[-1] in branch.nodes  # the longer continuation taken ...
    assert branch.ambiguous_forks == (stem[-1],)  # ... and the fork said to be close
    only_long = analyse_skeleton(b.skeleton(), AnalysisConfig(fork_ambiguity_rival_share=1.0))
    assert _primary_on(only_long, stem[0]).ambiguous_forks == ()


def _hidden_continuation() -> tuple[Skeleton, list[int], list[int], list[int]]:
    """Trunk 0.4 m, two primaries of 0.8 m, and a third whose straight run of 0.2 m ends
    in a fork: a 0.08 m stub straight on, and the branch's far part 0.36 m long turning
    76 deg (a gap hid the stretch between; bridged, it joins at an angle)."""
    b = _Builder()
    top = b.run(0, (0, 0, 1), 0.40)[-1]
    b.run(top, direction(0, 40), 0.80)
    b.run(top, direction(180, 40), 0.80)
    base = b.run(top, direction(90, 30), 0.20)
    stub = b.run(base[-1], direction(90, 30), 0.08)
    far = b.run(base[-1], direction(180, 30), 0.36)
    return b.skeleton(), base, stub, far


def test_a_short_straight_path_with_a_long_enough_turn_is_rescued_and_flagged() -> None:
    skel, base, stub, far = _hidden_continuation()
    off = analyse_skeleton(skel, AnalysisConfig(rescue_short_candidates=False))
    # The scene warrants the test: the straightest path (0.28 m, under 0.4 of the longest
    # 0.8 m) is rejected and the branch is lateral.
    assert [r.start_node for r in off.rejected] == [base[0]]
    assert off.labels[far[-1]] == "lateral"
    st = analyse_skeleton(skel)
    branch = _primary_on(st, base[0])
    assert branch.nodes[1:] == tuple(base + far)
    assert branch.length == pytest.approx(0.56, abs=1e-6)
    assert branch.ambiguous_forks == (base[-1],)  # the overruled fork: the cut is flagged
    assert not branch.under_length_rule
    assert st.labels[stub[-1]] == "lateral" and st.rejected == ()


def test_a_short_candidate_without_a_long_enough_path_stays_rejected() -> None:
    b = _Builder()
    top = b.run(0, (0, 0, 1), 0.40)[-1]
    b.run(top, direction(0, 40), 0.80)
    b.run(top, direction(180, 40), 0.80)
    base = b.run(top, direction(90, 30), 0.20)
    b.run(base[-1], direction(90, 30), 0.08)
    b.run(base[-1], direction(180, 30), 0.24)  # 0.44 m in all: under the 50 cm rule
    st = analyse_skeleton(b.skeleton())
    assert [r.start_node for r in st.rejected] == [base[0]]
    assert len(st.primaries) == 2


def test_the_open_center_trunk_goes_on_into_the_child_carrying_the_crown() -> None:
    """On a thick old trunk a primary's chain can leave straighter than the trunk's own
    (it grows up the trunk's surface): here straight up for 8 cm before it turns out,
    while the trunk goes on 20 deg off vertical for 16 cm to where three primaries part.
    The least turn alone ends the trunk on the light chain, and the three primaries above
    share the trunk's top stretch; with the crown's weight the trunk reaches their fork."""
    b = _Builder()
    top = b.run(0, (0, 0, 1), 0.32)[-1]
    up = b.run(top, (0, 0, 1), 0.08)
    light = b.run(up[-1], direction(90, 30), 0.72)
    stem = b.run(top, direction(270, 70), 0.16)
    tips = [b.run(stem[-1], direction(az, 35), 0.80)[-1] for az in (270, 30, 150)]
    skel = b.skeleton()
    least = analyse_skeleton(skel, AnalysisConfig(trunk_weight_ratio=0.0))
    # The scene warrants the test: the trunk ends on the light chain.
    assert least.trunk[-1] == up[0] and stem[-1] not in least.trunk
    st = analyse_skeleton(skel)
    assert st.trunk[-1] == stem[-1]
    assert sorted((br.nodes[1], br.nodes[-1]) for br in st.primaries) == sorted(
        [(up[0], light[-1])] + [(stem[-1] + 1 + 20 * k, tip) for k, tip in enumerate(tips)])
    assert all(br.length == pytest.approx(0.8, abs=1e-6) for br in st.primaries)


def test_a_young_trunk_walk_stopped_near_a_primarys_tip_is_cut_back_to_the_top() -> None:
    """A young open-center tree's top primary rises 25 deg off the trunk, so the walk runs
    up it, and stops 8 cm from its end where its last two twigs part (both turn too
    much): not at a free tip, but in that primary's end all the same (hard tree 144)."""
    b = _Builder()
    top = b.run(0, (0, 0, 1), 0.36)[-1]
    side = b.run(top, direction(0, 45), 0.40)
    steep = b.run(top, direction(180, 65), 0.44)
    twig_a = b.run(steep[-1], direction(130, 30), 0.08)
    b.run(steep[-1], direction(230, 30), 0.04)
    skel = b.skeleton()
    # The scene warrants the test: the walk itself ends at the twigs' fork.
    assert trunk_nodes(skel, AnalysisConfig(short_primary_min_length=0.0))[-1] == steep[-1]
    st = analyse_skeleton(skel)
    assert st.trunk[-1] == top
    ends = sorted((br.nodes[1], br.nodes[-1]) for br in st.primaries)
    assert ends == sorted([(side[0], side[-1]), (steep[0], twig_a[-1])])
