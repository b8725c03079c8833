"""How accurate a ball registration is, from the balls' centre errors and where the
balls stand: the statistical error of the tree's points (1 sigma).

With three balls the Kabsch residual only says how well the two triangles agree: three
pairs fix six parameters with three to spare, and a triangle's misfit can be tiny while
its rotation about a poorly spanned direction is not. Balls nearly in a line leave the
rotation about that line to the balls' small offsets from it (hard tree 490: balls 0.33,
0.84 and 1.10 m apart, misfit 0.16 mm, the view's worst point 3.3 mm off). The error is
propagated to first order: each placed centre moves with the transform's small rotation
w and shift d as w x p + d; the Kabsch estimate's covariance is the least-squares
sandwich over the pairs' centre variances (both views'); a point's error is the largest
axis of its covariance. Pure.
"""

from __future__ import annotations

import numpy as np

from pipeline.ball_registration import transform_points

MAX_POINTS = 2000  # a fixed stride over the view's points: the RMS settles well before
SINGULAR = 1e12  # condition number past which the balls fix no rotation (collinear)


def small_motion_design(points: np.ndarray) -> np.ndarray:
    """(N, 3, 6): d(point)/d(w, d) of the small motion w x p + d at each point."""
    n = len(points)
    a = np.zeros((n, 3, 6))
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    # w x p = -[p]x w
    a[:, 0, 1], a[:, 0, 2] = z, -y
    a[:, 1, 0], a[:, 1, 2] = -z, x
    a[:, 2, 0], a[:, 2, 1] = y, -x
    a[:, :, 3:] = np.eye(3)
    return a


def pose_covariance(placed: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """(6, 6) covariance of (w, d) of an unweighted Kabsch fit to centres `placed`
    (station frame, the moving view's centres as registered) whose pair errors have
    `variances` (m^2, per pair, isotropic); inf where the balls do not fix the pose."""
    a = small_motion_design(np.asarray(placed, dtype=float).reshape(-1, 3))
    normal = np.einsum("nij,nik->jk", a, a)
    if np.linalg.cond(normal) > SINGULAR:
        return np.full((6, 6), np.inf)
    inv = np.linalg.inv(normal)
    meat = np.einsum("n,nij,nik->jk", np.asarray(variances, dtype=float), a, a)
    return inv @ meat @ inv


def point_error(points: np.ndarray, cov: np.ndarray) -> float:
    """RMS over `points` (station frame) of each point's largest 1-sigma error, m."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if not len(pts) or not np.all(np.isfinite(cov)):
        return float("inf") if len(pts) else float("nan")
    pts = pts[:: max(1, len(pts) // MAX_POINTS)]
    b = small_motion_design(pts)
    per_point = np.einsum("nij,jk,nlk->nil", b, cov, b)
    largest = np.linalg.eigvalsh(per_point)[:, -1]
    return float(np.sqrt(np.mean(np.maximum(largest, 0.0))))


def ball_registration_error(transform: np.ndarray, src_centres: np.ndarray,
                            src_errors: np.ndarray, dst_errors: np.ndarray,
                            moving_points: np.ndarray) -> float:
    """Estimated 1-sigma error (m, RMS over the moving view's points) of the ball
    registration `transform` (moving view -> station) from its paired centres in the
    moving view (`src_centres`) and both views' centre standard errors per pair."""
    t = np.asarray(transform, dtype=float)
    variances = np.asarray(src_errors, float) ** 2 + np.asarray(dst_errors, float) ** 2
    moved = transform_points(t, np.asarray(moving_points, dtype=float).reshape(-1, 3))
    return point_error(moved, pose_covariance(transform_points(t, src_centres), variances))
