"""Where a primary's path runs on into what is not its own wood, and where it is ended.

Space colonization grows wherever the cloud is, so the longest path from a primary's
start may run on past the primary's tip. Three ways it shows (hard set, 2026-12-24:
six false primaries of 0.6-2.4 m whose cuts sat on a neighbour, a wire or a post):

- **Down and thickening.** Wood thins from the trunk outward (a child is never thicker
  than its parent), and a branch that droops gets thinner toward its tip. A stretch that,
  past the path's highest point, comes down while it measures steadily thicker is walked
  the wrong way: another tree's branch met near this one's tip, or a post.
- **Down across a gap.** Past its highest point the path crosses nodes grown across an
  occlusion gap (pipeline.gap_bridging) and comes down: the gap was bridged to another
  tree's crown met at this one's tip (hard trees 15 and 45: 50-55 cm down into the
  neighbour's crown).
- **Ending dead straight and level.** A trellis wire runs level along the row, and the
  skeleton grows nothing on from a 3 mm wire: the path ends on it. Wood does not keep a
  dead-straight level course: on the simulated orchards' 304 true primaries the longest
  straight (1 cm) level (1.5 cm rise) stretch is 6 cm, and the wire runs that ended found
  paths were 17-52 cm (hard trees 18, 20, 27). A path whose last `wire_min_length` or more
  is such a stretch, measuring as thin as a wire (median radius from the cloud at most
  `wire_max_radius`: the simulated wire runs measured 1-6 mm, the big real trees' level
  limbs 11-470 mm), is ended where it begins (before the gap, if the skeleton crossed
  one onto it), and if it came down to the wire from its
  highest point by `tail_min_descent`, at that highest point. A real primary arching
  level over its last 20 cm (an old drooping one at its apex) would be ended too: flagged,
  so CHECK, never a silent cut.

In each case the path is ended before the stretch and the primary is flagged
far_end_unseen with the reason: where it really ends is not known. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.line_fit import fit_line, line_distances
from pipeline.polyline import arc_lengths
from pipeline.skeleton_analysis_config import AnalysisConfig


@dataclass(frozen=True)
class TailEnd:
    """The last index of the path to keep and why the rest was dropped (words)."""

    index: int
    reason: str


def _rank(x: np.ndarray) -> np.ndarray:
    return np.argsort(np.argsort(x, kind="stable"), kind="stable").astype(float)


def _running_median(x: np.ndarray, half: int = 1) -> np.ndarray:
    return np.array([np.median(x[max(0, i - half):i + half + 1]) for i in range(len(x))])


def foreign_tail(nodes: np.ndarray, path: list[int], measured: np.ndarray,
                 cfg: AnalysisConfig) -> int | None:
    """Index in `path` of its highest node when, beyond it, the path descends at least
    `tail_min_descent` to where its measured radius (`measured` per node, NaN: not
    measured) is thickest, and up to there the radius grows steadily (rank correlation
    with the arc at least `tail_min_correlation`) to at least `tail_thicken_ratio` times
    its smallest running median; None otherwise. Judged up to the thickest point, not to
    the path's end: past a neighbour's branch base the path can go on into that tree's
    thinner wood (hard tree 45 with 1 % of its points dropped: 56 cm down from the apex,
    5 -> 20 mm thick over 65 cm, then 4 mm at its end, so the end was no thicker than the
    apex's and the run, with its cut 1 m into the neighbour, stayed unflagged)."""
    if cfg.tail_min_descent <= 0 or len(path) < 4:
        return None
    z = nodes[path, 2]
    top = int(np.argmax(z))
    after = np.asarray(path[top:])
    r = measured[after]
    finite = np.flatnonzero(np.isfinite(r))
    if len(finite) < 6:
        return None
    smooth = _running_median(r[finite])
    thickest = int(np.argmax(smooth))
    if thickest + 1 < 6 or z[top] - nodes[after[finite[thickest]], 2] < cfg.tail_min_descent:
        return None
    upto = finite[: thickest + 1]
    arc = arc_lengths(nodes[after])[upto]
    rho = float(np.corrcoef(_rank(arc), _rank(r[upto]))[0, 1])
    if rho >= cfg.tail_min_correlation and \
            smooth[thickest] >= cfg.tail_thicken_ratio * smooth[: thickest + 1].min():
        return top
    return None


def bridged_descent(nodes: np.ndarray, path: list[int], bridged: np.ndarray,
                    cfg: AnalysisConfig, scale: float = 1.0) -> int | None:
    """Index in `path` to end at when, past its highest node, it comes down at least
    `tail_min_descent` times `scale` after crossing a bridged node (one within
    `tail_bridge_window` of arc before the highest node, or past it before the lowest
    point): the node before that bridge, or the highest node if it comes first. None
    otherwise."""
    if cfg.tail_min_descent <= 0 or len(path) < 4:
        return None
    z = nodes[path, 2]
    top = int(np.argmax(z))
    low = top + int(np.argmin(z[top:]))
    if z[top] - z[low] < cfg.tail_min_descent * scale:
        return None
    arc = arc_lengths(nodes[path])
    crossing = np.flatnonzero(bridged[np.asarray(path)]
                              & (arc >= arc[top] - cfg.tail_bridge_window)
                              & (np.arange(len(path)) < low))
    if crossing.size == 0:
        return None
    end = min(top, int(crossing[0]) - 1)
    return end if end >= 1 else None


def level_run_start(nodes: np.ndarray, path: list[int], cfg: AnalysisConfig) -> int | None:
    """Index in `path` where the stretch that ends it begins, when that stretch is at least
    `wire_min_length` long, rises or falls by at most `wire_max_rise` and keeps within
    `wire_max_offset` of its fitted line (a wire: nothing grows on from one); None when
    there is none (or `wire_min_length` is 0). The first node (on the trunk) is not part of
    a run."""
    if cfg.wire_min_length <= 0 or len(path) < 3:
        return None
    p = nodes[np.asarray(path)]
    arc = arc_lengths(p)

    def straight_level(i: int) -> bool:
        seg = p[i:]
        if float(np.ptp(seg[:, 2])) > cfg.wire_max_rise:
            return False
        centre, axis, _ = fit_line(seg)
        return float(line_distances(seg, centre, axis).max()) <= cfg.wire_max_offset

    start = len(p) - 2
    while start > 1 and straight_level(start - 1):
        start -= 1
    if not straight_level(start) or arc[-1] - arc[start] < cfg.wire_min_length:
        return None
    return start


def _wire_thin(path: list[int], start: int, measured: np.ndarray | None,
               cfg: AnalysisConfig) -> bool:
    """Whether the run from `start` on measures as thin as a wire (median measured radius
    at most `wire_max_radius`; not measured: taken as thin)."""
    if measured is None:
        return True
    r = measured[np.asarray(path[start:])]
    r = r[np.isfinite(r)]
    return len(r) == 0 or float(np.median(r)) <= cfg.wire_max_radius


def path_end(nodes: np.ndarray, path: list[int], measured: np.ndarray | None,
             bridged: np.ndarray | None, cfg: AnalysisConfig,
             scale: float = 1.0) -> TailEnd | None:
    """Where a primary's path is ended (module docstring), None when it is kept whole.
    `scale`: the skeleton's size factor (pipeline.skeleton_scaling; 1 for a jujube): a
    big tree's limbs droop farther, so the descent across a gap is scaled with it."""
    wire = level_run_start(nodes, path, cfg)
    if wire is not None and not _wire_thin(path, wire, measured, cfg):
        wire = None
    if wire is not None and bridged is not None:
        while wire > 1 and bridged[path[wire]]:  # reached across a gap: end before the gap
            wire -= 1
    if wire is not None and wire >= 1:
        z = nodes[path[:wire + 1], 2]
        top = int(np.argmax(z))
        arc = arc_lengths(nodes[path])
        run = float(arc[-1] - arc[wire])
        if cfg.tail_min_descent > 0 and top >= 1 and z[top] - z[-1] >= cfg.tail_min_descent:
            return TailEnd(top, f"from its highest point the skeleton came "
                                f"{(z[top] - z[-1]) * 100:.0f} cm down to a dead-straight "
                                f"level run ({run * 100:.0f} cm: a trellis wire?)")
        return TailEnd(wire, f"its far part ran {run * 100:.0f} cm dead straight and level "
                             "(a trellis wire?)")
    if bridged is not None:
        end = bridged_descent(nodes, path, bridged, cfg, scale)
        if end is not None:
            z = nodes[path, 2]
            return TailEnd(end, f"past its highest point the skeleton crossed an occlusion "
                                f"gap and ran {(z.max() - z[int(np.argmax(z)):].min()) * 100:.0f}"
                                " cm down (another tree's crown?)")
    if measured is not None:
        top = foreign_tail(nodes, path, measured, cfg)
        if top is not None and top >= 1:
            arc = arc_lengths(nodes[path])
            return TailEnd(top, f"past its highest point the skeleton ran "
                                f"{(arc[-1] - arc[top]) * 100:.0f} cm down while getting "
                                "thicker (another tree's branch or a post)")
    return None
