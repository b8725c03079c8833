"""Where an open-center trunk really ends: up the top primary while it goes on along the
trunk's axis.

The trunk of an open-center tree carries its primaries at inner points and ends where the
top one leaves (the paper's trunk walk stops where the path turns off the trunk's line).
Where that primary rises steeply, the least-turn walk runs on up it and is cut back to the
highest fork where a primary-length branch leaves (or a junction below the top pulls its
nodes and stops it early): the trunk then ends at the last side primary's fork, and the
top primary takes in the trunk above it. Its length grows by that stretch s and its cut,
at 2/3 of it, moves s/3 toward the trunk, unflagged (hard 1-500: 143 of 440 top
primaries began more than 5 cm low, their cuts 2-9 cm short; trees 84, 157, 211, 240).

The top primary's own first part, once it has left the trunk's line, is nearly straight:
the line fitted to it crosses the trunk's axis, extended up, where the primary leaves
it (as pipeline/primary_start.py finds a late fork's start below). The trunk goes on up
the path to the node nearest that crossing, when the path runs within the trunk's radius
of the axis up to there, that part passes no branch leading on as far as a spur, and the
line meets the axis at a definite angle above the top. Pure.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.line_fit import fit_line, line_distances
from pipeline.polyline import arc_lengths
from pipeline.skeleton_analysis_config import AnalysisConfig

_AXIS_LENGTH = 0.30  # m of trunk below the top whose nodes give the axis
_MIN_RISE = 0.03  # m: a crossing closer above the top (about a growth step) leaves it


def _trunk_axis(nodes: np.ndarray, trunk: list[int]) -> tuple[np.ndarray, np.ndarray] | None:
    """Centre and upward unit direction of the line fitted to the trunk's upper part."""
    arc = arc_lengths(nodes[trunk])
    part = nodes[[v for v, a in zip(trunk, arc, strict=True) if a >= arc[-1] - _AXIS_LENGTH]]
    if len(part) < 3:
        return None
    centre, direction, _ = fit_line(part)
    if float(np.dot(direction, part[-1] - part[0])) < 0.0:
        direction = -direction
    return centre, direction


def _straightest_walk(nodes: np.ndarray, children: list[np.ndarray], start: int, top: int,
                      direction: np.ndarray, length: float) -> list[int]:
    """From the trunk top's child `start`, each node's child nearest the axis direction,
    for `length` of arc (the top primary's way on, as far as its line is needed)."""
    walk, arc, node = [start], float(np.linalg.norm(nodes[start] - nodes[top])), start
    while arc < length and len(children[node]):
        kids = children[node]
        steps = nodes[kids] - nodes[node]
        cos = (steps @ direction) / np.maximum(np.linalg.norm(steps, axis=1), 1e-12)
        nxt = int(kids[int(np.argmax(cos))])
        arc += float(np.linalg.norm(nodes[nxt] - nodes[node]))
        walk.append(nxt)
        node = nxt
    return walk


def trunk_top_extension(nodes: np.ndarray, children: list[np.ndarray], trunk: list[int],
                        trunk_radius: float, reach: np.ndarray,
                        cfg: AnalysisConfig) -> list[int]:
    """The nodes the trunk goes on through above `trunk[-1]` (empty: it ends there).

    `reach` is each node's subtree reach (skeleton_analysis.subtree_reach); a node on the
    way with another child leading on at least trunk_spur_length ends the extension
    there (a fork is a place a branch leaves the trunk). Off with trunk_top_max_rise 0, no
    trunk radius or a trunk of fewer than three nodes in its top _AXIS_LENGTH."""
    if cfg.trunk_top_max_rise <= 0.0 or not (np.isfinite(trunk_radius) and trunk_radius > 0):
        return []
    axis = _trunk_axis(nodes, trunk)
    if axis is None:
        return []
    centre, up = axis
    top = trunk[-1]
    t_top = float((nodes[top] - centre) @ up)
    clear = cfg.axis_start_clear_radii * trunk_radius
    best: list[int] = []
    for start in children[top]:
        walk = _straightest_walk(nodes, children, int(start), top, up,
                                 cfg.trunk_top_max_rise + cfg.axis_start_fit_length)
        pts = nodes[walk]
        inside = line_distances(pts, centre, up) <= clear
        if not inside[0]:
            continue
        out = int(np.argmin(inside)) if not inside.all() else len(walk)
        arc = arc_lengths(np.vstack([nodes[top], pts]))[1:]
        if out == len(walk):
            continue  # it goes on along the axis: no definite top within reach
        fit = pts[(arc >= arc[out]) & (arc <= arc[out] + cfg.axis_start_fit_length)]
        if len(fit) < 3:
            continue
        p_centre, p_dir, residual = fit_line(fit)
        if residual > cfg.axis_start_max_residual:
            continue
        if math.acos(min(1.0, abs(float(p_dir @ up)))) < cfg.axis_start_min_angle_rad:
            continue
        # The crossing: the axis point nearest the primary's line.
        w = centre - p_centre
        b = float(up @ p_dir)
        denom = 1.0 - b * b
        t_axis = (b * float(w @ p_dir) - float(w @ up)) / denom
        miss = float(np.linalg.norm(w + t_axis * up - (float(w @ p_dir) + b * t_axis) * p_dir))
        rise = t_axis - t_top
        if (miss > cfg.axis_start_miss_radii * trunk_radius
                or not _MIN_RISE <= rise <= cfg.trunk_top_max_rise):
            continue
        along = (pts[:out] - centre) @ up
        k = int(np.argmin(np.abs(along - t_axis)))
        ext = walk[: k + 1]
        for i, v in enumerate(ext[:-1]):  # stop at a branch leaving on the way
            nxt = ext[i + 1]
            if any(int(c) != nxt and float(np.linalg.norm(nodes[c] - nodes[v])) + reach[c]
                   >= cfg.trunk_spur_length for c in children[v]):
                ext = ext[: i + 1]
                break
        if len(ext) > len(best):
            best = ext
    return best
