"""Twin chains on a thick stem merged into one (docs/pipeline-skeleton.md, "Twin chains").

On a thick trunk or leader space colonization can grow two chains side by side, one on
each camera's half of the bark, from a fork low on the stem; each then goes on into a
different branch where the stem ends. The trunk walk sees a fork of two equal children
at the bottom and stops there (hard tree 884: the trunk 11 cm long, its 0.6 m above
taken into two "primaries"), or follows the twin that turns into a scaffold higher up
(841). Two real branches parting at a fork diverge from it; twins run parallel, within
about a stem's diameter of each other. So at a fork, two children whose chains stay
within `twin_width_radii` local radii of each other (paired by arc length) for at least
`twin_min_length`, and whose separation grows by less than `twin_max_divergence` per
metre along that stretch, are one stem: the twin that goes on the straighter from the
fork is kept, the other's stretch dropped, and everything that left it there (its own
continuation at the top included) hangs off the kept twin's node at the same arc
length. Pure; the skeleton is renumbered from the root, parents first.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pipeline.polyline import arc_lengths, points_at
from pipeline.skeleton_analysis import subtree_reach, topological_order
from pipeline.skeleton_analysis_config import AnalysisConfig
from pipeline.space_colonization import Skeleton

STEP = 0.01  # m: arc-length spacing at which the two chains are compared


def _at(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The points at arc lengths `s` along the polyline `points`."""
    return points_at(points, arc_lengths(points), s)


@dataclass(frozen=True)
class TwinMerge:
    skeleton: Skeleton
    merged_lengths: tuple[float, ...]  # m, each merged stretch
    # old node -> new node (a dropped twin's node -> the kept twin's node it merged into);
    # None: unchanged
    new_index: np.ndarray | None = None

    def reindex(self, old: tuple[int, ...]) -> tuple[int, ...]:
        """Node indices of the skeleton before the merge in the one after it."""
        if self.new_index is None:
            return old
        return tuple(sorted({int(self.new_index[v]) for v in old}))


def _chain(start: int, nodes: np.ndarray, children: list[np.ndarray], reach: np.ndarray,
           limit: float) -> list[int]:
    """From `start` on up, at forks into the child leading farthest, up to `limit` m."""
    out = [start]
    length = 0.0
    v = start
    while length < limit and len(children[v]):
        kids = children[v]
        nxt = int(kids[np.argmax(reach[kids])])
        length += float(np.linalg.norm(nodes[nxt] - nodes[v]))
        out.append(nxt)
        v = nxt
    return out


def _twin_length(fork: np.ndarray, a: np.ndarray, b: np.ndarray, width: float,
                 stem: np.ndarray, cfg: AnalysisConfig) -> float:
    """Arc length over which chains a and b (node positions, from the fork) run as twins;
    0 when they do not. Twins part within a few centimetres of the fork, run at a steady
    separation, then diverge where the stem ends: the middle half of the stretch within
    `width` must be parallel (separation growing less than twin_max_divergence), and the
    stretch ends where the separation passes 1.5 times that middle's."""
    pa, pb = np.vstack([fork, a]), np.vstack([fork, b])
    top = min(arc_lengths(pa)[-1], arc_lengths(pb)[-1])
    if top < cfg.twin_min_length:
        return 0.0
    s = np.arange(STEP, top + 1e-9, STEP)
    sep = np.linalg.norm(_at(pa, s) - _at(pb, s), axis=1)
    apart = np.flatnonzero(sep > width)
    end = int(apart[0]) if len(apart) else len(s)
    if end == 0 or s[end - 1] < cfg.twin_min_length:
        return 0.0
    middle = slice(end // 4, max(end // 4 + 3, (3 * end) // 4))
    if len(s[middle]) < 3 or np.polyfit(s[middle], sep[middle], 1)[0] >= cfg.twin_max_divergence:
        return 0.0
    steady = 1.5 * float(np.median(sep[middle]))
    within = np.flatnonzero(sep[:end] <= steady)
    length = float(s[within[-1]]) if len(within) else 0.0
    if length < cfg.twin_min_length:
        return 0.0
    # Both run on along the stem: a scaffold curving up beside it starts off across it.
    cos_limit = np.cos(cfg.twin_max_angle_rad)
    for chain in (pa, pb):
        chord = _at(chain, np.array([length]))[0] - fork
        if np.dot(chord, stem) < cos_limit * np.linalg.norm(chord):
            return 0.0
    return length


def merge_twin_chains(skeleton: Skeleton, node_radius: np.ndarray, cfg: AnalysisConfig
                      ) -> TwinMerge:
    """The skeleton with every pair of twin chains (above) merged into one."""
    if not cfg.twin_merge or skeleton.size < 3:
        return TwinMerge(skeleton, ())
    nodes = skeleton.nodes
    children = skeleton.children()
    reach = subtree_reach(skeleton, children)
    for v in topological_order(skeleton.parent, children):
        kids = children[v]
        if len(kids) < 2:
            continue
        radius = float(node_radius[v])
        if not radius > 0.0:  # nan: too few points to say how thick the stem is
            continue
        width = cfg.twin_width_radii * radius
        stem = _incoming(nodes, skeleton.parent, v, 0.10)
        chains = [_chain(int(k), nodes, children, reach, cfg.twin_max_length)
                  for k in kids[np.argsort(-reach[kids])]]
        for i, ca in enumerate(chains):
            for cb in chains[i + 1:]:
                length = _twin_length(nodes[v], nodes[ca], nodes[cb], width, stem, cfg)
                if length > 0.0:
                    merged, index, old_of = _merge(skeleton, v, ca, cb, length, stem)
                    again = merge_twin_chains(merged, np.asarray(node_radius)[old_of], cfg)
                    if again.new_index is not None:
                        index = again.new_index[index]
                    return TwinMerge(again.skeleton, (length, *again.merged_lengths), index)
    return TwinMerge(skeleton, ())


def _incoming(nodes: np.ndarray, parent: np.ndarray, fork: int, back: float) -> np.ndarray:
    """Unit chord into the fork from its ancestor `back` m below (+z at the root)."""
    v, length = fork, 0.0
    while parent[v] >= 0 and length < back:
        length += float(np.linalg.norm(nodes[v] - nodes[parent[v]]))
        v = int(parent[v])
    d = nodes[fork] - nodes[v]
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])


