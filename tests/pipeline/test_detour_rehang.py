"""A primary's far part that growth reached from a lateral (the path detoured into the
lateral) is hung back on the primary's line, and the primary is measured along it; the
cut stays flagged."""

from __future__ import annotations

import numpy as np

from pipeline.detour_rehang import rehang_detours
from pipeline.pruning_flags import FORK_AMBIGUOUS, GAP_BRIDGED, flag_pruning_points
from pipeline.skeleton_analysis import AnalysisConfig, Branch, TreeStructure, analyse_skeleton
from pipeline.skeleton_fit import fit_points
from pipeline.space_colonization import Skeleton
from tests.pipeline.chain_skeleton import LATERAL, LINE, WIDE, R, detour_tree

TURN = np.array([0.0, 0.0, 0.6]) + 0.35 * LINE  # where detour_tree's first primary turns


def _along_x(structure: TreeStructure) -> Branch:  # the primary built along +x
    return max((b for b in structure.branches if b.kind == "primary"),
               key=lambda b: float(b.polyline[-1][0]))


def test_the_far_part_is_hung_from_the_turn_and_the_primary_follows_its_line() -> None:
    skel = detour_tree("line")
    before = _along_x(analyse_skeleton(skel))
    assert np.linalg.norm(before.polyline[-1] - (TURN + 0.55 * LATERAL)) < 0.01  # detoured
    rehung = rehang_detours(skel, analyse_skeleton(skel), AnalysisConfig())
    assert len(rehung.moved) == 1
    moved = rehung.moved[0]
    assert rehung.skeleton.bridged is not None and rehung.skeleton.bridged[moved]
    anchor = int(rehung.skeleton.parent[moved])
    assert np.linalg.norm(rehung.skeleton.nodes[anchor] - TURN) < 0.03  # hung from the turn
    assert np.array_equal(np.delete(rehung.skeleton.parent, moved),
                          np.delete(skel.parent, moved))  # only that parent changed
    after = analyse_skeleton(rehung.skeleton, prefer=frozenset(rehung.moved))
    primary = _along_x(after)
    assert np.linalg.norm(primary.polyline[-1] - (TURN + 0.50 * LINE)) < 0.01
    assert anchor in primary.nodes and moved in primary.nodes
    lateral_tip = int(np.argmin(np.linalg.norm(skel.nodes - (TURN + 0.55 * LATERAL), axis=1)))
    assert after.labels[lateral_tip] == "lateral"
    # The cut lies at 2/3 of the primary's new length, and it is flagged: bridged, and the
    # fork where the path was sent along the line.
    cut = after.pruning_points[primary.id - 1]
    assert abs(cut.distance_from_branch_start - 2.0 / 3.0 * primary.length) < 0.02
    points = rehung.skeleton.nodes
    flagged = flag_pruning_points(after, rehung.skeleton, points,
                                  fit_points(rehung.skeleton, points, R), R, WIDE)
    flags = flagged.pruning_points[primary.id - 1].flags
    assert GAP_BRIDGED in flags and FORK_AMBIGUOUS in flags


def test_nothing_is_moved_without_a_side_on_the_line_or_with_the_rule_off() -> None:
    for side in (None, "away"):
        skel = detour_tree(side)
        assert rehang_detours(skel, analyse_skeleton(skel), AnalysisConfig()).moved == ()
    skel: Skeleton = detour_tree("line")
    for cfg in (AnalysisConfig(rehang_detours=False), AnalysisConfig(flag_detour_turn_rad=0.0),
                AnalysisConfig(rehang_min_side=0.5)):  # the side is about 0.4 m
        rehung = rehang_detours(skel, analyse_skeleton(skel), cfg)
        assert rehung.moved == () and rehung.skeleton is skel


def test_a_turn_where_the_grower_bridged_a_gap_is_no_detour_to_undo() -> None:
    # The path's turn at a bridge the grower made is that bridge's misalignment: the
    # path is on the primary's far part already (hard trees 106, 177), so nothing moves.
    skel = detour_tree("line")
    near_turn = int(np.argmin(np.linalg.norm(skel.nodes - (TURN + 0.04 * LATERAL), axis=1)))
    bridged = np.zeros(skel.size, dtype=bool)
    bridged[near_turn] = True
    marked = Skeleton(skel.nodes, skel.parent, bridged=bridged,
                      parameters=skel.parameters)
    assert rehang_detours(marked, analyse_skeleton(marked), AnalysisConfig()).moved == ()
    far_tip = int(np.argmin(np.linalg.norm(skel.nodes - (TURN + 0.50 * LINE), axis=1)))
    bridged[near_turn], bridged[far_tip] = False, True  # a bridge elsewhere: no matter
    marked = Skeleton(skel.nodes, skel.parent, bridged=bridged,
                      parameters=skel.parameters)
    assert len(rehang_detours(marked, analyse_skeleton(marked), AnalysisConfig()).moved) == 1
