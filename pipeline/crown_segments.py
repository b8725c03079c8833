"""Straight pieces of branch that both views see away from the platform axis: cylinders
for the fallback refinement, levers for its angle (and the only ones when the low band
has too little away from the axis: a stand hidden, a post dropped). Each view sees one
side of a branch, as of a stand; a piece is a ball of points around a seed whose two
views' points together are line-like (PCA), with enough points from each view.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from pipeline.axis_refinement_config import AxisRefinementConfig


def crown_segments(fixed: np.ndarray, moving: np.ndarray, axis_xy: np.ndarray,
                   cfg: AxisRefinementConfig, rng: np.random.Generator
                   ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(fixed points, moving points, unit direction) per piece, the most line-like first,
    at most `cfg.max_crown_segments`. moving: nominally placed."""

    def select(p: np.ndarray) -> np.ndarray:
        lever = np.linalg.norm(p[:, :2] - axis_xy, axis=1)
        return p[(p[:, 2] >= cfg.band_high) & (p[:, 2] <= cfg.crown_high)
                 & (lever >= cfg.min_lever)]

    f, m = select(fixed), select(moving)
    need = cfg.min_segment_points
    if f.shape[0] < need or m.shape[0] < need:
        return []
    keys = np.floor(f / cfg.segment_spacing).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    seeds = f[np.sort(first)]
    idx_f = cKDTree(f).query_ball_point(seeds, cfg.segment_radius)
    idx_m = cKDTree(m).query_ball_point(seeds, cfg.segment_radius)
    found: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
    for i_f, i_m in zip(idx_f, idx_m, strict=True):
        if len(i_f) < need or len(i_m) < need:
            continue
        pf, pm = f[i_f], m[i_m]
        pts = np.vstack([pf, pm])
        w, v = np.linalg.eigh(np.cov((pts - pts.mean(axis=0)).T))
        if w[2] <= 0.0:
            continue
        linearity = float((w[2] - w[1]) / w[2])
        if linearity < cfg.min_linearity:
            continue
        found.append((linearity, _subset(pf, cfg.segment_points, rng),
                      _subset(pm, cfg.segment_points, rng), v[:, 2]))
    found.sort(key=lambda s: -s[0])
    return [(a, b, d) for _, a, b, d in found[:cfg.max_crown_segments]]


def _subset(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    if points.shape[0] <= n:
        return points
    return points[np.sort(rng.choice(points.shape[0], n, replace=False))]
