"""A primary carrying a "lateral" about as long as its own rest: the side is likely a
primary itself, and the path below the junction trunk grown as a chain beside it
(docs/pipeline-skeleton.md, "Long sides").

On an old tree with a thick trunk the skeleton can grow the trunk's top as a chain on
its surface that runs on into one primary; the primaries leaving the trunk above the
chain's start then hang off that chain as its laterals, the tree looks like one with
fewer, longer primaries, and the cut sits at 2/3 of trunk + primary. A jujube lateral is
short beside its primary; one of 0.8 m or more, as long as most of the path's rest, is
not one. Pure.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pipeline.polyline import arc_lengths
from pipeline.skeleton_analysis import AnalysisConfig, Branch, lead_length


def long_side_reason(branch: Branch, labels: Sequence[str], nodes: np.ndarray,
                     children: Sequence[np.ndarray], reach: np.ndarray,
                     cfg: AnalysisConfig) -> str | None:
    """Words for the longest such side, or None. `reach[v]`: the longest downward path
    below node v; `labels`: each skeleton node's label."""
    if cfg.flag_long_side_length <= 0:
        return None
    path = branch.nodes
    arc = arc_lengths(branch.polyline)
    on_path = set(path)
    best: tuple[float, float, float] | None = None
    for j in range(1, len(path) - 1):
        if arc[j] < cfg.flag_long_side_min_along:
            continue
        rest = float(arc[-1] - arc[j])
        for kid in children[path[j]]:
            kid = int(kid)
            if kid in on_path or labels[kid] != "lateral":
                continue
            side = lead_length(nodes, reach, path[j], kid)
            if (side >= cfg.flag_long_side_length and side >= cfg.flag_long_side_share * rest
                    and (best is None or side > best[0])):
                best = (side, float(arc[j]), rest)
    if best is None:
        return None
    side, at, rest = best
    return (f"a branch {side * 100:.0f} cm long leaves it {at * 100:.0f} cm along, as long as "
            f"most of its rest ({rest * 100:.0f} cm): that branch may be a primary and the "
            "path below it trunk; where this primary begins, and its cut, are unsure")
