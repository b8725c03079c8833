"""Pre-processing of one view (paper section 3.1): pass-through box, ground plane,
Statistical Outlier Removal (keeping thin branches: `curve_mask`), optional voxel grid;
and removal of the target balls and their stands once registration has found them.

Order matters: target balls are detected on the view after pass-through and ground
removal (`clean_view(...).target_search_indices`, or `clean_view` without target
centres, which keeps balls and stands); `target_mask` then drops them from the tree.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.cleaning_config import CleaningConfig  # re-exported: the light config module
from pipeline.local_surface import as_points
from pipeline.neighbour_pairs import ball_pairs
from pipeline.registration_errors import InvalidPointsError

Box = tuple[Sequence[float], Sequence[float]]


@dataclass(frozen=True)
class GroundPlane:
    normal: np.ndarray  # (3,) unit, pointing up (n_z > 0)
    d: float  # plane: normal . x + d = 0
    inliers: int


@dataclass(frozen=True)
class CleanResult:
    kept_indices: np.ndarray  # (K,) int64 indices into the input points, ascending
    removed: dict[str, int]  # points removed by each step, in order of the steps
    ground_plane: GroundPlane | None
    # After pass-through and ground removal only (balls and stands intact), when asked.
    target_search_indices: np.ndarray | None = None


def pass_through(points: np.ndarray, box: Box) -> np.ndarray:
    """Mask of the points inside the axis-aligned box (min corner, max corner)."""
    pts = as_points(points)
    lo = np.asarray(box[0], dtype=float)
    hi = np.asarray(box[1], dtype=float)
    return np.all((pts >= lo) & (pts <= hi), axis=1)


def _plane_from_triples(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (S, 3) and offsets (S,) of the planes through (S, 3, 3) triples."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    n = n / np.where(norm > 0, norm, 1.0)[:, None]
    n[norm == 0] = 0.0
    n *= np.where(n[:, 2] < 0, -1.0, 1.0)[:, None]
    return n, -np.einsum("ij,ij->i", n, tri[:, 0])


def fit_ground_plane(
    points: np.ndarray,
    distance: float = 0.02,
    max_height: float = 0.25,
    max_tilt_rad: float = np.radians(10.0),
    iterations: int = 200,
    min_inliers: int = 200,
    seed: int = 0,
    max_scored_points: int = 5000,
) -> tuple[np.ndarray, float, np.ndarray] | None:
    """RANSAC plane of the low points (z < max_height), near-horizontal, then a least
    squares refit on its inliers. Returns (unit normal pointing up, d, inlier mask over
    `points`) with normal . x + d = 0, or None when no such plane has enough inliers."""
    pts = as_points(points)
    low_idx = np.flatnonzero(pts[:, 2] < max_height)
    if low_idx.size < max(3, min_inliers):
        return None
    rng = np.random.default_rng(seed)
    low = pts[low_idx]
    scored = low if low.shape[0] <= max_scored_points else low[
        rng.choice(low.shape[0], max_scored_points, replace=False)
    ]
    samples = rng.integers(0, low.shape[0], size=(iterations, 3))
    normals, offsets = _plane_from_triples(low[samples])
    ok = normals[:, 2] >= np.cos(max_tilt_rad)
    if not np.any(ok):
        return None
    normals, offsets = normals[ok], offsets[ok]
    # Score every hypothesis on the same subset at once: (S, M) distances.
    counts = (np.abs(scored @ normals.T + offsets) < distance).sum(axis=0)
    best = int(np.argmax(counts))
    inl = np.abs(low @ normals[best] + offsets[best]) < distance
    if inl.sum() < 3:
        return None
    centre = low[inl].mean(axis=0)
    _, _, vt = np.linalg.svd(low[inl] - centre, full_matrices=False)
    normal = vt[2] * (1.0 if vt[2, 2] >= 0 else -1.0)
    if normal[2] < np.cos(max_tilt_rad):
        normal, centre = normals[best], low[inl].mean(axis=0)
    d = float(-normal @ centre)
    mask = np.zeros(pts.shape[0], dtype=bool)
    mask[low_idx] = np.abs(low @ normal + d) < distance
    if mask.sum() < min_inliers:
        return None
    return normal, d, mask


def statistical_outlier_mask(points: np.ndarray, k: int = 40, std_ratio: float = 0.5,
                             curves: CurveRule | None = None,
                             curve_eligible: np.ndarray | None = None,
                             workers: int = 1) -> np.ndarray:
    """Mask of inliers by Statistical Outlier Removal: a point is an outlier when its mean
    distance to its k nearest neighbours exceeds mean + std_ratio * std over the cloud.
    With `curves`, outliers lying on a well-sampled curve are kept (`curve_mask`), among
    the points `curve_eligible` allows (all when None). `workers` threads run the k-NN
    query (each point's neighbours are its own: the same result with any number)."""
    pts = as_points(points)
    n = pts.shape[0]
    if n <= 1:
        return np.ones(n, dtype=bool)
    k_eff = min(k, n - 1)
    # Sliding-midpoint splits (balanced_tree=False) build and query about 25 % faster here;
    # the k-NN distances are exact either way (only distances are used).
    tree = cKDTree(pts, balanced_tree=False)
    dist, _ = tree.query(pts, k=k_eff + 1, workers=workers)
    mean_d = dist[:, 1:].mean(axis=1)  # column 0 is the point itself
    keep = mean_d <= mean_d.mean() + std_ratio * mean_d.std()
    if curves is not None and not keep.all():
        out = np.flatnonzero(~keep if curve_eligible is None else ~keep & curve_eligible)
        spacing = float(np.median(dist[:, 1]))
        keep[out[curve_mask(pts, out, tree, spacing, curves)]] = True
    return keep


@dataclass(frozen=True)
class CurveRule:
    """When a point SOR calls sparse is a sample of a thin branch (`CleaningConfig`)."""

    neighbours: int = 16
    min_linearity: float = 0.75
    max_spacing: float = 2.5  # 2nd-neighbour distance, in median nearest-neighbour spacings
    min_height: float = 0.25  # above the ground: lower thin curves are grass and weeds
    max_straight_run: float = 0.9  # a longer dead-straight run is a wire (0: no test)

    @classmethod
    def of(cls, config: CleaningConfig) -> CurveRule | None:
        if not config.sor_keep_curves:
            return None
        return cls(config.curve_neighbours, config.curve_min_linearity,
                   config.curve_max_spacing, config.curve_min_height,
                   config.curve_max_straight_run)


def curve_mask(points: np.ndarray, candidates: np.ndarray, tree: cKDTree, spacing: float,
               rule: CurveRule) -> np.ndarray:
    """Which of `candidates` (indices into `points`) lie on a well-sampled curve: their
    second neighbour within `max_spacing` median spacings (not isolated) and their
    neighbours spread along one line (linearity (l1 - l2) / l1 of the covariance).

    SOR's statistic is the mean distance to k = 40 neighbours. A branch one to three
    depth pixels wide (a young tree's 8-19 mm primaries at 2 m, 5.5 mm a pixel) has its
    40 neighbours spread 10 cm along it: 1.3-1.5x the mean distance of a surface point,
    so SOR at lambda = 0.5 removed half of such a tree's wood (hard tree 3: 453 of 953
    wood points of view 0). A flying pixel or a stray return has no close second
    neighbour, or its neighbours are not on a line. The points SOR removes along a thick
    trunk's silhouette (grazing) have the trunk's surface among their 16 neighbours
    (linearity 0.26-0.67 on hard tree 9, thin branches 0.81-0.98): put back, they pulled
    the trunk's nodes sideways into parallel chains."""
    k = min(rule.neighbours, points.shape[0] - 1)
    if candidates.size == 0 or k < 3:
        return np.zeros(candidates.size, dtype=bool)
    dist, nb = tree.query(points[candidates], k=k + 1)
    close = dist[:, 2] <= rule.max_spacing * spacing
    nbs = points[nb]  # (C, k + 1, 3), the point itself included
    centred = nbs - nbs.mean(axis=1, keepdims=True)
    ev, vec = np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred))
    top = np.maximum(ev[:, 2], 1e-30)
    linear = (ev[:, 2] - ev[:, 1]) / top >= rule.min_linearity
    keep = close & linear
    if rule.max_straight_run > 0.0 and keep.any():
        keep[keep] = ~_straight_runs(points[candidates[keep]], vec[keep, :, 2],
                                     rule.max_straight_run)
    return keep