def _merge(skeleton: Skeleton, fork: int, ca: list[int], cb: list[int], length: float,
           stem: np.ndarray) -> tuple[Skeleton, np.ndarray, np.ndarray]:
    """Keep the twin that goes on from the fork the straighter along `stem` (the stem's
    own chain: a midline would start with a step across the stem from the fork, which
    sits on one twin), drop the other's stretch and hang what left it off the kept twin's
    node at the same arc length. Returns the merged skeleton, old node -> new node (a
    dropped node -> its kept counterpart) and new node -> the old node it is."""
    nodes, parent = skeleton.nodes, skeleton.parent
    chains = []
    for chain in (ca, cb):
        pts = np.vstack([nodes[fork], nodes[chain]])
        arc = arc_lengths(pts)[1:]
        probe = _at(pts, np.array([min(length, 0.15)]))[0] - nodes[fork]
        turn = float(np.dot(probe, stem) / max(np.linalg.norm(probe), 1e-12))
        chains.append((turn, chain, arc))
    (_, kept, kept_arc), (_, dropped, dropped_arc) = sorted(chains, key=lambda c: -c[0])
    stretch = [n for n, a in zip(dropped, dropped_arc, strict=True) if a <= length + 1e-9]
    kept_stretch = np.array([a for a in kept_arc if a <= length + 1e-9])
    removed = set(stretch)
    arc_of = dict(zip(dropped, dropped_arc, strict=True))
    into = {n: kept[int(np.argmin(np.abs(kept_stretch - arc_of[n])))] for n in stretch}
    new_parent = parent.copy()
    for v in range(skeleton.size):
        p = int(parent[v])
        if v not in removed and p in removed:
            new_parent[v] = into[p]
    keep = [i for i in range(skeleton.size) if i not in removed]
    index = {old: k for k, old in enumerate(keep)}
    bridged = None if skeleton.bridged is None else skeleton.bridged[keep]
    out = replace(skeleton, nodes=nodes[keep],
                  parent=np.array([-1 if new_parent[v] < 0 else index[int(new_parent[v])]
                                   for v in keep], dtype=np.int64), bridged=bridged)
    renumbered, order = _renumbered(out)
    position = np.empty(len(order), dtype=np.int64)
    position[order] = np.arange(len(order))
    new_index = np.array([position[index[into.get(v, v)]] for v in range(skeleton.size)],
                         dtype=np.int64)
    return renumbered, new_index, np.asarray(keep, dtype=np.int64)[order]


def _renumbered(skeleton: Skeleton) -> tuple[Skeleton, np.ndarray]:
    """Nodes in breadth-first order from the root(s), parents before children; and that
    order (new node k is old node order[k])."""
    order = np.array(topological_order(skeleton.parent, skeleton.children()), dtype=np.int64)
    index = np.empty(skeleton.size, dtype=np.int64)
    index[order] = np.arange(len(order))
    parent = np.array([-1 if skeleton.parent[o] < 0 else index[skeleton.parent[o]]
                       for o in order], dtype=np.int64)
    bridged = None if skeleton.bridged is None else skeleton.bridged[order]
    return (replace(skeleton, nodes=skeleton.nodes[order], parent=parent, bridged=bridged),
            order)
