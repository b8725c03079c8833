"""Is this cloud a tree? Cues measured on the grown skeleton and the points around it.

A tree's points lie on the surface of its branches: at a consistent distance from the
skeleton's axis, which runs in fairly straight segments, forks a few times per metre,
and whose measured radius shrinks from the root to the tips. Space colonization grows a
skeleton through anything (uniform noise, a wall, a bush), but there the points fill
the space around the nodes, the chains wander and fork everywhere, and the radius does
not fall toward the tips. A fifth cue is measured on the cloud alone, its local
dimension: around a point on a surface (bark, a wall, the ground) the number of
neighbours grows with the square of the radius, along a thin twig linearly, in noise
with the cube. It is measured between r and 2r, r the larger of the 16th neighbour's
distance and 2 cm (above a scanner's noise), so it is the same for noise of any size or
density; that cue alone decides. Two cues look at the base, where a tree is one stem:
the lowest section of the cloud is a ring (the trunk radius the skeleton stage measured,
pipeline.skeleton_scaling.trunk_radius, NaN when the slice holds no ring), and a plane
`stem_height` above the root is crossed by few of the skeleton's edges (the trunk, a low
branch, a weed or a post grown with it), where a bush's twigs cross it everywhere. The
others decide together: the cloud is not a tree when `min_failed_cues` of them fail (the
two base cues among them, and planarity: the share of points on flat patches at 0.6-1 m,
walls and roofs). The cues' distributions on simulated and real trees and on
non-trees, and the thresholds chosen from them, are in docs/pipeline-skeleton.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.neighbour_pairs import ball_pairs
from pipeline.polyline import polyline_length
from pipeline.skeleton_errors import SkeletonStageError
from pipeline.skeleton_fit import SkeletonFit
from pipeline.space_colonization import Skeleton
from pipeline.tree_likeness_config import TreeLikenessConfig  # re-exported: the light config module


class NotATreeError(SkeletonStageError):
    """The cloud fills a volume like noise: no skeleton is grown from it."""


@dataclass(frozen=True)
class TreeLikeness:
    local_dimension: float
    shell_fraction: float
    straightness: float
    forks_per_metre: float
    taper_correlation: float  # Spearman, radius vs path distance from the root
    skeleton_length: float
    trunk_radius: float  # the lowest ring's radius (NaN: no ring at the base), m
    stem_crossings: int  # skeleton edges crossing the plane stem_height above the root
    planar_fraction: float  # sampled points whose neighbourhood is a plane (walls, roofs)
    failed: tuple[str, ...]  # cue names that fail their threshold, in words
    is_tree: bool

    def as_record(self) -> dict[str, object]:
        return {"local_dimension": round(self.local_dimension, 3),
                "shell_fraction": round(self.shell_fraction, 4),
                "straightness": round(self.straightness, 4),
                "forks_per_metre": round(self.forks_per_metre, 3),
                "taper_correlation": round(self.taper_correlation, 4),
                "skeleton_length_m": round(self.skeleton_length, 3),
                "trunk_radius_m": (round(self.trunk_radius, 4)
                                   if np.isfinite(self.trunk_radius) else None),
                "stem_crossings": self.stem_crossings,
                "planar_fraction": round(self.planar_fraction, 4),
                "failed": list(self.failed), "is_tree": self.is_tree}


def local_dimension(points: np.ndarray, neighbours: int = 16, min_scale: float = 0.02,
                    samples: int = 4000, seed: int = 0, workers: int = 1) -> float:
    """Median over sampled points of log2(N(2r) / N(r)), N the neighbour count within a
    radius and r = max(distance to the `neighbours`-th neighbour, min_scale): about 1 on
    a twig, 2 on a surface, 3 in a volume (docs/pipeline-skeleton.md). `workers` threads
    run the queries (each sample's counts are its own: the same with any number)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    k = min(neighbours, len(pts) - 1)
    if k < 2:
        return 0.0
    rng = np.random.default_rng(seed)
    query = pts if len(pts) <= samples else pts[rng.choice(len(pts), samples, replace=False)]
    tree = cKDTree(pts, balanced_tree=False)  # faster; distances and counts are exact
    dist, _ = tree.query(query, k=k + 1, workers=workers)  # the point itself first
    r = np.maximum(dist[:, -1], min_scale)
    inner = np.asarray(tree.query_ball_point(query, r, return_length=True, workers=workers),
                       dtype=float)
    outer = np.asarray(tree.query_ball_point(query, 2.0 * r, return_length=True,
                                             workers=workers), dtype=float)
    return float(np.median(np.log2(outer / np.maximum(inner, 1.0))))


PLANE_THICKNESS = 0.02  # smallest covariance eigenvalue under this share of the middle one
PLANE_SPREAD = 0.25  # ... and the middle one at least this share of the largest
PLANE_MIN_NEIGHBOURS = 20


def _first_per_cell(cells: np.ndarray) -> np.ndarray:
    """Ascending indices of the first row of each distinct (N, 3) row of non-negative
    cell numbers: np.sort(np.unique(cells, axis=0, return_index=True)[1]), with each row
    as one int64 key (c0 d1 + c1) d2 + c2, a one-to-one code, so the same first rows.
    Row-wise unique sorts a structured view (a 200 k-point tree's 31 k rows: ~40 ms
    against ~3 ms)."""
    dims = cells.max(axis=0) + 1
    if float(np.prod(dims.astype(float))) >= 2.0**62:  # the key would overflow
        return np.sort(np.unique(cells, axis=0, return_index=True)[1])
    key = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    return np.sort(np.unique(key, return_index=True)[1])


def planar_fraction(points: np.ndarray, scales: tuple[float, ...], samples: int = 300,
                    seed: int = 0) -> float:
    """The largest, over the neighbourhood radii `scales`, share of sampled points whose
    neighbours (at least 20) lie on a plane: a thin (l3 < 0.02 l2), two-dimensional
    (l2 > 0.25 l1) patch. Wood is curved or thin at these scales (a trunk is a cylinder,
    a twig a line); a wall or a roof is flat (docs/pipeline-skeleton.md)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) < PLANE_MIN_NEIGHBOURS:
        return 0.0
    # Planes at 0.6-1 m do not need 4 mm samples: one point per cell of an eighth of the
    # smallest scale keeps the shape and makes the cost independent of the density.
    cell = min(scales) / 8.0
    pts = pts[_first_per_cell(np.floor((pts - pts.min(axis=0)) / cell).astype(np.int64))]
    rng = np.random.default_rng(seed)
    query = pts if len(pts) <= samples else pts[rng.choice(len(pts), samples, replace=False)]
    tree = cKDTree(pts)
    outer = np.einsum("ni,nj->nij", pts, pts).reshape(-1, 9)
    best = 0.0
    for rho in scales:
        rows, cols = ball_pairs(tree.query_ball_point(query, rho))
        counts = np.bincount(rows, minlength=len(query))
        # Neighbourhood sums of x and x x^T at once: covariance = E[x x^T] - E[x] E[x]^T.
        n = np.maximum(counts, 1)[:, None]
        mean = np.stack([np.bincount(rows, pts[cols, k], len(query)) for k in range(3)],
                        axis=1) / n
        second = np.stack([np.bincount(rows, outer[cols, k], len(query)) for k in range(9)],
                          axis=1) / n
        cov = second.reshape(-1, 3, 3) - np.einsum("ni,nj->nij", mean, mean)
        ev = np.linalg.eigvalsh(cov)  # ascending
        flat = ((counts >= PLANE_MIN_NEIGHBOURS) & (ev[:, 0] < PLANE_THICKNESS * ev[:, 1])
                & (ev[:, 1] > PLANE_SPREAD * ev[:, 2]))
        best = max(best, float(flat.mean()))
    return best


def _shell_fraction(fit: SkeletonFit, cfg: TreeLikenessConfig) -> float:
    med = fit.node_radius[fit.nearest]
    ok = np.isfinite(med) & fit.near  # unreached points say nothing about the surface
    if not np.any(ok):
        return 0.0
    width = np.maximum(cfg.shell_tolerance * med[ok], cfg.shell_min_width)
    return float(np.mean(np.abs(fit.radial[ok] - med[ok]) <= width))


def _chains(skeleton: Skeleton, children: list[np.ndarray]) -> list[list[int]]:
    """Node chains from a fork (or the root) to the next fork or leaf."""
    chains = []
    starts = [int(r) for r in skeleton.roots]
    starts += [int(v) for v in range(skeleton.size) if len(children[v]) > 1]
    for s in starts:
        for k in children[s]:
            chain = [s, int(k)]
            while len(children[chain[-1]]) == 1:
                chain.append(int(children[chain[-1]][0]))
            chains.append(chain)
    return chains


def _straightness(skeleton: Skeleton, chains: list[list[int]]) -> float:
    nodes = skeleton.nodes
    arcs, chords = [], []
    for chain in chains:
        if len(chain) < 3:
            continue
        arcs.append(polyline_length(nodes[chain]))
        chords.append(float(np.linalg.norm(nodes[chain[-1]] - nodes[chain[0]])))
    if not arcs:
        return 1.0
    return float(np.sum(chords) / max(np.sum(arcs), 1e-12))


def _rank(x: np.ndarray) -> np.ndarray:
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(len(x))
    return r


def _taper_correlation(skeleton: Skeleton, fit: SkeletonFit) -> float:
    """Spearman correlation of measured node radius with path distance from the root."""
    depth = np.zeros(skeleton.size)
    for v in range(skeleton.size):  # grown skeletons list parents before children
        p = skeleton.parent[v]
        if p >= 0:
            depth[v] = depth[p] + float(np.linalg.norm(skeleton.nodes[v] - skeleton.nodes[p]))
    ok = np.isfinite(fit.node_radius)
    if ok.sum() < 5:
        return 0.0
    a, b = _rank(depth[ok]), _rank(fit.node_radius[ok])
    sa, sb = a.std(), b.std()
    if sa < 1e-12 or sb < 1e-12:
        return 0.0
    return float(np.mean((a - a.mean()) * (b - b.mean())) / (sa * sb))


def stem_crossings(skeleton: Skeleton, height: float) -> int:
    """How many skeleton edges cross the horizontal plane `height` above the root."""
    if skeleton.size < 2:
        return 0
    rel = skeleton.nodes[:, 2] - skeleton.nodes[int(skeleton.roots[0]), 2] - height
    child = np.flatnonzero(skeleton.parent >= 0)
    return int(np.count_nonzero(rel[child] * rel[skeleton.parent[child]] < 0))


def cloud_dimension(points: np.ndarray, cfg: TreeLikenessConfig, seed: int = 0,
                    workers: int = 1) -> float:
    """The cloud's local dimension; raises NotATreeError above max_local_dimension (when
    the test is enabled), before a skeleton is grown through noise for nothing (a minute
    for 5 M uniform points)."""
    dimension = local_dimension(points, cfg.dimension_neighbours, cfg.dimension_min_scale,
                                cfg.dimension_samples, seed, workers)
    if cfg.enabled and dimension > cfg.max_local_dimension:
        raise NotATreeError(f"not a tree: {_volume_words(dimension, cfg)}")
    return dimension


def _volume_words(dimension: float, cfg: TreeLikenessConfig) -> str:
    return (f"the points fill a volume like noise (local dimension {dimension:.1f}, a tree: "
            f"<= {cfg.max_local_dimension:.1f})")


def tree_likeness(skeleton: Skeleton, points: np.ndarray, fit: SkeletonFit,
                  config: TreeLikenessConfig | None = None, seed: int = 0,
                  dimension: float | None = None,
                  grown: Skeleton | None = None) -> TreeLikeness:
    """The cues and the decision; `dimension` if already measured (cloud_dimension).
    `grown`: the skeleton as grown, before members running down to the ground were cut
    (pipeline/clutter_members.py); the stem cue counts its crossings, since that cut
    removes a bush's low twigs as if they were weeds and would leave one stem."""
    cfg = config or TreeLikenessConfig()
    if dimension is None:
        dimension = local_dimension(points, cfg.dimension_neighbours, cfg.dimension_min_scale,
                                    cfg.dimension_samples, seed)
    children = skeleton.children()
    length = float(skeleton.edge_lengths().sum())
    forks = sum(1 for c in children if len(c) > 1)
    shell = _shell_fraction(fit, cfg)
    straight = _straightness(skeleton, _chains(skeleton, children))
    per_metre = forks / length if length > 0 else 0.0
    taper = _taper_correlation(skeleton, fit)
    trunk = float(skeleton.parameters.get("trunk_radius", float("nan")))
    crossings = stem_crossings(grown if grown is not None else skeleton, cfg.stem_height)
    planar = planar_fraction(points, tuple(cfg.planar_scales), cfg.planar_samples, seed)
    failed = []
    if planar > cfg.max_planar_fraction:
        failed.append(f"{planar:.0%} of the points lie on flat patches (walls, a roof; a "
                      f"tree: <= {cfg.max_planar_fraction:.0%})")
    if not np.isfinite(trunk):
        failed.append("no trunk: the lowest section of the cloud is not a ring")
    if crossings > cfg.max_stem_crossings:
        failed.append(f"not one stem: {crossings} branches cross the plane "
                      f"{cfg.stem_height * 100:.0f} cm above the base (a tree: <= "
                      f"{cfg.max_stem_crossings})")
    if shell < cfg.min_shell_fraction:
        failed.append(f"only {shell:.0%} of the points lie on a branch surface "
                      f"(a tree: >= {cfg.min_shell_fraction:.0%})")
    if straight < cfg.min_straightness:
        failed.append(f"the skeleton's segments wander (straightness {straight:.2f}, a tree: "
                      f">= {cfg.min_straightness:.2f})")
    if per_metre > cfg.max_forks_per_metre:
        failed.append(f"{per_metre:.1f} forks per metre of skeleton (a tree: <= "
                      f"{cfg.max_forks_per_metre:.0f})")
    thin_ring = bool(np.isfinite(trunk)) and trunk <= cfg.taper_min_trunk_radius
    if taper >= cfg.max_taper_correlation and not thin_ring:
        failed.append(f"the radius does not decrease toward the tips (rank correlation "
                      f"{taper:+.2f})")
    is_tree = not cfg.enabled or len(failed) < cfg.min_failed_cues
    if dimension > cfg.max_local_dimension:
        failed.insert(0, _volume_words(dimension, cfg))
        is_tree = not cfg.enabled
    return TreeLikeness(dimension, shell, straight, per_metre, taper, length, trunk,
                        crossings, planar, tuple(failed), is_tree)