RUN_RADIUS = 0.50  # m, how far along its own line a candidate looks for a wire's run
RUN_WIDTH = 0.01  # m, off that line a fellow point still counts as on the run


def _straight_runs(points: np.ndarray, axes: np.ndarray, longest: float) -> np.ndarray:
    """Which points lie on a dead-straight run: along the point's own line (`axes`, the
    main direction of its neighbours) the fellow candidates within RUN_WIDTH of the line
    and RUN_RADIUS of the point (at least 20) span more than `longest`. A trellis wire
    along the row, not wood: a thin branch end that SOR removes is tens of centimetres
    long and bends or forks; a 3 mm wire crosses the whole pass-through box in one
    straight line (hard set: 15 false primaries along it once the curves were put back).
    Judged along each point's line, so twigs crossing the wire do not hide it."""
    n = len(points)
    out = np.zeros(n, dtype=bool)
    if n < 20:
        return out
    tree = cKDTree(points)
    idx = _run_candidates(points, axes, longest, tree)
    if idx.size == 0:
        return out
    rows, cols = ball_pairs(tree.query_ball_point(points[idx], RUN_RADIUS))
    rows = idx[rows]
    rows, cols, t = _on_line(points, axes, rows, cols)
    hi = np.full(n, -np.inf)
    lo = np.full(n, np.inf)
    np.maximum.at(hi, rows, t)
    np.minimum.at(lo, rows, t)
    wire = (np.bincount(rows, minlength=n) >= 20) & (hi - lo > longest)
    # The run's last RUN_RADIUS sees it on one side only: points on a wire point's line
    # near it belong to the wire too.
    out[cols[wire[rows]]] = True
    return out | wire


