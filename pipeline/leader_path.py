"""Whole-path values that break the central leader walk's near-ties: for every skeleton
node, the best length less `leader_turn_cost` metres for every radian of turning of a
path that steps into it and goes on to a leaf (dynamic programming over the tree).

Why: on a thick leader the skeleton can run as two chains side by side (one on each
view's half of the bark) that part low on the stem and meet again higher up. At the low
fork both go straight up and the walk's continuation scores are alike; it took the chain
that, where the two meet again, turns into a scaffold, and the leader's top half became a
"primary" (hard tree 841: the leader ended 1.36 m up a scaffold, the true leader above
1.0 m was cut at 2/3). Scored whole, that chain pays for the turn it makes later. Only
near-ties are decided so: the whole-path value alone takes a scaffold leaving low on a
bent leader for the leader (the bends cost the leader as much as the scaffold's turn).

The course's direction at a node is the chord from the ancestor `leader_chord_length` of
arc back (the root when nearer): a node pulled a few centimetres sideways at a junction
turns that chord only a little, and the sum of its changes along a path is the path's
total turning, whatever the node spacing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from pipeline.space_colonization import Skeleton


def chord_directions(nodes: np.ndarray, parent: np.ndarray, order: Sequence[int],
                     length: float) -> np.ndarray:
    """Unit chord (N, 3) into every node from its ancestor at least `length` of arc back
    (the root when nearer); +z at a root. `order`: parents before their children."""
    n = len(nodes)
    edge = Skeleton(nodes, parent).edge_lengths()
    depth = [0.0] * n
    for v in order:
        p = int(parent[v])
        if p >= 0:
            depth[v] = depth[p] + float(edge[v])
    back = np.arange(n)
    par = [int(p) for p in parent]
    for v in order:
        a = v
        while par[a] >= 0 and depth[v] - depth[a] < length:
            a = par[a]
        back[v] = a
    chord = nodes - nodes[back]
    norm = np.linalg.norm(chord, axis=1)
    out = np.tile(np.array([0.0, 0.0, 1.0]), (n, 1))
    moved = norm > 1e-12
    out[moved] = chord[moved] / norm[moved, None]
    return out


def whole_path_values(nodes: np.ndarray, parent: np.ndarray, children: Sequence[np.ndarray],
                      order: Sequence[int], followable: Callable[[int], np.ndarray],
                      turn_cost: float, chord_length: float) -> np.ndarray:
    """For every node, the best whole-path value of stepping into it from its parent and
    going on to a leaf: the path's length less `turn_cost` (m per radian) times its total
    turning. At a fork only the children `followable` returns go on (spurs do not)."""
    direction = chord_directions(nodes, parent, order, chord_length)
    has_parent = parent >= 0
    turn = np.zeros(len(nodes))
    cos = np.einsum("ij,ij->i", direction[has_parent], direction[parent[has_parent]])
    turn[has_parent] = np.arccos(np.clip(cos, -1.0, 1.0))
    edge = Skeleton(nodes, parent).edge_lengths()
    value = edge - turn_cost * turn  # stepping into each node
    below = np.zeros(len(nodes))  # the best value from each node on down
    for v in reversed(list(order)):
        kids = children[v]
        if len(kids) == 0:
            continue
        if len(kids) > 1:
            kids = followable(v)
        below[v] = float((value[kids] + below[kids]).max())
    return value + below
