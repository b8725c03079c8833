"""Skeleton analysis (Fu et al. 2022, section 5.1-5.2): trunk, primary branches, laterals
and the pruning points at 2/3 of each primary's length.

The skeleton's parent -> child edges form the directed graph G(C, E). The trunk starts
at the root's edge and follows, at each vertex, the out-edge that turns least, while the
turn stays within `trunk_max_turn_rad`. Beginning points are trunk vertices with several
out-edges, and the trunk top. Each non-trunk successor of a beginning point starts one
candidate primary (beginning on the trunk's axis below the fork where its first straight
part, extended back, meets it: pipeline.primary_start). By default
(`primary_selection = "continuation"`, the paper's future work) the path goes on at
each fork into the child with the least change of direction, weighed with the length
that child leads on; the paper's rule ("longest") takes the
longest path through the subtree. Candidates shorter than `min_primary_length` are
rejected (spurs near forks, short dead branches) unless they are short primaries (a
young tree's scaffolds: `short_primary_min_length`, `short_primary_ratio`), kept with
their cut flagged; every node that is neither trunk nor primary is lateral. A fork
where two continuations score within `fork_ambiguity_margin` is recorded on the branch
(the pruning point's `fork_ambiguous` flag).

`form = "central-leader"`: the trunk goes on through the whole leader (the trunk's
continuation to its top) and the scaffold branches parting from it are the primaries;
the leader carries no cut.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from pipeline.foreign_tail import path_end
from pipeline.leader_path import whole_path_values
from pipeline.pipe_model import subtree_weights
from pipeline.polyline import arc_lengths, polyline_distances, polyline_length
from pipeline.primary_start import axis_start
from pipeline.skeleton_analysis_config import AnalysisConfig  # re-exported: the light config module
from pipeline.skeleton_errors import NoTrunkError
from pipeline.space_colonization import Skeleton
from pipeline.trunk_top import trunk_top_extension


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields, not objects
class Branch:
    id: int
    kind: str  # "trunk" or "primary"
    nodes: tuple[int, ...]  # skeleton node indices from the beginning point to the end
    length: float
    polyline: np.ndarray  # (K, 3)
    ambiguous_forks: tuple[int, ...] = ()  # nodes where two continuations scored close
    trunk_run: float = 0.0  # m of the candidate that ran beside the trunk (taken as trunk)
    tail_cut: float = 0.0  # m of the path's end dropped as not its wood (foreign_tail)
    tail_reason: str = ""  # why it was dropped (words)
    under_length_rule: bool = False  # a short primary: under min_primary_length (flagged)
    # The trunk node where the skeleton forks into it, when its beginning was moved down
    # to where its axis meets the trunk's (pipeline.primary_start); None: nodes[0].
    fork_node: int | None = None

    @property
    def fork(self) -> int:
        """The trunk node the skeleton forks into this branch at."""
        return self.nodes[0] if self.fork_node is None else self.fork_node

    def grown_polyline(self, nodes: np.ndarray) -> np.ndarray:
        """The polyline as the skeleton grew it: from its fork, not the inferred start."""
        if self.fork_node is None:
            return self.polyline
        return np.vstack([nodes[self.fork_node], self.polyline[1:]])


@dataclass(frozen=True, eq=False)
class PruningPoint:
    id: int
    branch_id: int
    position: np.ndarray  # (3,)
    direction: np.ndarray  # (3,) unit tangent toward the tip
    distance_from_branch_start: float
    branch_length: float
    branch_radius: float | None  # None until model radii are attached
    edge: tuple[int, int]  # skeleton nodes (parent, child) of the segment holding it
    edge_fraction: float  # position along that edge, 0 at the parent
    flags: tuple[str, ...] = ()  # doubts about this cut (pipeline/pruning_flags.py)
    flag_reasons: tuple[str, ...] = ()  # the flags in words, for the operator
    confidence: float = 1.0  # 0..1, lowered by each flag


@dataclass(frozen=True)
class RejectedCandidate:
    beginning_node: int
    start_node: int
    length: float


@dataclass(frozen=True)
class NearPrimary:
    """A junction side path of short-primary length that missed junction_side_ratio but
    would pass short_primary_ratio (a young primary labelled lateral?)."""
    primary_id: int  # the primary it parts from
    start: int  # the side path's first node
    at: float  # m along that primary's path from its beginning point
    length: float  # m, the side path's own length
    ratio: float  # its length over the tree's longest candidate


@dataclass(frozen=True, eq=False)
class TreeStructure:
    labels: tuple[str, ...]  # per skeleton node: "trunk", "primary" or "lateral"
    trunk: tuple[int, ...]  # node indices from the root to the trunk top
    beginning_points: tuple[int, ...]
    branches: tuple[Branch, ...]  # the trunk (id 0) then the primaries
    pruning_points: tuple[PruningPoint, ...]
    rejected: tuple[RejectedCandidate, ...]
    near_primaries: tuple[NearPrimary, ...] = ()

    @property
    def primaries(self) -> tuple[Branch, ...]:
        return tuple(b for b in self.branches if b.kind == "primary")


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else v


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """The angle between two vectors, rad (a zero vector counts as perpendicular)."""
    c = float(np.dot(_unit(a), _unit(b)))
    return math.acos(max(-1.0, min(1.0, c)))


def _path_to_root(parent: np.ndarray, node: int) -> list[int]:
    path = [node]
    while parent[path[-1]] >= 0:
        path.append(int(parent[path[-1]]))
    return path


def trunk_nodes(skeleton: Skeleton, config: AnalysisConfig | None = None) -> tuple[int, ...]:
    """The trunk's nodes from the root to the trunk top, as analyse_skeleton finds it.
    Raises NoTrunkError for a skeleton without an edge."""
    return tuple(_trunk(skeleton, skeleton.children(), config or AnalysisConfig()))


def _trunk(skel: Skeleton, children: list[np.ndarray], cfg: AnalysisConfig) -> list[int]:
    nodes = skel.nodes
    roots = skel.roots
    if len(roots) == 0 or skel.size < 2:
        raise NoTrunkError("the skeleton has no edge: it cannot hold a trunk")
    # Several roots only in hand-built skeletons: the lowest one, as in the paper.
    root = int(roots[np.argmin(nodes[roots, 2])])
    if len(children[root]) == 0:
        raise NoTrunkError("the skeleton's root has no child: it cannot hold a trunk")
    reach = subtree_reach(skel, children)

    def followable(v: int) -> np.ndarray:
        """Children worth following: spurs shorter than trunk_spur_length are not, nor
        children leading on less than trunk_spur_share of the farthest-leading one (a
        side chain near the base that dead-ends a few centimetres on is no trunk while
        the trunk's continuation carries the crown)."""
        kids = children[v]
        if len(kids) == 0:
            return kids
        lead = np.array([lead_length(nodes, reach, v, k) for k in kids])
        return np.asarray(kids)[_followable(lead, cfg)]

    # The beginning edge: the root's most upward edge (the trunk is near vertical).
    kids = followable(root)
    up = [float(_unit(nodes[k] - nodes[root])[2]) for k in kids]
    trunk = [root, int(kids[int(np.argmax(up))])]
    if cfg.form == "central-leader":
        # The leader is the trunk's continuation: follow it to its top, however it bends,
        # by the continuation score from the beginning edge on. Not after the least-turn
        # walk below: at a junction low on the leader a scaffold's nodes, pulled toward
        # the leader, can turn less than the leader's own next nodes, and the walk ran up
        # the scaffold (hard tree 45 with 1 % of its points dropped: the leader left at
        # 0.45 m along a 0.95 m scaffold, leading on 2.24 m against 0.95 m, and the tree
        # kept one primary of six). Its straightness rules: with the primaries' weight a
        # scaffold leaving the leader near its top, longer than the leader above it, took
        # the leader's place (hard tree 7: the leader ran up a 0.65 m scaffold leaving
        # about 45 deg off).
        # Never into a spur: on a thick trunk the chain can sit on the surface and cross
        # the trunk to go on, and a 3 cm spur straight on then scored better than the
        # crossing child leading on 2 m (tree 130 of a new set: the leader ended 0.33 m
        # up, a 6 cm trunk's radius, and the whole leader was taken for a primary).
        whole = None
        if cfg.leader_tie_margin > 0.0:
            whole = whole_path_values(nodes, skel.parent, children,
                                      topological_order(skel.parent, children), followable,
                                      cfg.leader_turn_cost, cfg.leader_chord_length)
        path, _ = _continuation_path(nodes, children, reach, trunk,
                                     replace(cfg, continuation_turn_weight=cfg.leader_turn_weight),
                                     skip_spurs=True, tie_break=whole)
        return path
    trunk_radius = float(skel.parameters.get("trunk_radius", float("nan")))
    wood = subtree_weights(skel, "length") if cfg.trunk_weight_ratio > 0.0 else None
    while True:
        cur = trunk[-1]
        kids = followable(cur)
        if len(kids) == 0:
            break
        # Chords over `turn_window` edges on each side: one node pulled toward a junction
        # makes a zigzag of two large local turns that a single-edge test would stop at.
        incoming = nodes[cur] - nodes[trunk[max(0, len(trunk) - 1 - cfg.turn_window)]]
        # Every path `turn_window` edges down through each child, not only straight on:
        # at a crowded junction a node pulled sideways can carry the trunk's real
        # continuation as its second child.
        turns = [min(angle_between(incoming, nodes[far] - nodes[cur])
                     for far in _descendants_at(children, int(k), cfg.turn_window - 1))
                 for k in kids]
        best = int(np.argmin(turns))
        if wood is not None:
            best = _heavier_within_turn(kids, turns, best, wood, cfg)
        # Only with a full chord behind: the root sits on the lowest slice's centroid, a
        # few cm off the axis above it, and its one edge alone made a 37 deg "turn" that
        # ended hard tree 5's trunk 4 cm up (its first primary then took in 22 cm of it).
        if turns[best] > cfg.trunk_max_turn_rad and len(trunk) > cfg.turn_window:
            hop = _hop_on_the_trunk(nodes, skel.parent, children, kids, incoming, cur, cfg,
                                    trunk_radius)
            if not hop:
                break
            trunk.extend(hop)
            continue
        trunk.append(int(kids[best]))
    if cfg.trunk_max_length > 0:
        trunk = _cap_trunk(skel, children, trunk, cfg)
    trunk = _off_the_tip(skel, children, trunk, reach, cfg)
    if cfg.junction_reach > 0:
        trunk = _extend_through_junction(skel, children, trunk, cfg)
    trunk = _extend_to_top_fork(skel, children, trunk, cfg.top_fork_merge_length)
    return trunk + trunk_top_extension(nodes, children, trunk, trunk_radius, reach, cfg)


def _heavier_within_turn(kids: np.ndarray, turns: list[float], best: int, wood: np.ndarray,
                         cfg: AnalysisConfig) -> int:
    """The child the open-center trunk walk goes on into: the one that turns least
    (`best`), unless it runs straight on (within half trunk_max_turn) while carrying
    under trunk_weight_ratio of the wood (skeleton length below it) another child within
    trunk_max_turn carries. On a thick old trunk a primary's chain can run straight up
    the trunk's surface while the trunk's own chain bends: the walk ended the trunk 12 cm
    low with two primaries hanging off the third (hard tree 385, the light chain 5 deg
    off the trunk's line, the one carrying the crown 23 deg). Not where the lightest
    child turns as well: at a young tree's top fork, two primaries 28 and 30 deg off,
    the heavier is a primary, not the trunk (hard tree 696)."""
    weight = wood[kids]
    heavy = int(np.argmax(weight))
    if heavy != best and turns[best] <= 0.5 * cfg.trunk_max_turn_rad \
            and turns[heavy] <= cfg.trunk_max_turn_rad \
            and weight[best] < cfg.trunk_weight_ratio * weight[heavy]:
        return heavy
    return best


def _followable(lead: np.ndarray, cfg: AnalysisConfig) -> np.ndarray:
    """Which children (by the length each leads on) a trunk may follow: not a spur shorter
    than trunk_spur_length, nor one leading on less than trunk_spur_share of the
    farthest-leading child; all of them when every one is such a spur."""
    keep = (lead >= cfg.trunk_spur_length) & (lead >= cfg.trunk_spur_share * lead.max())
    return keep if keep.any() else np.ones(len(lead), dtype=bool)


def _hop_on_the_trunk(nodes: np.ndarray, parent: np.ndarray, children: list[np.ndarray],
                      kids: np.ndarray, incoming: np.ndarray, cur: int, cfg: AnalysisConfig,
                      trunk_radius: float) -> list[int]:
    """The walk's one followable child turns too much over turn_window edges, but its
    own edge is a step across the trunk and one edge farther the chain is back within
    trunk_max_turn: the chain hopped across a thick trunk and goes on up it. Returns the
    nodes from the child to that farther node (taken whole: the hop itself would spoil
    the next chords), or [] when it is no such hop. No branch leaves there to end the
    trunk (new tree 159, a 5.4 cm trunk: 0.18 m up the chain stepped 3.4 cm across the
    trunk, its edge 75 deg off the trunk's line, a 37 deg turn over two edges and 16 deg
    over three; the trunk ended there, its 0.3 m above went into one primary and the
    tree's other two primaries were its laterals). At a fork the turn test stands as it
    is. The hop stays inside the trunk: the child and the farther node within
    trunk_side_width measured trunk radii of the trunk's line (no measured radius: no
    hop), and the child's edge turns twice trunk_max_turn or more, a step, not a bend
    (AdTree's tree7, whose walk had run up a limb: a 26 deg bend an edge; taken as a hop
    the trunk went a metre farther up the limb)."""
    if len(kids) != 1 or not (np.isfinite(trunk_radius) and trunk_radius > 0.0):
        return []
    kid = int(kids[0])
    if angle_between(incoming, nodes[kid] - nodes[cur]) < 2.0 * cfg.trunk_max_turn_rad:
        return []
    axis = _unit(incoming)

    def off_axis(v: int) -> float:
        rel = nodes[v] - nodes[cur]
        return float(np.linalg.norm(rel - (rel @ axis) * axis))

    width = cfg.trunk_side_width * trunk_radius
    if off_axis(kid) > width:
        return []
    for far in (int(v) for v in _descendants_at(children, kid, cfg.turn_window)):
        if (far != kid and off_axis(far) <= width
                and angle_between(incoming, nodes[far] - nodes[cur]) <= cfg.trunk_max_turn_rad):
            up = _path_to_root(parent, far)
            return up[: up.index(kid) + 1][::-1]
    return []


def _off_the_tip(skel: Skeleton, children: list[np.ndarray], trunk: list[int],
                 reach: np.ndarray, cfg: AnalysisConfig) -> list[int]:
    """An open-center trunk ends where its primaries part, never at a free tip: a walk
    that ran on to a leaf went up a primary rising within trunk_max_turn of the trunk
    (a young tree's top primary: its trunk and primary are both short, under the length
    cap, or no branch of the 50 cm rule's length leaves below the cap). Cut back to the
    highest fork where the part above is of short-primary length and a branch leaves
    that is too and is at least short_primary_ratio of that part (a primary beside a
    primary, not a lateral on one); that part is then a candidate primary. A walk that
    stopped at a fork less than short_primary_min_length from the tips is in that
    primary's end as well (hard tree 144: a young tree's 0.56 m top primary, rising 30
    deg off the trunk, taken up to 12 cm from its tip where its last laterals part)."""
    if cfg.short_primary_min_length <= 0.0 or reach[trunk[-1]] >= cfg.short_primary_min_length:
        return trunk
    nodes = skel.nodes
    floor = min(cfg.min_primary_length, cfg.short_primary_min_length)
    arc = arc_lengths(nodes[trunk])
    on_trunk = set(trunk)
    for i in range(len(trunk) - 2, 0, -1):
        above = arc[-1] - arc[i]
        if above < floor:
            continue
        v = trunk[i]
        need = max(floor, cfg.short_primary_ratio * above)
        sides = [int(k) for k in children[v] if int(k) not in on_trunk]
        if any(lead_length(nodes, reach, v, k) >= need for k in sides):
            return trunk[: i + 1]
    return trunk


def _cap_trunk(skel: Skeleton, children: list[np.ndarray], trunk: list[int],
               cfg: AnalysisConfig) -> list[int]:
    """Cut a too-long trunk back to its highest primary fork within trunk_max_length.

    In an open-center tree every branch above the trunk top is a primary; a primary that
    rises steeply (within trunk_max_turn of vertical) would otherwise be taken for the
    trunk's continuation, and the primaries parting at the true top would be lost."""
    nodes = skel.nodes
    arc = arc_lengths(nodes[trunk])
    if arc[-1] <= cfg.trunk_max_length:
        return trunk
    on_trunk = set(trunk)
    reach = subtree_reach(skel, children)
    for i in range(len(trunk) - 2, 0, -1):
        if arc[i] > cfg.trunk_max_length:
            continue
        v = trunk[i]
        sides = [int(k) for k in children[v] if int(k) not in on_trunk]
        edge = [float(np.linalg.norm(nodes[k] - nodes[v])) for k in sides]
        if any(reach[k] + e >= cfg.min_primary_length for k, e in zip(sides, edge, strict=True)):
            return trunk[: i + 1]
    return trunk


def _extend_through_junction(skel: Skeleton, children: list[np.ndarray], trunk: list[int],
                             cfg: AnalysisConfig) -> list[int]:
    """Carry the trunk top on to a nearby fork where two primary-length branches part.

    Where several primaries leave close together, space colonization pulls the nodes of
    the junction sideways, so the least-turn walk can stop a few centimetres below the
    real top (or turn into a primary) and the primaries parting there would be taken for
    laterals. A fork within `junction_reach` of the top whose chord from the top stays
    within trunk_max_turn of the trunk's direction is the real top."""
    nodes = skel.nodes
    reach = subtree_reach(skel, children)
    on_trunk = set(trunk)

    def long_children(v: int) -> int:
        return sum(lead_length(nodes, reach, v, k) >= cfg.min_primary_length
                   for k in children[v])

    while True:
        top = trunk[-1]
        base = trunk[max(0, len(trunk) - 1 - 3 * cfg.turn_window)]
        direction = nodes[top] - nodes[base]
        best: tuple[float, list[int]] | None = None
        stack: list[tuple[int, float, list[int]]] = [
            (int(k), float(np.linalg.norm(nodes[k] - nodes[top])), [int(k)])
            for k in children[top] if int(k) not in on_trunk]
        while stack:
            v, dist, path = stack.pop()
            if dist > cfg.junction_reach:
                continue
            if (len(children[v]) > 1 and long_children(v) >= 2
                    and angle_between(direction, nodes[v] - nodes[top]) <= cfg.trunk_max_turn_rad
                    and (best is None or dist < best[0])):
                best = (dist, path)
            stack += [(int(k), dist + float(np.linalg.norm(nodes[k] - nodes[v])), [*path, int(k)])
                      for k in children[v]]
        if best is None:
            return trunk
        trunk = trunk + best[1]
        on_trunk.update(best[1])


def lead_length(nodes: np.ndarray, reach: np.ndarray, top: int, child: int) -> float:
    """How far the skeleton leads on from node `top` through its child `child`: the edge
    to it plus the child's subtree_reach."""
    return float(reach[child] + np.linalg.norm(nodes[child] - nodes[top]))


def subtree_reach(skel: Skeleton, children: Sequence[Sequence[int]]) -> np.ndarray:
    """Longest downward path length from every node to a leaf of its subtree."""
    reach = np.zeros(skel.size)
    for v in reversed(topological_order(skel.parent, children)):
        p = skel.parent[v]
        if p >= 0:
            reach[p] = max(reach[p], reach[v] + float(np.linalg.norm(skel.nodes[v]
                                                                      - skel.nodes[p])))
    return reach


def _extend_to_top_fork(skel: Skeleton, children: list[np.ndarray], trunk: list[int],
                        reach: float) -> list[int]:
    """Carry the trunk top down a single-child chain to a fork within `reach`: the crotch
    where the top primaries part often lies a node or two past the last small turn, and
    the paper's top point is the vertex from which they part."""
    chain, length, node = [], 0.0, trunk[-1]
    while len(children[node]) == 1:
        nxt = int(children[node][0])
        length += float(np.linalg.norm(skel.nodes[nxt] - skel.nodes[node]))
        if length > reach:
            return trunk
        chain.append(nxt)
        node = nxt
    return trunk + chain if len(children[node]) > 1 else trunk


def _descendants_at(children: list[np.ndarray], start: int, depth: int) -> list[int]:
    """Nodes `depth` edges below start (or the leaves reached sooner), start for 0."""
    level = [start]
    for _ in range(depth):
        nxt = [int(k) for v in level for k in children[v]] + [
            v for v in level if len(children[v]) == 0]
        if nxt == level:
            break
        level = nxt
    return level


def _subtree_leaves(children: list[np.ndarray], start: int) -> list[int]:
    leaves, stack = [], [start]
    while stack:  # iterative DFS: deep skeletons must not hit the recursion limit
        v = stack.pop()
        kids = children[v]
        if len(kids) == 0:
            leaves.append(v)
        else:
            stack.extend(int(k) for k in kids[::-1])
    return leaves


def _fork_turn(nodes: np.ndarray, path: list[int], children: list[np.ndarray],
               window: int) -> float:
    """Sum of the turns the path makes at the forks it passes (radians)."""
    total = 0.0
    for i in range(1, len(path) - 1):
        if len(children[path[i]]) < 2:
            continue
        back = nodes[path[i]] - nodes[path[max(0, i - window)]]
        ahead = nodes[path[min(len(path) - 1, i + window)]] - nodes[path[i]]
        total += angle_between(back, ahead)
    return total


def _continuation_scores(nodes: np.ndarray, children: list[np.ndarray], reach: np.ndarray,
                         path: list[int], cfg: AnalysisConfig) -> tuple[np.ndarray, np.ndarray]:
    """Score and lead length of each child of the path's last node: the length the child
    leads on (relative to the longest child) minus continuation_turn_weight times its
    change of direction from the path's incoming chord (in units of pi)."""
    cur = path[-1]
    kids = children[cur]
    incoming = nodes[cur] - nodes[_back_node(nodes, path, cfg)]
    lead = np.array([lead_length(nodes, reach, cur, k) for k in kids])
    if float(np.linalg.norm(incoming)) < 1e-9:
        return lead / max(float(lead.max()), 1e-12), lead
    # The least turn over the paths `turn_window` edges down: a node pulled sideways at a
    # junction must not hide a straight continuation (as in the trunk walk).
    turns = np.array([min(angle_between(incoming, nodes[far] - nodes[cur])
                          for far in _descendants_at(children, int(k), cfg.turn_window - 1))
                      for k in kids])
    score = lead / max(float(lead.max()), 1e-12) - cfg.continuation_turn_weight * turns / math.pi
    return score, lead


def _back_node(nodes: np.ndarray, path: list[int], cfg: AnalysisConfig) -> int:
    """The node the incoming chord at the path's last node starts from: turn_window edges
    back, and farther until the chord spans continuation_back_length of arc."""
    i = max(0, len(path) - 1 - cfg.turn_window)
    if cfg.continuation_back_length <= 0.0:
        return path[i]
    arc = polyline_length(nodes[path[i:]])
    while i > 0 and arc < cfg.continuation_back_length:
        arc += float(np.linalg.norm(nodes[path[i]] - nodes[path[i - 1]]))
        i -= 1
    return path[i]


def _continuation_path(nodes: np.ndarray, children: list[np.ndarray], reach: np.ndarray,
                       path: list[int], cfg: AnalysisConfig,
                       skip_spurs: bool = False,
                       prefer: frozenset[int] = frozenset(),
                       tie_break: np.ndarray | None = None,
                       floor: tuple[np.ndarray, float] | None = None
                       ) -> tuple[list[int], list[int]]:
    """Extend `path` to a leaf, at each fork into the best-scoring child. Returns the path
    and the forks where another child leading on at least fork_ambiguity_min_length
    scored within fork_ambiguity_margin of the one taken. `skip_spurs`: never into a
    child the trunk walk would not follow (trunk_spur_length, trunk_spur_share) while
    another child leads on. A child in `prefer` is taken at its fork (a detour's side
    hung back on the primary: pipeline.detour_rehang), and the fork counts as ambiguous.
    `tie_break` (a value per node): among the children scoring within leader_tie_margin
    of the best, the one of the highest value is taken (the leader's whole-path values).
    `floor` (depth per node, depth to reach): at a fork only children through which the
    path still reaches that depth are taken while one does, and a fork where that
    overrules the best score counts as ambiguous (a short candidate's long-enough path)."""
    path = list(path)
    ambiguous: list[int] = []
    while len(children[path[-1]]):
        kids = children[path[-1]]
        if len(kids) == 1:
            path.append(int(kids[0]))
            continue
        preferred = [i for i, k in enumerate(kids) if int(k) in prefer]
        if preferred:
            ambiguous.append(path[-1])
            path.append(int(kids[preferred[0]]))
            continue
        score, lead = _continuation_scores(nodes, children, reach, path, cfg)
        if skip_spurs:
            score = np.where(_followable(lead, cfg), score, -np.inf)
        best = int(np.argmax(score))  # first of equals: deterministic
        if tie_break is not None:
            close = np.flatnonzero(score >= score[best] - cfg.leader_tie_margin)
            best = int(close[np.argmax(tie_break[kids[close]])])
        ambiguous_here = _is_ambiguous(score, lead, best, cfg)
        if floor is not None:
            depth, need = floor
            deep = depth[path[-1]] + lead >= need
            if deep.any() and not deep[best]:
                best = int(np.argmax(np.where(deep, score, -np.inf)))
                ambiguous_here = True
        if ambiguous_here:
            ambiguous.append(path[-1])
        path.append(int(kids[best]))
    return path, ambiguous


def _is_ambiguous(score: np.ndarray, lead: np.ndarray, taken: int, cfg: AnalysisConfig) -> bool:
    if lead[taken] < cfg.fork_ambiguity_min_length:
        return False
    # Near a tip both continuations are short: a rival counts from a share of the taken
    # one's lead (what choosing it would change the length by is then of the same order).
    floor = min(cfg.fork_ambiguity_min_length, cfg.fork_ambiguity_rival_share * lead[taken])
    rivals = [i for i in range(len(score)) if i != taken and lead[i] >= floor]
    return any(score[i] >= score[taken] - cfg.fork_ambiguity_margin for i in rivals)


def _ambiguous_forks(nodes: np.ndarray, children: list[np.ndarray], reach: np.ndarray,
                     path: list[int], cfg: AnalysisConfig) -> list[int]:
    """Forks on a path chosen by another rule where the continuation score finds another
    child about as good as (or better than) the one the path takes."""
    out = []
    for i in range(1, len(path) - 1):
        kids = children[path[i]]
        if len(kids) < 2:
            continue
        score, lead = _continuation_scores(nodes, children, reach, path[: i + 1], cfg)
        taken = int(np.flatnonzero(kids == path[i + 1])[0])
        if _is_ambiguous(score, lead, taken, cfg):
            out.append(path[i])
    return out


def _best_path(skel: Skeleton, children: list[np.ndarray], depth: np.ndarray, pb: int,
               start: int, cfg: AnalysisConfig,
               reach: np.ndarray | None = None,
               prefer: frozenset[int] = frozenset(),
               need: float | None = None) -> tuple[list[int], float, list[int]]:
    """The candidate primary from beginning point pb through `start`: its nodes, its
    length and its ambiguous forks. `need` (continuation selection): the straightest
    path that is at least this long from pb where the subtree holds one."""
    reach = subtree_reach(skel, children) if reach is None else reach
    if cfg.primary_selection == "continuation":
        floor = None if need is None else (depth, float(depth[pb]) + need)
        path, ambiguous = _continuation_path(skel.nodes, children, reach, [pb, start], cfg,
                                             prefer=prefer, floor=floor)
        return path, float(depth[path[-1]] - depth[pb]), ambiguous
    leaves = _subtree_leaves(children, start)
    lengths = depth[leaves] - depth[pb]
    if cfg.primary_selection == "longest" or len(leaves) == 1:
        k = int(np.argmax(lengths))  # first of equals: deterministic
        leaf = leaves[k]
    else:
        paths = []
        for leaf in leaves:
            up = _path_to_root(skel.parent, leaf)
            paths.append(up[: up.index(pb) + 1][::-1])
        longest = float(lengths.max())
        scores = [cfg.length_weight * lengths[i] / max(longest, 1e-12)
                  - cfg.turn_weight * _fork_turn(skel.nodes, p, children, cfg.turn_window)
                  / math.pi for i, p in enumerate(paths)]
        k = int(np.argmax(scores))
        leaf = leaves[k]
    up = _path_to_root(skel.parent, leaf)
    path = up[: up.index(pb) + 1][::-1]
    return path, float(lengths[k]), _ambiguous_forks(skel.nodes, children, reach, path, cfg)


def point_along(polyline: np.ndarray, s: float) -> tuple[np.ndarray, int, float]:
    """The point at arc length s (clamped), its segment index and fraction on it."""
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = min(max(s, 0.0), float(cum[-1]))
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    t = (s - cum[i]) / seg[i] if seg[i] > 0 else 0.0
    return polyline[i] + t * (polyline[i + 1] - polyline[i]), i, float(t)


def _onto_local_axis(polyline: np.ndarray, s: float, pos: np.ndarray,
                     half_window: float, cum: np.ndarray | None = None) -> np.ndarray:
    """`pos` projected onto the line fitted to the polyline's nodes within half_window of
    arc length s: one node pulled 2-3 cm sideways toward a lateral's junction would
    otherwise carry the cut off the branch. `cum`: the nodes' arc lengths along the
    whole branch (when fork nodes were left out of `polyline`)."""
    cum = arc_lengths(polyline) if cum is None else cum
    near = polyline[np.abs(cum - s) <= half_window]
    if len(near) < 4:
        return pos
    centre = near.mean(axis=0)
    axis = np.linalg.svd(near - centre)[2][0]
    return centre + float(np.dot(pos - centre, axis)) * axis


def _clear_of_forks(s: float, fork_arcs: np.ndarray, length: float,
                    cfg: AnalysisConfig) -> float:
    """The arc length nearest s (within cut_max_shift, inside the branch) at least
    cut_fork_clearance from every fork on the branch; s itself when it is clear or no
    such place exists. Where a lateral leaves, the skeleton's nodes are pulled toward
    its points (the cut went into the crotch, 2-5 cm off the primary's axis), and a cut
    belongs on the primary's own wood between its laterals."""
    clearance = cfg.cut_fork_clearance - 1e-9  # a place exactly that far is clear
    if cfg.cut_fork_clearance <= 0.0 or len(fork_arcs) == 0:
        return s
    if float(np.abs(fork_arcs - s).min()) >= clearance:
        return s
    offsets = np.arange(0.0, cfg.cut_max_shift + 1e-9, 0.005)
    for off in offsets[1:]:
        for cand in (s - off, s + off):  # inward first: the shorter cut at equal shift
            if 0.0 < cand < length and float(np.abs(fork_arcs - cand).min()) >= clearance:
                return float(cand)
    return s


def _pruning_point(pid: int, branch: Branch, cfg: AnalysisConfig,
                   forks: frozenset[int] = frozenset()) -> PruningPoint:
    """`forks`: skeleton nodes with more than one child (the cut keeps clear of them on
    the branch, and they are left out of the local axis fit)."""
    cum = arc_lengths(branch.polyline)
    on_fork = np.array([v in forks for v in branch.nodes])
    on_fork[0] = on_fork[-1] = False  # the beginning point and the tip are no side forks
    s = _clear_of_forks(cfg.pruning_fraction * branch.length, cum[on_fork], branch.length,
                        cfg)
    pos, i, t = point_along(branch.polyline, s)
    lo, _, _ = point_along(branch.polyline, s - cfg.tangent_half_window)
    hi, _, _ = point_along(branch.polyline, s + cfg.tangent_half_window)
    direction = hi - lo
    if np.linalg.norm(direction) < 1e-9:
        direction = branch.polyline[i + 1] - branch.polyline[i]
    pos = _onto_local_axis(branch.polyline[~on_fork], s, pos,
                           2.0 * cfg.tangent_half_window, cum[~on_fork])
    return PruningPoint(id=pid, branch_id=branch.id, position=pos, direction=_unit(direction),
                        distance_from_branch_start=float(s), branch_length=branch.length,
                        branch_radius=None, edge=(branch.nodes[i], branch.nodes[i + 1]),
                        edge_fraction=t)


def analyse_skeleton(skeleton: Skeleton, config: AnalysisConfig | None = None,
                     radii: np.ndarray | None = None,
                     measured_radius: np.ndarray | None = None,
                     prefer: frozenset[int] = frozenset()) -> TreeStructure:
    """Label the skeleton and place the pruning points. Raises NoTrunkError for a skeleton
    without an edge. A tree without primaries gives no pruning points (not an error).
    With `radii` (per node, from the pipe model) the pruning points get branch_radius.
    `measured_radius` (per node, from the cloud: pipeline.skeleton_fit; NaN where not
    measured) lets a path that runs down into thickening wood end (pipeline.foreign_tail).
    `prefer`: children a primary's path takes at their fork (pipeline.detour_rehang)."""
    cfg = config or AnalysisConfig()
    children = skeleton.children()
    trunk = _trunk(skeleton, children, cfg)
    nodes = skeleton.nodes
    depth = np.zeros(skeleton.size)  # path length from the root, parents before children
    for v in topological_order(skeleton.parent, children):
        if skeleton.parent[v] >= 0:
            p = skeleton.parent[v]
            depth[v] = depth[p] + float(np.linalg.norm(nodes[v] - nodes[p]))
    on_trunk = set(trunk)
    beginnings = [v for v in trunk if len(children[v]) > 1 or v == trunk[-1]]
    labels = ["lateral"] * skeleton.size
    for v in trunk:
        labels[v] = "trunk"
    trunk_branch = Branch(0, "trunk", tuple(trunk), float(depth[trunk[-1]] - depth[trunk[0]]),
                          nodes[trunk].copy())
    branches, rejected = [trunk_branch], []
    reach = subtree_reach(skeleton, children)
    trunk_radius = _trunk_radius(skeleton, trunk, radii)
    side_width = cfg.trunk_side_width * trunk_radius
    scale = float(skeleton.parameters.get("scale_factor", 1.0))

    def candidate(pb: int, start: int, anchor: int | None, need: float | None = None
                  ) -> tuple[_Candidate, list[int]]:
        path, length, ambiguous = _best_path(skeleton, children, depth, pb, start, cfg, reach,
                                             prefer, need)
        if anchor is not None:  # from the trunk's axis, not from the chain beside it
            length += float(np.linalg.norm(nodes[start] - nodes[anchor])
                            - np.linalg.norm(nodes[start] - nodes[pb]))
            path = [anchor, *path[1:]]
        path, length, run, beside = _off_the_trunk(nodes, trunk, path, length, depth,
                                                   side_width, cfg)
        tail, tail_reason = 0.0, ""
        end = path_end(nodes, path, measured_radius, skeleton.bridged, cfg, scale)
        if end is not None:
            kept = polyline_length(nodes[path[:end.index + 1]])
            tail, path, tail_reason = length - kept, path[:end.index + 1], end.reason
            length = kept
        polyline, fork = nodes[path].copy(), None
        begin = axis_start(nodes, trunk, path, trunk_radius, cfg)
        if begin is not None:  # the fork was late: the primary begins on the axis below
            fork, path = path[0], [trunk[begin[1]], *path[1:]]
            polyline = np.vstack([begin[0], nodes[path[1:]]])
            length = polyline_length(polyline)
        return _Candidate(pb, start, anchor, path, polyline, length, tuple(ambiguous), run,
                          tail, tail_reason, fork), beside

    candidates: list[_Candidate] = []
    # (beginning point, first node, trunk node it starts from when pb is off the trunk)
    starts: list[tuple[int, int, int | None]] = [
        (pb, int(k), None) for pb in beginnings for k in children[pb] if int(k) not in on_trunk]
    while starts:
        cand, beside = candidate(*starts.pop(0))
        for v in beside:  # a chain on the trunk's surface is trunk wood
            labels[v] = "trunk"
        # ... so a branch leaving that chain leaves the trunk: a candidate of its own
        # (fresh tree 99: a 1.2 m primary left a chain grown up the trunk's surface 4.6
        # cm off its axis, and was counted a lateral of the primary the chain led to).
        taken = set(cand.path) | set(beside) | on_trunk
        starts += [(v, int(k), _nearest(nodes, trunk, v)) for v in beside
                   for k in children[v] if int(k) not in taken]
        candidates.append(cand)
    longest = max((c.length for c in candidates), default=0.0)
    for cand in candidates:
        if _rejected(cand.length, longest, cfg) and cfg.rescue_short_candidates \
                and cfg.primary_selection == "continuation" \
                and lead_length(nodes, reach, cand.pb, cand.start) >= cfg.min_primary_length:
            # Its straightest path fell short, but the subtree holds one as long as the
            # 50 cm rule: a primary whose own continuation a gap hides, turned at a fork
            # into a lateral (hard tree 16: a 0.51 m scaffold rejected at 0.35 m). The
            # straightest path that long, its forks flagged. Not a shorter one: the
            # nearest long-enough path there ran into the leaves that hid the gap.
            cand = candidate(cand.pb, cand.start, cand.anchor, cfg.min_primary_length)[0]
        if _rejected(cand.length, longest, cfg):
            rejected.append(RejectedCandidate(cand.pb, cand.start, cand.length))
            continue
        branches.append(Branch(len(branches), "primary", tuple(cand.path), cand.length,
                               cand.polyline, cand.ambiguous, cand.run, cand.tail,
                               cand.tail_reason,
                               under_length_rule=cand.length < cfg.min_primary_length,
                               fork_node=cand.fork))
        for v in cand.path[1:]:
            labels[v] = "primary"
    near: list[NearPrimary] = []
    if cfg.junction_reach > 0:
        _promote_junction_primaries(skeleton, children, depth, branches, labels, cfg, reach,
                                    longest, near)
    forks = frozenset(int(v) for v in range(skeleton.size) if len(children[v]) > 1)
    points = tuple(_pruning_point(i, b, cfg, forks)
                   for i, b in enumerate(b for b in branches if b.kind == "primary"))
    structure = TreeStructure(tuple(labels), tuple(trunk), tuple(beginnings), tuple(branches),
                              points, tuple(rejected),
                              _still_lateral(near, labels))
    return attach_radii(structure, radii) if radii is not None else structure


def _still_lateral(near: list[NearPrimary], labels: list[str]) -> tuple[NearPrimary, ...]:
    """The near misses no later promotion took, each side path once."""
    seen: set[int] = set()
    out = []
    for n in near:
        if labels[n.start] == "lateral" and n.start not in seen:
            seen.add(n.start)
            out.append(n)
    return tuple(out)


def _nearest(nodes: np.ndarray, trunk: list[int], v: int) -> int:
    """The trunk node nearest node v."""
    return int(trunk[int(np.argmin(np.linalg.norm(nodes[trunk] - nodes[v], axis=1)))])


def _trunk_radius(skeleton: Skeleton, trunk: list[int], radii: np.ndarray | None) -> float:
    """The measured trunk radius (skeleton stage), else the model's root radius, else NaN."""
    measured = float(skeleton.parameters.get("trunk_radius", float("nan")))
    if np.isfinite(measured) and measured > 0:
        return measured
    return float(radii[trunk[0]]) if radii is not None else float("nan")


def _off_the_trunk(nodes: np.ndarray, trunk: list[int], path: list[int], length: float,
                   depth: np.ndarray, width: float, cfg: AnalysisConfig
                   ) -> tuple[list[int], float, float, list[int]]:
    """A candidate whose first part runs along the trunk within `width` of its axis is, up
    to where it leaves, a chain space colonization grew on a thick trunk's surface beside
    the trunk's own chain: that part is trunk. Returns the path from the trunk node nearest
    the node where it leaves (the primary's start), its length, the length of the part
    beside the trunk (0: none) and that part's nodes. A primary leaving the trunk at more
    than trunk_side_max_angle is out of the width sooner and is returned unchanged."""
    if not (np.isfinite(width) and width > 0 and len(trunk) >= 2 and len(path) >= 3):
        return path, length, 0.0, []
    pts = nodes[path]
    d = polyline_distances(pts, nodes[trunk])
    arc = arc_lengths(pts)
    outside = np.flatnonzero(d > width)
    k = int(outside[0]) if len(outside) else len(path)
    run = float(arc[k - 1])
    if k < 2 or run < width / max(math.sin(cfg.trunk_side_max_angle_rad), 1e-6):
        return path, length, 0.0, []
    beside = path[1:k]
    if k == len(path):  # it never leaves: all trunk
        return path[:1], 0.0, run, beside
    leave = path[k]
    anchor = _nearest(nodes, trunk, leave)
    new_length = float(np.linalg.norm(nodes[leave] - nodes[anchor])
                       + depth[path[-1]] - depth[leave])
    return [anchor, *path[k:]], new_length, run, beside


@dataclass(frozen=True, eq=False)  # holds arrays
class _Candidate:
    """A candidate primary before the 50 cm rule judges it (fields as on Branch)."""
    pb: int  # beginning point
    start: int  # first node after it
    anchor: int | None  # trunk node it starts from when pb is off the trunk
    path: list[int]  # skeleton nodes from its beginning to its end
    polyline: np.ndarray  # (K, 3), from the start on the trunk's axis when moved there
    length: float  # m
    ambiguous: tuple[int, ...]  # forks where two continuations scored close
    run: float  # m that ran beside the trunk (taken as trunk)
    tail: float  # m of the end dropped as not its wood
    tail_reason: str
    fork: int | None  # the trunk node it forks from when its start was moved down


def _rejected(length: float, longest: float, cfg: AnalysisConfig) -> bool:
    """Under the 50 cm rule and no short primary either."""
    return length < cfg.min_primary_length and not _short_primary(length, longest, cfg)


def _short_primary(length: float, longest: float, cfg: AnalysisConfig,
                   ratio: float | None = None) -> bool:
    """A candidate under the 50 cm rule that is a real scaffold, not a stub: at least
    short_primary_min_length and short_primary_ratio of the tree's longest candidate.

    The paper's rule fits mature jujube (primaries 0.7-1.4 m); a young tree's primaries
    are 0.3-0.6 m (docs/simulator.md) and the rule would drop every one of them, leaving
    "no primary" or, worse, an OK verdict over the ones just above it. Kept, their cuts
    are flagged under_length_rule (the operator decides), so nothing is dropped
    silently; beside 1 m primaries a 30 cm stub or dead branch stays rejected. Near the
    rule (short_primary_near_length) a smaller ratio does: a central leader's scaffolds of
    0.4-0.5 m above one 1.1 m scaffold are primaries. A given `ratio` (a junction side
    path: junction_side_ratio) replaces both ratios."""
    if cfg.short_primary_min_length <= 0.0:
        return False
    if length < cfg.short_primary_min_length:
        return False
    if ratio is None:  # a candidate from the trunk: the near rule, else the plain ratio
        near = 0.0 < cfg.short_primary_near_length <= length
        ratio = cfg.short_primary_near_ratio if near else cfg.short_primary_ratio
    return length >= ratio * longest


def _promote_junction_primaries(skeleton: Skeleton, children: list[np.ndarray],
                                depth: np.ndarray, branches: list[Branch], labels: list[str],
                                cfg: AnalysisConfig, reach: np.ndarray,
                                longest: float, near: list[NearPrimary]) -> None:
    """Primaries that part from another primary within junction_reach of its beginning
    point: at a crowded junction two primaries can share their first skeleton nodes, and
    the second would otherwise be labelled lateral. Only a side path that is itself of
    primary length qualifies (laterals are far shorter). In place; the side paths that
    missed junction_side_ratio but reach short_primary_ratio go to `near`."""
    queue = [b for b in branches if b.kind == "primary"]
    while queue:
        branch = queue.pop(0)
        pb = branch.fork
        for i, v in enumerate(branch.nodes[1:-1], start=1):
            if depth[v] - depth[pb] > cfg.junction_reach:
                break
            for k in (int(c) for c in children[v]):
                if labels[k] != "lateral":
                    continue
                side, side_length, ambiguous = _best_path(skeleton, children, depth, v, k,
                                                          cfg, reach)
                # From the branch's beginning (on the axis below its fork, if moved there).
                polyline = np.vstack([branch.polyline[:i], skeleton.nodes[side]])
                length = (float(depth[side[-1]] - depth[pb]) if branch.fork_node is None
                          else polyline_length(polyline))
                # The side branch itself must be of (short) primary length: a lateral
                # leaving 10 cm up a young primary is not one.
                short = side_length < cfg.min_primary_length
                if short and not _short_primary(side_length, longest, cfg,
                                                ratio=cfg.junction_side_ratio):
                    if _short_primary(side_length, longest, cfg):
                        near.append(NearPrimary(branch.id, k, float(depth[v] - depth[pb]),
                                                side_length, side_length / longest))
                    continue
                path = [*branch.nodes[:i], *side]
                new = Branch(len(branches), "primary", tuple(path), length, polyline,
                             tuple(ambiguous), under_length_rule=length < cfg.min_primary_length,
                             fork_node=branch.fork_node)
                branches.append(new)
                queue.append(new)
                for node in side[1:]:
                    labels[node] = "primary"


def attach_radii(structure: TreeStructure, radii: np.ndarray) -> TreeStructure:
    """The structure with each pruning point's branch_radius interpolated on its edge."""
    r = np.asarray(radii, dtype=float)
    if r.shape != (len(structure.labels),):
        raise ValueError(f"radii must have one value per node ({len(structure.labels)})")
    pts = tuple(replace(p, branch_radius=float(
        r[p.edge[0]] + p.edge_fraction * (r[p.edge[1]] - r[p.edge[0]])))
        for p in structure.pruning_points)
    return replace(structure, pruning_points=pts)


def topological_order(parent: np.ndarray, children: Sequence[Sequence[int]]) -> list[int]:
    """Nodes with every parent before its children (breadth first from the roots)."""
    order = [int(r) for r in np.flatnonzero(parent < 0)]
    i = 0
    while i < len(order):
        order.extend(int(k) for k in children[order[i]])
        i += 1
    return order