def _on_line(points: np.ndarray, axes: np.ndarray, rows: np.ndarray,
             cols: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (row, col) pairs whose col lies within RUN_WIDTH of row's line, with its
    position t along that line."""
    rel = points[cols] - points[rows]
    t = np.einsum("ij,ij->i", rel, axes[rows])
    on = np.linalg.norm(rel - t[:, None] * axes[rows], axis=1) <= RUN_WIDTH
    return rows[on], cols[on], t[on]


def _run_candidates(points: np.ndarray, axes: np.ndarray, longest: float,
                    tree: cKDTree) -> np.ndarray:
    """Indices of the points that can be on a run longer than `longest`: within
    RUN_RADIUS, a span over `longest` needs a fellow on the line beyond
    `longest - RUN_RADIUS` on both sides. Two small probes per point test that, so that
    the full RUN_RADIUS query (all pairs within 0.5 m: 10.7 M in a dense bush, 13 s) runs
    only for these; the result is the same."""
    reach = longest - RUN_RADIUS
    if reach <= 0.0:
        return np.arange(len(points))
    possible = np.ones(len(points), dtype=bool)
    probe = np.hypot((RUN_RADIUS - reach) / 2, RUN_WIDTH)  # holds that end of the line
    for side in (1.0, -1.0):
        centre = points + side * (RUN_RADIUS + reach) / 2 * axes
        rows, cols = ball_pairs(tree.query_ball_point(centre, probe))
        rows, cols, t = _on_line(points, axes, rows, cols)
        dist = np.linalg.norm(points[cols] - points[rows], axis=1)
        end = (side * t > reach) & (dist <= RUN_RADIUS)
        possible &= np.bincount(rows[end], minlength=len(points)) > 0
    return np.flatnonzero(possible)


def voxel_downsample(
    points: np.ndarray, voxel: float, colors: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """One point per occupied voxel: the input point nearest its voxel's centroid, so
    points and colours stay real samples. Returns (points, colors or None, indices)."""
    pts = as_points(points)
    if voxel <= 0.0 or pts.shape[0] == 0:
        idx = np.arange(pts.shape[0])
    else:
        cells = np.floor((pts - pts.min(axis=0)) / voxel).astype(np.int64)
        # One int64 key per cell (a 1-D unique is far faster than unique rows).
        dims = cells.max(axis=0) + 1
        key = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
        inverse = inverse.ravel()
        centroids = np.stack(
            [np.bincount(inverse, weights=pts[:, k], minlength=counts.size) for k in range(3)],
            axis=1) / counts[:, None]
        dist = np.linalg.norm(pts - centroids[inverse], axis=1)
        order = np.lexsort((dist, inverse))
        first = np.ones(order.size, dtype=bool)
        first[1:] = inverse[order[1:]] != inverse[order[:-1]]
        idx = np.sort(order[first])
    cols = None if colors is None else np.asarray(colors)[idx]
    return pts[idx], cols, idx


def voxel_thin(points: np.ndarray, voxel: float) -> np.ndarray:
    """Indices (sorted) of one point per occupied voxel, the first in input order: a cheap
    thinning for very large clouds, before any neighbour search."""
    pts = as_points(points)
    if voxel <= 0.0 or pts.shape[0] == 0:
        return np.arange(pts.shape[0])
    cells = ((pts - pts.min(axis=0)) * (1.0 / voxel)).astype(np.int64)
    dims = cells.max(axis=0) + 1
    key = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    _, first = np.unique(key, return_index=True)
    return np.sort(first)


def target_mask(
    points: np.ndarray,
    centres: Sequence[Sequence[float]] | np.ndarray,
    radius: float,
    margin: float = 0.015,
    stand_radius: float = 0.03,
    ground_z: float = 0.0,
) -> np.ndarray:
    """Mask of the points on the target balls (within radius + margin of a centre) and
    on their stands (within stand_radius of the vertical line from a ball to the ground)."""
    pts = as_points(points)
    mask = np.zeros(pts.shape[0], dtype=bool)
    for c in np.asarray(centres, dtype=float).reshape(-1, 3):
        mask |= np.linalg.norm(pts - c, axis=1) <= radius + margin
        below = (pts[:, 2] <= c[2]) & (pts[:, 2] >= ground_z - margin)
        mask |= below & (np.linalg.norm(pts[:, :2] - c[:2], axis=1) <= stand_radius)
    return mask


def clean_view(
    points: np.ndarray,
    colors: np.ndarray | None,
    config: CleaningConfig,
    keep_mask_for_balls: bool = False,
    target_centres: Sequence[Sequence[float]] | np.ndarray = (),
    target_radius: float = 0.0,
    seed: int = 0,
    workers: int = 1,
) -> CleanResult:
    """Pass-through, ground removal, targets (if centres are given), SOR, voxel grid.

    With keep_mask_for_balls the result also holds the indices after pass-through and
    ground removal only: the cloud to search for target balls in. Colours are only
    checked for length here (the caller indexes them with kept_indices). `workers`:
    threads for SOR's k-NN query (statistical_outlier_mask)."""
    pts = as_points(points)
    if colors is not None and len(colors) != pts.shape[0]:
        raise InvalidPointsError(
            f"colors has {len(colors)} rows but points has {pts.shape[0]}"
        )
    removed: dict[str, int] = {}
    idx = np.flatnonzero(pass_through(pts, (config.box_min, config.box_max)))
    removed["pass_through"] = pts.shape[0] - idx.size

    plane: GroundPlane | None = None
    height = pts[idx, 2]  # above the ground: the station frame's z = 0 unless a plane fits
    if config.remove_ground and idx.size:
        fit = fit_ground_plane(
            pts[idx], config.ground_distance, config.ground_search_height,
            np.radians(config.ground_max_tilt_deg), config.ground_iterations,
            config.min_ground_points, seed,
        )
        if fit is None:
            height = pts[idx, 2]  # no plane found: trust the station frame's z = 0
        else:
            normal, d, mask = fit
            plane = GroundPlane(normal=normal, d=d, inliers=int(mask.sum()))
            height = pts[idx] @ normal + d
        keep = height > config.ground_band
        removed["ground"] = int(idx.size - keep.sum())
        idx, height = idx[keep], height[keep]
    else:
        removed["ground"] = 0
    search = idx.copy() if keep_mask_for_balls else None

    centres = np.asarray(target_centres, dtype=float).reshape(-1, 3)
    if centres.shape[0] and idx.size:
        ground_z = 0.0 if plane is None else -plane.d / plane.normal[2]
        tm = target_mask(pts[idx], centres, target_radius, config.target_margin,
                         config.stand_radius, ground_z)
        removed["targets"] = int(tm.sum())
        idx, height = idx[~tm], height[~tm]
    else:
        removed["targets"] = 0

    if idx.size:
        rule = CurveRule.of(config)
        keep = statistical_outlier_mask(pts[idx], config.sor_k, config.sor_std_ratio, rule,
                                        None if rule is None else height >= rule.min_height,
                                        workers)
        removed["sor"] = int(idx.size - keep.sum())
        idx = idx[keep]
    else:
        removed["sor"] = 0

    if config.voxel_size > 0.0 and idx.size:
        _, _, sub = voxel_downsample(pts[idx], config.voxel_size)
        removed["voxel"] = int(idx.size - sub.size)
        idx = idx[sub]
    else:
        removed["voxel"] = 0
    return CleanResult(kept_indices=idx.astype(np.int64), removed=removed,
                       ground_plane=plane, target_search_indices=search)
