"""Where a primary's path runs on into wood that is not its own: down and thickening.

Wood thins from the trunk outward (a child is never thicker than its parent), and a
branch that droops gets thinner toward its tip. A stretch that, past the path's highest
point, comes down while it measures steadily thicker is walked the wrong way: another
tree's branch met near this one's tip (the skeleton reached it across a gap, hard tree
45: down 53 cm from the tip of a primary into the neighbour's crown, 3 to 20 mm), or a
post. The path is ended at its highest point before that stretch. Pure.
"""

from __future__ import annotations

import numpy as np

from pipeline.polyline import arc_lengths
from pipeline.skeleton_analysis_config import AnalysisConfig


def _rank(x: np.ndarray) -> np.ndarray:
    return np.argsort(np.argsort(x, kind="stable"), kind="stable").astype(float)


def _running_median(x: np.ndarray, half: int = 1) -> np.ndarray:
    return np.array([np.median(x[max(0, i - half):i + half + 1]) for i in range(len(x))])


def foreign_tail(nodes: np.ndarray, path: list[int], measured: np.ndarray,
                 cfg: AnalysisConfig) -> int | None:
    """Index in `path` of its highest node when, beyond it, the path descends at least
    `tail_min_descent` over which the measured radius (`measured` per node, NaN: not
    measured) grows steadily (rank correlation with the arc at least
    `tail_min_correlation`) to at least `tail_thicken_ratio` times its smallest running
    median; None otherwise."""
    if cfg.tail_min_descent <= 0 or len(path) < 4:
        return None
    z = nodes[path, 2]
    top = int(np.argmax(z))
    if z[top] - z[-1] < cfg.tail_min_descent:
        return None
    after = np.asarray(path[top:])
    r = measured[after]
    finite = np.isfinite(r)
    if finite.sum() < 6:
        return None
    r = r[finite]
    arc = arc_lengths(nodes[after])[finite]
    rho = float(np.corrcoef(_rank(arc), _rank(r))[0, 1])
    smooth = _running_median(r)
    if rho >= cfg.tail_min_correlation and smooth[-1] >= cfg.tail_thicken_ratio * smooth.min():
        return top
    return None
