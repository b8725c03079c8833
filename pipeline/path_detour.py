"""A primary's path that turns off its line into a side branch while another branch,
leaving soon after, goes on along that line (docs/pipeline-skeleton.md, "Detours").

Where a primary is hidden for a stretch (leaves, another branch in front), growth can
reach its far part from a lateral that leaves just before the hidden stretch: the
skeleton then runs primary -> lateral, and the primary's far part hangs off the lateral
as a side subtree. The path turns there, and the side subtree points back along the
line the path had before the turn. Each of the continuation score's local choices can
look fine (the lateral is the straighter way on where the path meets the side), so this
is measured over the whole turn. Pure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.polyline import arc_lengths
from pipeline.skeleton_analysis import AnalysisConfig, Branch, angle_between, lead_length


def _side_end(nodes: np.ndarray, children: Sequence[np.ndarray], reach: np.ndarray,
              top: int, start: int, window: float) -> np.ndarray:
    """The point `window` along the side subtree's longest path from `top` via `start`
    (its leaf, when the side is shorter)."""
    walked, node = float(np.linalg.norm(nodes[start] - nodes[top])), start
    while walked < window and len(children[node]):
        kids = children[node]
        nxt = int(kids[int(np.argmax([lead_length(nodes, reach, node, k) for k in kids]))])
        walked += float(np.linalg.norm(nodes[nxt] - nodes[node]))
        node = nxt
    return nodes[node]


def _turns(poly: np.ndarray, arc: np.ndarray, cut_distance: float, window: float,
           min_turn: float) -> list[tuple[int, np.ndarray, float]]:
    """(vertex, its incoming line, turn) at each vertex before the cut, at least `window`
    along, where the path's next `window` turns more than `min_turn` off its last
    `window` (the line)."""
    out = []
    for k in range(1, len(poly) - 1):
        if not window <= arc[k] < cut_distance:
            continue
        k0 = int(np.searchsorted(arc, arc[k] - window))
        k1 = min(int(np.searchsorted(arc, arc[k] + window)), len(poly) - 1)
        line = poly[k] - poly[k0]
        if arc[k] - arc[k0] < 0.5 * window or float(np.linalg.norm(line)) < 1e-9:
            continue  # too little of the path before the turn to give its line
        turn = angle_between(line, poly[k1] - poly[k])
        if turn > min_turn:
            out.append((k, line / float(np.linalg.norm(line)), turn))
    return out


@dataclass(frozen=True)
class Detour:
    """Where a primary's path turns off its line while a side subtree goes on along it."""

    turn: float  # rad, the path's turn off its line
    at: float  # m along the branch's polyline where the path turns (vertex `vertex`)
    vertex: int  # index into the branch's nodes / polyline of the turn
    leaves: float  # m along the branch where the side subtree leaves
    top: int  # the path's node the side subtree leaves from
    side_start: int  # the side subtree's first node (a child of `top`)
    side: float  # m, the side subtree's longest path from `top`


def find_detour(branch: Branch, cut_distance: float, nodes: np.ndarray,
                children: Sequence[np.ndarray], reach: np.ndarray,
                cfg: AnalysisConfig) -> Detour | None:
    """The largest such detour before `cut_distance` along the branch's polyline, or None.
    `reach[v]`: the longest downward path below node v."""
    if cfg.flag_detour_turn_rad <= 0:
        return None
    path, poly = branch.nodes, branch.polyline
    arc = arc_lengths(poly)
    window = cfg.flag_detour_window
    turns = _turns(poly, arc, cut_distance, window, cfg.flag_detour_turn_rad)
    if not turns:
        return None
    on_path = set(path)
    best: Detour | None = None
    for j in range(1, len(path) - 1):
        top = path[j]
        for kid in (int(k) for k in children[top] if int(k) not in on_path):
            side = lead_length(nodes, reach, top, kid)
            if side < cfg.flag_detour_min_side:
                continue
            end = _side_end(nodes, children, reach, top, kid, window)
            for k, line, turn in turns:
                if k > j or arc[j] - arc[k] > cfg.flag_detour_reach:
                    continue
                rel = end - poly[k]
                along = float(rel @ line)
                off = float(np.linalg.norm(rel - along * line))
                if (along > 0 and off < 0.4 * window
                        and angle_between(line, rel) < cfg.flag_detour_align_rad
                        and (best is None or turn > best.turn)):
                    best = Detour(turn, float(arc[k]), k, float(arc[j]), top, kid, side)
    return best


def detour_reason(branch: Branch, cut_distance: float, nodes: np.ndarray,
                  children: Sequence[np.ndarray], reach: np.ndarray,
                  cfg: AnalysisConfig) -> str | None:
    """Words for the largest such detour before the cut (at `cut_distance` along the
    branch's polyline), or None. `reach[v]`: the longest downward path below node v."""
    d = find_detour(branch, cut_distance, nodes, children, reach, cfg)
    if d is None:
        return None
    return (f"at {d.at * 100:.0f} cm the path turns {math.degrees(d.turn):.0f} deg off its "
            f"line, while a branch leaving at {d.leaves * 100:.0f} cm goes on along that line "
            f"({d.side * 100:.0f} cm): the primary may continue there (the path may have "
            "taken a lateral), so its length and cut are unsure")
