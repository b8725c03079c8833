"""Where a primary really begins on the trunk: its first straight part, extended back to
the trunk's axis.

A primary leaving a thick trunk at a shallow angle θ stays within the trunk's wood (and
beside its surface) for about R / sin θ of its length: space colonization grows one
chain for both there, and the skeleton forks only where the two have parted, up to
R / tan θ above the point where the primary's axis leaves the trunk's (hard tree 15: a
primary at 13° to a 5.5 cm trunk forked 17 cm up, at the trunk top; its length came out
14 cm short and the cut 8.5 cm off, unflagged). Every fork is late by some of that (a
node's step and the chain's pull), so the cut at 2/3 of the length sits (late start)/3
too far out. The primary's own first part, once clear of the junction, is nearly
straight: the line fitted to it, extended back, crosses the trunk's axis where the
primary begins. That point becomes the primary's beginning when that part (past where
the path runs along the trunk's surface) is straight and the line does meet the axis
(within the trunk's radius) at a definite angle; a line about parallel to the trunk (the
top primary continuing it) has no such point and the skeleton's fork stays. Pure.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.line_fit import fit_line
from pipeline.polyline import arc_lengths, points_at
from pipeline.skeleton_analysis_config import AnalysisConfig

_SAMPLE = 0.005  # m: the trunk's axis is searched at this spacing


def _resample(polyline: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every `step` of arc along the polyline (its ends included) and their arcs."""
    arc = arc_lengths(polyline)
    s = np.append(np.arange(0.0, arc[-1], step), arc[-1])
    pts = points_at(polyline, arc, s)
    return pts, s


def _clear_of_trunk(pts: np.ndarray, arc: np.ndarray, axis: np.ndarray, clear: float,
                    cfg: AnalysisConfig) -> float:
    """Arc along the path where its own part begins: past axis_start_skip and past every
    node, within the first axis_start_max_drop, that lies within `clear` of the trunk's
    axis (a path that first runs up the trunk's surface is trunk there, and a line
    through that part points down the trunk, not at where the primary leaves it)."""
    near = arc <= cfg.axis_start_max_drop
    dist = np.linalg.norm(pts[near][:, None, :] - axis[None, :, :], axis=2).min(axis=1)
    inside = np.flatnonzero(dist <= clear)
    begin = cfg.axis_start_skip
    if len(inside) and inside[-1] + 1 < len(arc):
        begin = max(begin, float(arc[inside[-1] + 1]))
    return begin


def axis_start(nodes: np.ndarray, trunk: list[int], path: list[int], trunk_radius: float,
               cfg: AnalysisConfig) -> tuple[np.ndarray, int] | None:
    """(the point on the trunk's axis where the primary `path` begins, the index in
    `trunk` of the trunk node nearest it), or None to keep the skeleton's fork
    `path[0]` (a node of `trunk`) as its start: off, no trunk radius, too few nodes to
    fit, a first part that is no line (RMS off it over axis_start_max_residual), a line
    that misses the axis by more than axis_start_miss_radii trunk radii,
    crosses it at under axis_start_min_angle_rad or comes nearest at the trunk's foot,
    or a point less than a sample below the fork or more than axis_start_max_drop below
    it."""
    if cfg.axis_start_fit_length <= 0.0 or not (np.isfinite(trunk_radius)
                                                  and trunk_radius > 0.0):
        return None
    if path[0] not in trunk or len(path) < 4:
        return None
    j = trunk.index(path[0])
    if j < 1:
        return None
    axis, axis_arc = _resample(nodes[trunk[: j + 1]], _SAMPLE)
    pts = nodes[path]
    arc = arc_lengths(pts)
    begin = _clear_of_trunk(pts, arc, axis, cfg.axis_start_clear_radii * trunk_radius,
                            cfg)
    fit = pts[(arc >= begin) & (arc <= begin + cfg.axis_start_fit_length)]
    if len(fit) < 3:
        return None
    centre, direction, residual = fit_line(fit)
    if float(np.dot(direction, fit[-1] - fit[0])) < 0.0:
        direction = -direction  # from the trunk outward
    if residual > cfg.axis_start_max_residual:
        return None  # it bends there (a chain along the trunk, then out): no line to extend
    rel = axis - centre
    along = rel @ direction
    miss = np.linalg.norm(rel - np.outer(along, direction), axis=1)
    k = int(np.argmin(miss))
    drop = float(axis_arc[-1] - axis_arc[k])
    # k == 0: the line comes nearest at the trunk's foot, so it crosses below the ground
    # (a chain rising along the trunk's surface), not where a primary could begin.
    if (k == 0 or miss[k] > cfg.axis_start_miss_radii * trunk_radius or drop < _SAMPLE
            or drop > cfg.axis_start_max_drop or along[k] >= float(fit[0] @ direction
                                                                   - centre @ direction)):
        return None
    # The trunk's own direction there: a chord a few samples each side of the crossing.
    lo, hi = axis[max(0, k - 10)], axis[min(len(axis) - 1, k + 10)]
    local = hi - lo
    norm = float(np.linalg.norm(local))
    if norm < 1e-9:
        return None
    cos = abs(float(np.dot(local / norm, direction)))
    if math.acos(min(1.0, cos)) < cfg.axis_start_min_angle_rad:
        return None
    point = axis[k]
    near = int(np.argmin(np.linalg.norm(nodes[trunk[: j + 1]] - point, axis=1)))
    return point, near
