"""A primary whose path hooks off its line in its last stretch (fork_ambiguous).

Near a primary's tip the growth often reaches a lateral that leaves just before the
tip: the longest path then turns onto it, and the "primary" ends 10-15 cm down the
lateral, a longer primary whose cut lies too far out (hard tree 645: its last 18 cm
turn 54 deg off its line, the path running 13 cm down a lateral; the cut 8.7 cm off,
unflagged). The tail's chord (from a vertex to the tip) is measured against the path's
line just before that vertex; a sharp turn there means the primary may end at the
turn. Pure.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.polyline import arc_lengths, points_at


def tip_hook(polyline: np.ndarray, window: float, min_tail: float,
             max_tail: float) -> tuple[float, float]:
    """(largest turn, rad, of the path's tail against its line, that tail's length, m):
    at each vertex with `min_tail` to `max_tail` of path left and at least `window`
    behind it, the angle between the chord over the `window` before the vertex and the
    chord from the vertex to the tip. (0, 0) when no vertex qualifies."""
    poly = np.asarray(polyline, dtype=float)
    if len(poly) < 3:
        return 0.0, 0.0
    arc = arc_lengths(poly)
    length = float(arc[-1])
    best, best_tail = 0.0, 0.0
    for k in range(1, len(poly) - 1):
        tail = length - float(arc[k])
        if not min_tail <= tail <= max_tail or arc[k] < window:
            continue
        back = points_at(poly, arc, float(arc[k]) - window)
        before, after = poly[k] - back, poly[-1] - poly[k]
        norm = float(np.linalg.norm(before) * np.linalg.norm(after))
        if norm < 1e-12:
            continue
        turn = math.acos(float(np.clip(before @ after / norm, -1.0, 1.0)))
        if turn > best:
            best, best_tail = turn, tail
    return best, best_tail


def tip_hook_reason(polyline: np.ndarray, max_turn: float, window: float, min_tail: float,
                    max_tail: float) -> str | None:
    """The fork_ambiguous words for a tail turning more than `max_turn` (rad; 0: off)."""
    if max_turn <= 0.0:
        return None
    turn, tail = tip_hook(polyline, window, min_tail, max_tail)
    if turn <= max_turn:
        return None
    return (f"its last {tail * 100:.0f} cm turn {math.degrees(turn):.0f} deg off its line (a "
            "hook at the tip): the primary may end at the turn, the rest a lateral; its "
            "length and cut are unsure")
