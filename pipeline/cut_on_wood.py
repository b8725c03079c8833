"""Pruning points moved onto the wood the cloud shows (issue 8).

A pruning point is placed on the primary's skeleton path, 2/3 along it. Where growth
pulled the path toward a lateral, leaves or a neighbour's twig, the path runs 1-4 cm
beside the branch over the whole stretch around the cut, and the point lies off the
wood although the cloud shows the wood right there (docs/pipeline-skeleton.md, "Cuts
moved onto the seen wood"). Here each point is measured against the cloud across the
branch at the cut: the points in a slab `cut_on_wood_slab` either side along the
branch, within `cut_on_wood_reach` branch radii (at least `cut_on_wood_min_reach`) of
the path's line. Those points are the near side of the branch as the views saw it, so
their median sits about 0.6 radii off a cut on the axis; when it lies farther than the
branch's radius plus `cut_on_wood_margin`, the point is moved across the branch (not
along it) to that median: onto the seen wood, within about a radius of the axis. Its
distance along the branch, direction and skeleton edge stay, so the cut's place on the
primary and the pruned model are unchanged. The margin is the benchmark's "on the
branch" tolerance (flag_off_wood_margin, 1 cm), so only a cut that the path put beside
the wood moves, and every moved cut is flagged pulled_path in words
(pipeline.pruning_flags, which measures the flags where the path put the point): with
a 3 mm margin, cuts inside the tolerance moved unflagged, and under 1 % of the points
dropped one such move took hard tree 7's good cut (0.4 cm along) onto a lateral.
Fewer than `flag_off_wood_min_points` points in the slab: no wood seen, nothing to move
onto (the off-wood flag says so). Pure.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pipeline.skeleton_analysis import AnalysisConfig, PruningPoint, TreeStructure


def cross_section(point: PruningPoint, points: np.ndarray, half_width: float,
                  reach: float) -> tuple[np.ndarray, np.ndarray]:
    """(the branch's unit direction at the cut, the (M, 3) offsets across the branch from
    the cut of the points within `half_width` of it along the branch and within `reach`
    of its line): the cloud across the branch at the cut."""
    axis = np.asarray(point.direction, dtype=float)
    axis = axis / max(float(np.linalg.norm(axis)), 1e-12)
    rel = points - np.asarray(point.position, dtype=float)
    along = rel @ axis
    across = rel - along[:, None] * axis
    slab = (np.abs(along) <= half_width) & (np.linalg.norm(across, axis=1) <= reach)
    return axis, across[slab]


def cut_on_wood_shift(point: PruningPoint, points: np.ndarray,
                      cfg: AnalysisConfig) -> np.ndarray | None:
    """The move across the branch that puts `point` on the seen wood (module docstring),
    or None when it is on it already, no wood is seen there or its radius is unknown."""
    radius = point.branch_radius
    if cfg.cut_on_wood_margin < 0.0 or radius is None or not np.isfinite(radius) or radius <= 0:
        return None
    reach = max(cfg.cut_on_wood_reach * radius, cfg.cut_on_wood_min_reach)
    axis, across = cross_section(point, points, cfg.cut_on_wood_slab, reach)
    if len(across) < cfg.flag_off_wood_min_points:
        return None
    centre = np.median(across, axis=0)
    centre -= (centre @ axis) * axis  # the median of across-vectors: keep it across
    if float(np.linalg.norm(centre)) <= radius + cfg.cut_on_wood_margin:
        return None
    return centre


def place_cuts_on_wood(structure: TreeStructure, points: np.ndarray,
                       cfg: AnalysisConfig) -> tuple[TreeStructure, dict[int, np.ndarray]]:
    """The structure with every pruning point that lies beside the seen wood moved onto
    it, and {point id: the (3,) move across the branch (m)}."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    moved: dict[int, np.ndarray] = {}
    out: list[PruningPoint] = []
    for p in structure.pruning_points:
        shift = cut_on_wood_shift(p, pts, cfg)
        if shift is None:
            out.append(p)
            continue
        moved[p.id] = shift
        out.append(replace(p, position=np.asarray(p.position, dtype=float) + shift))
    if not moved:
        return structure, moved
    return replace(structure, pruning_points=tuple(out)), moved
