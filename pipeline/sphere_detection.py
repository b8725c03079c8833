"""Target-ball detection with the known radius.

A camera sees the front cap of a ball (about a hemisphere, less the grazing rim).
1. Candidates: every point votes for the two possible centres p +- r n (n its PCA normal,
   sign unknown); votes of a ball pile up at its centre, those of cylinders and planes
   spread over lines and surfaces. Peaks of a sparse 3-D vote grid (27-cell sums) with
   non-maximum suppression give candidate centres.
2. Refinement: Gauss-Newton least squares of |p - c| - r over the points in a band
   around the sphere that shrinks to `inlier_band` (robust to nearby clutter).
3. Verification, to reject what is not a ball: inlier count, RMS residual, freely fitted
   radius vs the known one, coverage of the visible cap (equal-area bins around the mean
   direction), roundness of the cap (a cylinder's band is elongated), few points inside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.local_surface import as_points, local_surface
from pipeline.sphere_detection_config import (
    SphereDetectionConfig,  # re-exported: the light config module
)


@dataclass(frozen=True)
class BallFit:
    centre: np.ndarray  # (3,) metres, in the frame of the input points
    radius_fit: float  # freely fitted radius of the inliers (a check, not used)
    rms: float  # RMS of |p - c| - r over the inliers, known radius
    inliers: int
    coverage: float  # fraction of cap bins occupied
    roundness: float
    score: float
    centre_sigma: float = 0.0  # standard error of the centre, metres (largest axis)


@dataclass(frozen=True)
class _Candidate:
    centre: np.ndarray
    votes: int


def _vote_peaks(votes: np.ndarray, cell: float, cfg: SphereDetectionConfig,
                radius: float, min_votes: int) -> list[_Candidate]:
    """Centres of the densest vote neighbourhoods, separated by at least one radius."""
    origin = votes.min(axis=0)
    ijk = np.floor((votes - origin) / cell).astype(np.int64) + 1  # +1: room for -1 offsets
    dims = ijk.max(axis=0) + 2
    keys = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    uk, counts = np.unique(keys, return_counts=True)
    seeds = counts >= max(2, min_votes // 8)  # a peak's core cell holds many votes
    sk = uk[seeds]
    if sk.size == 0:
        return []
    off = np.array([(a * dims[1] + b) * dims[2] + c
                    for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)])
    nk = sk[:, None] + off[None, :]  # (S, 27)
    pos = np.clip(np.searchsorted(uk, nk), 0, uk.size - 1)
    nc = np.where(uk[pos] == nk, counts[pos], 0)
    total = nc.sum(axis=1)
    order = np.argsort(-total, kind="stable")
    order = order[total[order] >= min_votes]
    if order.size == 0:
        return []
    # Vote-weighted centre of each seed's 27 cells.
    k = nk[order]
    cells = np.stack([k // (dims[1] * dims[2]), (k // dims[2]) % dims[1], k % dims[2]],
                     axis=2) - 0.5  # cell centres, undoing the +1 shift
    w = nc[order].astype(float)
    centres = origin + cell * (cells * w[..., None]).sum(axis=1) / w.sum(axis=1)[:, None]
    # Keep the strongest seed per radius-sized block, then suppress close neighbours.
    block = np.floor((centres - origin) / radius).astype(np.int64)
    _, first = np.unique(block, axis=0, return_index=True)
    keep = np.sort(first)  # order is by votes, so the first of a block is its strongest
    out: list[_Candidate] = []
    for c, v in zip(centres[keep], total[order][keep], strict=True):
        if any(np.linalg.norm(c - o.centre) < radius for o in out):
            continue
        out.append(_Candidate(c, int(v)))
        if len(out) >= cfg.max_candidates:
            break
    return out


def _refine_centre(local: np.ndarray, centre: np.ndarray, radius: float,
                   cfg: SphereDetectionConfig) -> tuple[np.ndarray, np.ndarray]:
    """Centre minimising sum (|p - c| - r)^2 over a shrinking band; final inlier mask
    (empty when the band loses too many points on the way: not a ball)."""
    c = centre.copy()
    band0 = cfg.initial_band_fraction * radius
    shrink = (cfg.inlier_band / band0) ** (1.0 / max(1, cfg.refine_iterations - 3))
    for it in range(cfg.refine_iterations):
        band = max(cfg.inlier_band, band0 * shrink**it)
        diff = local - c
        dist = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        e = dist - radius
        inl = (np.abs(e) < band) & (dist > 0)
        if inl.sum() < cfg.min_inliers:
            return c, np.zeros(local.shape[0], dtype=bool)
        u = diff[inl] / dist[inl, None]
        # e(c + delta) ~= e - u . delta  ->  (U^T U) delta = U^T e
        try:
            delta = np.linalg.solve(u.T @ u, u.T @ e[inl])
        except np.linalg.LinAlgError:
            return c, np.zeros(local.shape[0], dtype=bool)
        c = c + delta
        if np.linalg.norm(delta) < 1e-6 and band <= cfg.inlier_band:
            break
    dist = np.linalg.norm(local - c, axis=1)
    return c, np.abs(dist - radius) < cfg.inlier_band


def _free_radius(p: np.ndarray) -> float:
    """Radius of the algebraic least-squares sphere |p|^2 = 2 c.p + k."""
    a = np.hstack([2.0 * p, np.ones((p.shape[0], 1))])
    b = (p * p).sum(axis=1)
    sol = np.linalg.lstsq(a, b, rcond=None)[0]
    r2 = sol[3] + sol[:3] @ sol[:3]
    return float(np.sqrt(r2)) if r2 > 0 else float("inf")


def _cap_shape(u: np.ndarray, half_angle: float) -> tuple[float, float]:
    """Coverage (occupied fraction of 4 equal-area rings x 8 sectors inside the cap) and
    roundness (ratio of the spreads across the cap's axis) of inlier directions u."""
    axis = u.mean(axis=0)
    norm = np.linalg.norm(axis)
    if norm < 1e-9:
        return 0.0, 0.0
    axis /= norm
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    cos_t = u @ axis
    x, y = u @ e1, u @ e2
    cos_min = np.cos(half_angle)
    inside = cos_t >= cos_min
    n_rings, n_sectors = 4, 8
    ring = np.minimum(((1.0 - cos_t[inside]) / (1.0 - cos_min) * n_rings).astype(int),
                      n_rings - 1)
    sector = (((np.arctan2(y[inside], x[inside]) + np.pi) / (2 * np.pi)) * n_sectors)
    sector = np.minimum(sector.astype(int), n_sectors - 1)
    occupied = np.unique(ring * n_sectors + sector).size
    coverage = occupied / (n_rings * n_sectors)
    spread = np.linalg.eigvalsh(np.cov(np.stack([x, y])))
    roundness = float(spread[0] / spread[1]) if spread[1] > 0 else 0.0
    return coverage, roundness


def _verify(points: np.ndarray, tree: cKDTree, cand: _Candidate, radius: float,
            cfg: SphereDetectionConfig) -> BallFit | None:
    reach = radius * (1.0 + max(cfg.initial_band_fraction, cfg.shell_width_fraction)) + 0.02
    near = tree.query_ball_point(cand.centre, reach)
    if len(near) < cfg.min_inliers:
        return None
    local = points[np.asarray(near)]
    c, inl = _refine_centre(local, cand.centre, radius, cfg)
    n_inl = int(inl.sum())
    if n_inl < cfg.min_inliers:
        return None
    diff = local - c
    dist = np.linalg.norm(diff, axis=1)
    rms = float(np.sqrt(np.mean((dist[inl] - radius) ** 2)))
    if rms > cfg.max_rms:
        return None
    r_free = _free_radius(local[inl])
    if abs(r_free - radius) > cfg.radius_tolerance * radius:
        return None
    interior = int((dist < radius - 3.0 * cfg.inlier_band).sum())
    if interior > cfg.max_interior_fraction * n_inl:
        return None
    in_shell = (dist > radius + 2.0 * cfg.inlier_band) & (
        dist < radius * (1.0 + cfg.shell_width_fraction))
    in_column = (local[:, 2] < c[2] - 0.5 * radius) & (
        np.linalg.norm(local[:, :2] - c[:2], axis=1) < cfg.stand_column_fraction * radius)
    if (in_shell & ~in_column).sum() > cfg.max_shell_fraction * n_inl:
        return None
    u = diff[inl] / dist[inl, None]
    coverage, roundness = _cap_shape(u, np.radians(cfg.cap_half_angle_deg))
    if coverage < cfg.min_coverage or roundness < cfg.min_roundness:
        return None
    score = n_inl * coverage * min(1.0, roundness / 0.8) * (1.0 - rms / cfg.max_rms * 0.5)
    return BallFit(centre=c, radius_fit=r_free, rms=rms, inliers=n_inl,
                   coverage=float(coverage), roundness=roundness, score=float(score),
                   centre_sigma=centre_standard_error(u, rms))


def centre_standard_error(directions: np.ndarray, rms: float) -> float:
    """Largest standard error of a known-radius sphere centre fitted to a cap: the
    Gauss-Newton covariance rms^2 (U^T U)^-1 of the unit directions U. A cap constrains
    the centre least across its axis, so that is usually the figure."""
    info = directions.T @ directions
    eig = np.linalg.eigvalsh(info)
    if eig[0] <= 1e-12:
        return float("inf")
    return float(rms / np.sqrt(eig[0]))


def detect_balls(
    points: np.ndarray, radius: float, config: SphereDetectionConfig, rng_seed: int = 0,
    workers: int = 1,
) -> list[BallFit]:
    """Balls of the known `radius` in `points`, best first (at most config.max_balls).
    `workers`: threads for the normals' k-NN query (the same result with any number)."""
    pts = as_points(points)
    if radius <= 0.0:
        raise ValueError(f"ball radius must be positive, got {radius}")
    if pts.shape[0] < config.min_inliers:
        return []
    tree = cKDTree(pts)
    rng = np.random.default_rng(rng_seed)
    voters = pts if pts.shape[0] <= config.max_vote_points else pts[
        np.sort(rng.choice(pts.shape[0], config.max_vote_points, replace=False))
    ]
    normals = local_surface(pts, config.normal_neighbours, tree=tree, query=voters,
                            workers=workers).normals
    votes = np.concatenate([voters + radius * normals, voters - radius * normals])
    cell = config.vote_cell_fraction * radius
    fits: list[BallFit] = []
    min_votes = max(5, round(config.min_votes * voters.shape[0] / pts.shape[0]))
    for cand in _vote_peaks(votes, cell, config, radius, min_votes):
        fit = _verify(pts, tree, cand, radius, config)
        if fit is None or any(np.linalg.norm(fit.centre - f.centre) < radius for f in fits):
            continue
        fits.append(fit)
    fits.sort(key=lambda f: -f.score)
    return fits[: config.max_balls]
