"""Configuration of the skeleton analysis (trunk, primaries, laterals, pruning points):
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`pipeline.skeleton_analysis`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class AnalysisConfig:
    trunk_max_turn_rad: float = opt(
        math.radians(30.0),
        "the trunk goes on through a vertex while the least turn there stays within "
        "this, rad (the paper gives no value)",
        min=0.0, max=math.pi
    )
    trunk_max_length: float = opt(
        0.8, "an open-center trunk is short (paper: 0.3-0.6 m): a least-turn trunk longer "
        "than this has run up a steep primary and is cut back to the highest fork "
        "below it where a primary-length branch leaves, m; 0: no cap (paper)",
        min=0.0
    )
    trunk_spur_length: float = opt(
        0.10, "the trunk does not follow a child whose subtree reaches less than this (a "
        "noise spur or a stub), while a longer one exists, m",
        min=0.0
    )
    trunk_spur_share: float = opt(
        0.2, "nor a child leading on less than this share of the farthest-leading child "
        "(0: off)", min=0.0, max=1.0
    )
    junction_reach: float = opt(
        0.25, "beyond the trunk top, a fork this close (path length) where two "
        "primary-length branches part, in the trunk's direction, continues the trunk "
        "there (space colonization pulls nodes sideways at crowded junctions), m; 0: "
        "off (paper)",
        min=0.0
    )
    top_fork_merge_length: float = opt(
        0.08, "a fork this close below the trunk top (along a single-child chain) becomes "
        "the top, so every primary parting there starts there, m; 0: paper",
        min=0.0
    )
    trunk_top_max_rise: float = opt(
        0.30, "open-center: the trunk goes on up the top primary while that runs along the "
        "trunk's axis, to where the line fitted to the primary's first part "
        "(axis_start_fit_length, _max_residual, _min_angle_rad, _miss_radii) crosses the "
        "axis, at most this far above the walk's top (pipeline/trunk_top.py: a steep top "
        "primary otherwise takes in the trunk above the last side fork), m; 0: off",
        min=0.0
    )
    min_primary_length: float = opt(
        0.50, "candidate primaries shorter than this are rejected, m", min=0.0
    )
    trunk_side_width: float = opt(
        1.25, "a candidate primary whose first part stays within this many trunk radii of "
        "the trunk's axis, running along it, is a chain grown on the trunk's surface (a "
        "thick trunk grows parallel chains): that part is trunk, the primary starts where "
        "it leaves; 0: off",
        min=0.0
    )
    trunk_side_max_angle_rad: float = opt(
        math.radians(15.0), "... running along it: its part within trunk_side_width is "
        "longer than that width over the sine of this angle (a primary leaving the trunk "
        "at a larger angle is out of it sooner), rad",
        min=0.0, max=math.pi / 2
    )
    axis_start_fit_length: float = opt(
        0.17, "a primary begins where the line fitted to this much of its first part "
        "(past axis_start_skip) crosses the trunk's axis, when it does "
        "(pipeline/primary_start.py: a shallow primary forks late from a thick trunk), "
        "m; 0: at the skeleton's fork (paper)",
        min=0.0
    )
    axis_start_skip: float = opt(
        0.03, "... the fitted part starts this far along the primary (its first node "
        "past the fork is pulled toward the junction), m",
        min=0.0
    )
    axis_start_clear_radii: float = opt(
        1.0, "... and past its last node (within axis_start_max_drop of the fork) within "
        "this many trunk radii of the trunk's axis: the primary's own part, not a chain "
        "along the trunk's surface",
        min=0.0
    )
    axis_start_max_residual: float = opt(
        0.01, "... only where that part is straight: its nodes' RMS distance from the "
        "line at most this (a path that first runs up the trunk's surface and then out "
        "bends), m",
        min=0.0
    )
    axis_start_min_angle_rad: float = opt(
        math.radians(10.0), "... only where the line crosses the trunk's axis at least at "
        "this angle (a primary about parallel to the trunk has no crossing), rad",
        min=0.0, max=math.pi / 2
    )
    axis_start_miss_radii: float = opt(
        1.0, "... and passes within this many trunk radii of the axis", min=0.0
    )
    axis_start_max_drop: float = opt(
        0.30, "... and the crossing lies at most this far below the fork along the trunk, m",
        min=0.0
    )
    short_primary_min_length: float = opt(
        0.20, "a candidate under min_primary_length but at least this long, and at least "
        "short_primary_ratio of the longest candidate, is a short primary (a young tree's "
        "scaffold): kept with its cut flagged under_length_rule, never silently dropped, m; "
        "0: off (paper)",
        min=0.0
    )
    short_primary_ratio: float = opt(
        0.4, "a short primary is at least this fraction of the tree's longest candidate "
        "(a stub or a dead branch beside 1 m primaries stays rejected; 0.5 before stop 24, "
        "when junction side paths were held to it too)",
        min=0.0, max=1.0
    )
    junction_side_ratio: float = opt(
        0.5, "a junction side path under min_primary_length (junction_reach) is a short "
        "primary at this fraction of the tree's longest candidate (at short_primary_ratio "
        "before stop 24)",
        min=0.0, max=1.0
    )
    short_primary_near_length: float = opt(
        0.40, "a candidate at least this long (near the 50 cm rule) is a short primary at "
        "short_primary_near_ratio of the longest candidate already: beside one long "
        "scaffold a tree's other scaffolds of 0.4-0.5 m are primaries, m; 0: off",
        min=0.0
    )
    short_primary_near_ratio: float = opt(
        0.35, "... the fraction of the longest candidate such a candidate needs (stubs, "
        "dead branches and chains up the trunk's surface of 0.3-0.5 m beside 1.1-1.7 m "
        "primaries: 0.19-0.30 on the hard set)",
        min=0.0, max=1.0
    )
    rescue_short_candidates: bool = opt(
        True, "a candidate whose straightest path is too short for a primary (under the "
        "50 cm rule and no short primary) while its subtree holds a path of "
        "min_primary_length takes the straightest such path, its forks flagged "
        "fork_ambiguous (a primary whose continuation a gap hides, turned into a lateral "
        "at a fork); false: rejected (before stop 30)"
    )
    pruning_fraction: float = opt(
        2.0 / 3.0, "pruning point at this fraction of the primary's length from its start",
        min=0.0, max=1.0
    )
    form: str = opt(
        "open-center",
        "tree form: open-center (a short trunk, every branch parting at its top is a "
        "primary) or central-leader (the trunk goes on as the leader, the scaffold "
        "branches parting from it are the primaries, no cut on the leader)",
        choices=["open-center", "central-leader"]
    )
    primary_selection: str = opt(
        "continuation", "path chosen from a candidate start: at each fork the least change of "
        "direction weighed with length (continuation), the longest path (paper), or "
        "the whole path scored by length and summed fork turns (scored)",
        choices=["continuation", "longest", "scored"]
    )
    continuation_turn_weight: float = opt(
        2.0, "continuation selection: a child's score is the length it leads on (relative "
        "to the longest child) minus this times its turn (in units of pi)",
        min=0.0
    )
    leader_turn_weight: float = opt(
        5.0, "central-leader form: continuation_turn_weight of the walk up the leader (the "
        "leader is the straightest continuation; a scaffold near its top may be longer "
        "than the leader above it)",
        min=0.0
    )
    leader_tie_margin: float = opt(
        0.6, "central-leader form: where the walk up the leader finds children scoring "
        "within this of the best, the one whose whole path on (its length less "
        "leader_turn_cost for its turning) is best is the leader (pipeline/leader_path.py); "
        "0: the walk's best alone (0.11 until stop 29: hard tree 883 needed 0.48)",
        min=0.0
    )
    leader_turn_cost: float = opt(
        1.0, "leader_tie_margin: metres of length a radian of a whole path's turning costs",
        min=0.0
    )
    leader_chord_length: float = opt(
        0.2, "leader_tie_margin: a whole path's direction at a node is the chord from this "
        "far back along it, m",
        min=0.0
    )
    continuation_back_length: float = opt(
        0.40, "continuation selection: the incoming direction at a fork is the chord from "
        "at least this far back along the path (and at least turn_window edges), m; 0: "
        "turn_window edges only (0.25 m before: a path already drawn a few nodes onto a "
        "lateral's base saw the primary's own continuation as the turn)",
        min=0.0
    )
    fork_ambiguity_margin: float = opt(
        0.11, "a fork on a primary where another continuation scores within this of the one "
        "taken is ambiguous (flag fork_ambiguous)",
        min=0.0, max=1.0
    )
    fork_ambiguity_min_length: float = opt(
        0.15, "only a continuation leading on at least this far can make a fork ambiguous "
        "(spurs and short laterals do not), m",
        min=0.0
    )
    fork_ambiguity_rival_share: float = opt(
        0.5, "... or at least this share of the lead of the continuation taken, where that "
        "is less (near a primary's tip both are short); 1: fork_ambiguity_min_length only",
        min=0.0, max=1.0
    )
    length_weight: float = opt(
        1.0, "scored selection: weight of the path length (relative to the longest)", min=0.0
    )
    turn_weight: float = opt(
        0.5, "scored selection: weight of the summed turn at forks along the path (in units "
        "of pi)",
        min=0.0
    )
    trunk_weight_ratio: float = opt(
        0.5, "open-center trunk walk: the least-turning child, when it runs straight on "
        "(within half trunk_max_turn), is passed over for another within trunk_max_turn "
        "when it carries under this fraction of that one's wood (skeleton length below "
        "it); 0: the least turn alone (before stop 30)",
        min=0.0, max=1.0
    )
    turn_window: int = opt(
        2, "edges on each side of a vertex used to measure a turn (noise of short edges "
        "averages out)",
        min=1, max=10
    )
    flag_box_margin: float = opt(
        0.03, "a primary whose tip is this close to a pass-through box face is flagged "
        "far_end_unseen, m",
        min=0.0
    )
    flag_box_points_margin: float = opt(
        0.01, "a primary whose tip node's own cloud points come this close to a pass-through "
        "box face is flagged far_end_unseen, m",
        min=0.0
    )
    flag_image_edge_reach: float = opt(
        0.06, "a view's own cloud points this close to a primary's tip that come within "
        "flag_image_edge_pixels of that view's picture edge, the branch heading out of the "
        "picture and no other view seeing its end, flag it far_end_unseen (the camera saw "
        "the wood run out of its picture), m; 0: off",
        min=0.0
    )
    flag_image_edge_pixels: float = opt(
        2.0, "see flag_image_edge_reach: how close to the picture's edge, raw depth pixels",
        min=0.0
    )
    flag_image_edge_ahead: float = opt(
        0.05, "how far past a primary's tip, along its last direction, it is continued to "
        "tell whether it heads out of a view's picture, m",
        min=0.001
    )
    flag_image_edge_seen_radius: float = opt(
        0.05, "another view with flag_image_edge_seen_points of its own cloud this close to "
        "a primary's tip at a picture's edge resolved the wood there; with a clear line of "
        "sight past the tip (flag_image_edge_blocked_depth) it saw the branch end, m",
        min=0.0
    )
    flag_image_edge_seen_points: int = opt(
        5, "see flag_image_edge_seen_radius", min=1
    )
    flag_image_edge_blocked_depth: float = opt(
        0.03, "another view whose own points lie this much nearer than where a primary would "
        "go on past a tip at a picture's edge did not see that place (blocked); one with "
        "none there looked through it and the tip is the branch's, m",
        min=0.0
    )
    flag_tip_reach: float = opt(
        0.30, "unreached points this close beyond a primary's tip count toward "
        "far_end_unseen, m",
        min=0.0
    )
    flag_tip_unreached_points: int = opt(
        10, "this many unreached points beyond a primary's tip flag it far_end_unseen", min=1
    )
    flag_min_taper_ratio: float = opt(
        0.75, "a primary whose measured tip radius is at least this fraction of its start "
        "radius does not taper: far_end_unseen",
        min=0.0
    )
    flag_thick_tip_radius: float = opt(
        0.0065, "a primary whose measured radius over its last fifth is at least this, m, "
        "while tapering less than to flag_thick_tip_ratio, ends thick: it goes on "
        "unseen (far_end_unseen)",
        min=0.0
    )
    flag_thick_tip_ratio: float = opt(
        0.45, "see flag_thick_tip_radius: the tip / start radius ratio from which a thick "
        "tip counts",
        min=0.0
    )
    flag_shared_base_width: float = opt(
        2.0, "shared_base: a primary counts as running beside another while within this "
        "many trunk radii of it",
        min=0.0
    )
    flag_pulled_rms: float = opt(
        0.012, "pulled_path: a cut whose path, within flag_pulled_window either side, lies "
        "farther than this (RMS) from its fitted line is flagged (the skeleton is pulled "
        "toward a lateral or leaves there), m; 0: off",
        min=0.0
    )
    flag_leaf_blob_distance: float = opt(
        0.08, "gap_bridged: a primary whose path passes this close to a cluster of dead "
        "leaves left out of the growth (skeleton.leaf_blob_*) is flagged: the leaves hide "
        "part of it, so where it runs there (and its length) is unsure, m; 0: off",
        min=0.0
    )
    flag_thick_cut_ratio: float = opt(
        3.0, "pulled_path: a cut where the cloud around the path (the measured radius of "
        "the path's nodes within flag_thick_cut_window of it) is this many times as thick "
        "as the branch's median is flagged: another branch's points merge with it there "
        "(a lateral's base the skeleton did not fork at), so the cut may lie beside the "
        "wood; 0: off",
        min=0.0
    )
    flag_thick_cut_window: float = opt(
        0.03, "pulled_path: the arc either side of the cut whose nodes' measured radius is "
        "compared (at least half the growth step, so that a node is in it), m",
        min=0.0
    )
    flag_off_wood_margin: float = opt(
        0.01, "pulled_path: a cut is flagged when the cloud in a slab across the branch at "
        "the cut (flag_off_wood_slab either side, within flag_off_wood_reach branch radii "
        "or 3 cm of its line) is centred farther from it than the branch's radius plus "
        "this (the benchmark's 'on the branch' tolerance), or holds fewer than "
        "flag_off_wood_min_points points: the cut lies beside the seen wood, m; 0: off",
        min=0.0
    )
    flag_off_wood_slab: float = opt(
        0.01, "pulled_path: half-width of that slab along the branch, m", min=0.001
    )
    flag_off_wood_reach: float = opt(
        3.0, "pulled_path: the slab's reach from the cut, in branch radii (at least 3 cm)",
        min=1.0
    )
    flag_off_wood_min_points: int = opt(
        5, "pulled_path: fewer points than this in the slab: no wood seen at the cut", min=1
    )
    cut_on_wood_margin: float = opt(
        0.01, "a pruning point whose cross-section of seen wood (the cloud in a slab "
        "cut_on_wood_slab either side, within cut_on_wood_reach branch radii or "
        "cut_on_wood_min_reach of its line) is centred farther from it than the branch's "
        "radius plus this is moved onto that wood, and flagged pulled_path "
        "(pipeline/cut_on_wood.py), m; negative: never moved",
        min=-1.0, max=1.0
    )
    cut_on_wood_slab: float = opt(
        0.015, "... half-width of that slab along the branch, m", min=0.001, max=0.1
    )
    cut_on_wood_reach: float = opt(
        3.0, "... the slab's reach from the cut, in branch radii", min=1.0, max=20.0
    )
    cut_on_wood_min_reach: float = opt(
        0.04, "... and at least this, m", min=0.005, max=0.2
    )
    flag_pulled_window: float = opt(
        0.10, "pulled_path: the arc either side of the cut whose straightness is measured, m",
        min=0.0
    )
    flag_detour_turn_rad: float = opt(
        math.radians(30.0), "fork_ambiguous: a path that turns more than this off its line "
        "(its last flag_detour_window before a node against its next) before the cut, while "
        "a side subtree leaving within flag_detour_reach farther on goes on along that line "
        "(its end within flag_detour_align_rad of it), may have left the primary for a "
        "lateral: the primary may continue along the side (flagged; rehang_detours then hangs "
        "the side from the turn), rad; "
        "0: off",
        min=0.0, max=math.pi
    )
    flag_detour_align_rad: float = opt(
        math.radians(10.0), "... the side's end (flag_detour_window along its longest path) "
        "lies within this angle of the line, seen from where the path turned, and within "
        "0.4 flag_detour_window of the line, rad",
        min=0.0, max=math.pi / 2
    )
    flag_detour_window: float = opt(
        0.15, "... the arc over which the line, the path's onward direction and the side's "
        "direction are measured (the turn lies at least this far along the primary), m",
        min=0.01
    )
    flag_detour_reach: float = opt(
        0.30, "... how far past the turn along the path the side may leave, m", min=0.0
    )
    flag_detour_min_side: float = opt(
        0.15, "... the side subtree's longest path is at least this long, m", min=0.0
    )
    flag_hook_turn_rad: float = opt(
        math.radians(45.0), "fork_ambiguous: a primary whose path's tail (flag_hook_min_tail "
        "to flag_hook_max_tail of it, the chord to the tip) turns more than this off its line "
        "over the flag_hook_window before it hooks onto a lateral near the tip: it may end "
        "at the turn (pipeline/tip_hook.py), rad; 0: off",
        min=0.0, max=math.pi
    )
    flag_hook_window: float = opt(
        0.15, "... the arc before the turn over which the path's line is measured, m",
        min=0.01
    )
    flag_hook_min_tail: float = opt(
        0.05, "... the shortest tail measured (shorter: the tip's own wobble), m", min=0.0
    )
    flag_hook_max_tail: float = opt(
        0.25, "... the longest tail measured (longer: a bend of the primary itself), m",
        min=0.0
    )
    twin_merge: bool = opt(
        True, "two chains leaving a fork side by side on a thick stem (one on each camera's "
        "half of the bark) are merged into one before the analysis (pipeline/twin_chains.py)"
    )
    twin_width_radii: float = opt(
        2.0, "twin_merge: the chains stay within this many local radii (the fork's node "
        "radius from the cloud) of each other", min=0.0
    )
    twin_min_length: float = opt(
        0.15, "twin_merge: ... over at least this much of their length, m", min=0.0
    )
    twin_max_divergence: float = opt(
        0.10, "twin_merge: ... and their separation grows by less than this per metre along "
        "that stretch (two branches parting at 12 deg grow 0.21 m/m apart)", min=0.0
    )
    twin_max_angle_rad: float = opt(
        0.35, "twin_merge: ... and each runs within this of the stem's direction below the "
        "fork over that stretch (a chord), radians (20 deg)", min=0.0, max=1.6
    )
    twin_max_length: float = opt(
        1.5, "twin_merge: how far up each chain is followed, m", min=0.0
    )
    rehang_detours: bool = opt(
        True, "where fork_ambiguous finds a detour (flag_detour_*), hang the side subtree "
        "that goes on along the line from the node where the path turned (a bridged edge "
        "across the hidden stretch) and label again: the primary is then measured along "
        "its line (its cut stays flagged, gap_bridged); false keeps the path (flag only)"
    )
    rehang_min_side: float = opt(
        0.18, "rehang_detours: only a side subtree whose longest path is at least this long "
        "is hung back (a shorter one was as often a lateral's twig: hard trees 116, 187, "
        "308, 364), m",
        min=0.0
    )
    unreached_branch_min_points: int = opt(
        50, "a cluster of at least this many points the skeleton never reached (farther "
        "than the search radius), within skeleton.apart_distance of it, elongated, long "
        "and neither near vertical nor near horizontal (unreached_branch_*) is a branch "
        "the skeleton may lack: CHECK (pipeline/unreached_branches.py); 0: off",
        min=0
    )
    unreached_branch_min_elongation: float = opt(
        10.0, "... its first principal variance at least this times its second", min=1.0
    )
    unreached_branch_min_length: float = opt(
        0.15, "... at least this long along its axis, m", min=0.0
    )
    unreached_branch_min_rise_rad: float = opt(
        math.radians(5.0), "... its axis at least this far above the horizontal (a wire "
        "is not a branch), rad", min=0.0, max=math.pi / 2
    )
    unreached_branch_max_rise_rad: float = opt(
        math.radians(75.0), "... and at most this (a post or a ball's stand is not), rad",
        min=0.0, max=math.pi / 2
    )
    unreached_aimed_min_points: int = opt(
        20, "a smaller unreached piece of at least this many points also counts (CHECK) "
        "when its line points back at the trunk (a primary hidden at its base, seen only "
        "as pieces: hard tree 510): within unreached_aimed_max_distance of the skeleton, "
        "elongated, long, its axis between the unreached_branch rise limits, and its line "
        "extended past its end passing within unreached_aimed_miss_radii trunk radii + "
        "unreached_aimed_miss_margin of a trunk node; 0: off",
        min=0
    )
    unreached_aimed_min_elongation: float = opt(
        8.0, "... its first principal variance at least this times its second", min=1.0
    )
    unreached_aimed_min_length: float = opt(
        0.08, "... at least this long along its axis, m", min=0.0
    )
    unreached_aimed_max_distance: float = opt(
        0.60, "... its nearest point at most this far from the skeleton, m", min=0.0
    )
    unreached_aimed_miss_radii: float = opt(
        2.0, "... its line within this many trunk radii ...", min=0.0
    )
    unreached_aimed_miss_margin: float = opt(
        0.02, "... plus this of a trunk node, m", min=0.0
    )
    flag_shared_base_length: float = opt(
        0.15, "shared_base: a primary running beside another for more than this from their "
        "start is flagged (its start, and the cut by a third of this, unsure), m",
        min=0.0
    )
    flag_long_side_length: float = opt(
        0.8, "shared_base: a primary with a side branch labelled lateral at least this long, "
        "leaving at least flag_long_side_min_along from its start and at least "
        "flag_long_side_share as long as the path's rest past it, is flagged (the side may "
        "be a primary, the path below it trunk), m; 0: off",
        min=0.0
    )
    flag_long_side_share: float = opt(
        0.7, "... the side's length against the primary's rest past the junction",
        min=0.0
    )
    flag_long_side_min_along: float = opt(
        0.15, "... the junction lies at least this far along the primary (nearer, the side "
        "parts from the trunk's top: shared_chain's case), m",
        min=0.0
    )
    flag_shared_chain_nodes: int = opt(
        2, "shared_base: a primary whose path shares this many skeleton nodes or more past "
        "its fork with another primary's (one chain for both: they part above the trunk) "
        "is flagged; 0: off",
        min=0
    )
    flag_thick_start_ratio: float = opt(
        0.85, "shared_base: a primary whose first nodes' measured radius stays at least "
        "this fraction of the trunk radius (pipeline.shared_base.trunk_thick_start) ...",
        min=0.0
    )
    flag_thick_start_length: float = opt(
        0.20, "... over more than this took in trunk wood: the trunk's top was found too "
        "low, so its start, length and cut are unsure (flagged), m; 0: off", min=0.0
    )
    flag_thin_trunk_ratio: float = opt(
        0.6, "shared_base: trunk nodes whose measured radius is under this fraction of the "
        "trunk radius are a branch the trunk path ran into, not trunk",
        min=0.0, max=1.0
    )
    flag_parallel_trunk_length: float = opt(
        0.20, "shared_base: a primary whose first part runs up along the trunk (within "
        "flag_parallel_trunk_width trunk radii of its path and flag_parallel_trunk_angle "
        "of its direction) for more than this is flagged, m; 0: off",
        min=0.0
    )
    flag_parallel_trunk_width: float = opt(
        2.0, "... within this many trunk radii of the trunk's path (two chains on opposite "
        "sides of a thick trunk lie up to a diameter apart)", min=0.0
    )
    flag_parallel_trunk_angle_rad: float = opt(
        math.radians(20.0), "... and this close to the trunk's direction, rad",
        min=0.0, max=math.pi / 2
    )
    flag_thin_trunk_length: float = opt(
        0.10, "shared_base: a primary that begins at the trunk's top after more than this "
        "of such thin trunk is flagged (it started lower: its length and cut unsure), m",
        min=0.0
    )
    doubt_thin_trunk_top: bool = opt(
        True, "open-center form: a trunk whose top is branch-thin over more than "
        "flag_thin_trunk_length, where no primary begins, makes the verdict CHECK: the "
        "trunk ran up a branch, a primary may be missing (pipeline/structure_doubts.py)"
    )
    doubt_near_primaries: bool = opt(
        True, "a junction side path of short-primary length turned down by "
        "junction_side_ratio but reaching short_primary_ratio makes the verdict CHECK: a "
        "young primary grown as a lateral? (pipeline/structure_doubts.py)"
    )
    doubt_near_primary_reach: float = opt(
        0.12, "... when it parts within this of the other primary's beginning (farther "
        "out it was a mature primary's lateral on the hard sets), m", min=0.0
    )
    cut_fork_clearance: float = opt(
        0.03, "a pruning point closer than this (along the primary) to a fork on it, where "
        "a lateral leaves and the skeleton's nodes are pulled toward the lateral, moves "
        "along the primary to the nearest place this clear of every fork; 0: the 2/3 point "
        "as it falls, m",
        min=0.0
    )
    cut_max_shift: float = opt(
        0.06, "the farthest a pruning point moves along the primary to clear a fork, m",
        min=0.0
    )
    tangent_half_window: float = opt(
        0.04, "pruning direction: chord of the polyline this far either side, m", min=0.0
    )
    clutter_ground_height: float = opt(
        0.20, "a skeleton part reaching within this of the root's height, away from the "
        "trunk's foot, runs down to the ground: not wood (a post, weeds), cut away before "
        "analysis (pipeline/clutter_members.py), m; 0: off",
        min=0.0
    )
    clutter_ground_offset: float = opt(
        0.25, "ground nodes count only this far from the root horizontally (the trunk's "
        "own foot and a leaning trunk's base are not clutter), m",
        min=0.0
    )
    clutter_descent_tolerance: float = opt(
        0.05, "walking up from a ground node toward the root, the path may dip this much "
        "(noise, a level wire) before the walk ends at the run's junction, m",
        min=0.0
    )
    clutter_line_radius: float = opt(
        0.08, "a removed run standing on a vertical member straight to within half of this "
        "is a post; a chain on its line (within this: a post's half width, 4-6 cm, plus "
        "the skeleton on its faces) over a post's length is removed too, m",
        min=0.0
    )
    clutter_line_fraction: float = opt(
        0.7, "a chain on a post's line is removed when this fraction of its subtree lies "
        "within clutter_line_radius of the line (a branch crossing it goes on past it)",
        min=0.0, max=1.0
    )
    clutter_post_max_tilt_rad: float = opt(
        math.radians(20.0), "a post stands within this of vertical, rad", min=0.0,
        max=math.pi / 2
    )
    clutter_min_member_length: float = opt(
        0.30, "a post's straight foot is at least this long, m",
        min=0.0
    )
    clutter_post_piece_length: float = opt(
        0.15, "once a post is found (its foot), a chain on its line is removed when its "
        "subtree spans at least this along it: the post's top above where a branch "
        "touches it is often under clutter_min_member_length, m",
        min=0.0
    )
    clutter_rescue_min_length: float = opt(
        0.15, "a removed chain grown out of the clutter (a branch's far part reached through "
        "the post it touches) at least this long and not clutter itself is put back, m",
        min=0.0
    )
    clutter_reattach_distance: float = opt(
        0.15, "a chain put back hangs from the nearest kept node if one is this close "
        "(about the occlusion bridge), else it stays removed; a primary passing this close "
        "to a node where clutter was cut away is flagged clutter_cut, m",
        min=0.0
    )
    leaf_cluster_max_extent: float = opt(
        0.15, "a side chain from a fork off the trunk and main axis that ends within this "
        "of the fork, in at least leaf_cluster_min_tips tips, on points scattered in 3-D "
        "(leaf_cluster_min_scatter) is a cluster of dead leaves, not wood: removed "
        "(pipeline/leaf_clusters.py), m; 0: off",
        min=0.0
    )
    leaf_cluster_min_tips: int = opt(
        2, "... it ends in at least this many tips (a twig's or lateral's tip is one)",
        min=1
    )
    leaf_cluster_end_min_hold: float = opt(
        0.3, "... a chain that is its branch's own end (it goes on farther than the branch "
        "beside it) is taken only this far or farther out along the skeleton from the main "
        "axis (trunk and leader or longest primary): a young tree's short primary forking "
        "at its end is wood, m",
        min=0.0
    )
    leaf_cluster_min_scatter: float = opt(
        0.2, "... and its nearest cloud points spread in 3-D: the smallest eigenvalue of "
        "their covariance is at least this share of the largest (a branch's points lie "
        "along a line, about 0.01)",
        min=0.0, max=1.0
    )
    tail_min_descent: float = opt(
        0.25, "a primary's path that, past its highest point, comes down at least this far "
        "while its measured radius grows steadily (tail_min_correlation, "
        "tail_thicken_ratio) runs into another tree's branch or a post: it is ended at its "
        "highest point (pipeline/foreign_tail.py), flagged far_end_unseen, m; 0: off",
        min=0.0
    )
    tail_bridge_window: float = opt(
        0.15, "a primary's path that, past its highest point, comes down at least "
        "tail_min_descent after crossing nodes grown across an occlusion gap (from this far "
        "before the highest point on) ran across the gap into another tree's crown: it is "
        "ended before the gap (or at the highest point), flagged far_end_unseen, m",
        min=0.0
    )
    wire_min_length: float = opt(
        0.2, "a primary's path is ended where a stretch this long begins that stays within "
        "wire_max_offset of a straight line and rises or falls at most wire_max_rise (a "
        "trellis wire; the simulated orchards' true primaries: at most 6 cm), flagged "
        "far_end_unseen, m; 0: off",
        min=0.0
    )
    wire_max_rise: float = opt(
        0.015, "... the most such a stretch rises or falls over its length, m", min=0.0
    )
    wire_max_offset: float = opt(
        0.01, "... the farthest its nodes lie from its fitted line, m", min=0.0
    )
    wire_max_radius: float = opt(
        0.008, "... and the radius measured from the cloud along it is at most this (its "
        "median; a 3 mm wire measures 1-6 mm at the Kinect's spacing), m", min=0.0
    )
    tail_min_correlation: float = opt(
        0.7, "... the rank correlation of the measured radius with the arc over that "
        "descent is at least this",
        min=-1.0, max=1.0
    )
    tail_thicken_ratio: float = opt(
        2.0, "... and the radius where it is thickest past the highest point (the "
        "descent and the correlation are judged up to there) is at least this many times "
        "its smallest before (3-node running medians)",
        min=1.0
    )
