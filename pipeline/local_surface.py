"""Per-point local surface from the PCA of k nearest neighbours: normal and curvature.

Curvature is the surface variation lambda_0 / (lambda_0 + lambda_1 + lambda_2) of the
neighbourhood covariance (Pauly et al. 2002): 0 on a plane, 1/3 for isotropic scatter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pipeline.registration_errors import InvalidPointsError, TooFewPointsError


def as_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """`points` as a float64 (N, 3) array; raises InvalidPointsError otherwise."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidPointsError(f"{name} must be an (N, 3) array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidPointsError(f"{name} holds NaN or infinite coordinates")
    return arr


@dataclass(frozen=True)
class LocalSurface:
    normals: np.ndarray  # (M, 3) unit, sign arbitrary unless oriented
    curvature: np.ndarray  # (M,) surface variation in [0, 1/3]


def local_surface(
    points: np.ndarray,
    k: int,
    tree: cKDTree | None = None,
    query: np.ndarray | None = None,
    workers: int = 1,
) -> LocalSurface:
    """Normals and curvature at `query` (default: every point) from k neighbours in
    `points` (tree: a cKDTree of `points`, built if not given). `workers` threads run the
    k-NN query (each query point's neighbours are its own: the same with any number)."""
    pts = as_points(points)
    if pts.shape[0] < 3:
        raise TooFewPointsError(f"local surface needs at least 3 points, got {pts.shape[0]}")
    k = int(min(max(k, 3), pts.shape[0]))
    tree = cKDTree(pts) if tree is None else tree
    q = pts if query is None else as_points(query, "query")
    _, idx = tree.query(q, k=k, workers=workers)
    nb = pts[idx]  # (M, k, 3)
    d = nb - nb.mean(axis=1, keepdims=True)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    cov = (np.einsum("mk,mk->m", x, x), np.einsum("mk,mk->m", y, y),
           np.einsum("mk,mk->m", z, z), np.einsum("mk,mk->m", x, y),
           np.einsum("mk,mk->m", x, z), np.einsum("mk,mk->m", y, z))
    normals, evals = smallest_eigenpairs(*(c / k for c in cov))
    total = evals.sum(axis=1)
    curv = np.where(total > 0.0, evals[:, 0] / np.where(total > 0.0, total, 1.0), 0.0)
    return LocalSurface(normals=normals, curvature=np.clip(curv, 0.0, 1.0))


def smallest_eigenpairs(
    axx: np.ndarray, ayy: np.ndarray, azz: np.ndarray,
    axy: np.ndarray, axz: np.ndarray, ayz: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Unit eigenvector of the smallest eigenvalue, and the ascending eigenvalues, of
    many symmetric 3x3 matrices given by their six entries (closed form, Smith 1961:
    several times faster than a batched numpy.linalg.eigh)."""
    q = (axx + ayy + azz) / 3.0
    p1 = axy**2 + axz**2 + ayz**2
    p2 = (axx - q) ** 2 + (ayy - q) ** 2 + (azz - q) ** 2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    ps = np.where(p > 0.0, p, 1.0)
    bxx, byy, bzz = (axx - q) / ps, (ayy - q) / ps, (azz - q) / ps
    bxy, bxz, byz = axy / ps, axz / ps, ayz / ps
    det_b = (bxx * (byy * bzz - byz * byz) - bxy * (bxy * bzz - byz * bxz)
             + bxz * (bxy * byz - byy * bxz))
    phi = np.arccos(np.clip(det_b / 2.0, -1.0, 1.0)) / 3.0
    l_max = q + 2.0 * p * np.cos(phi)
    l_min = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    l_mid = 3.0 * q - l_max - l_min
    # Rows of A - l_min I span the plane orthogonal to the eigenvector: cross two of them.
    r0 = np.stack([axx - l_min, axy, axz], axis=1)
    r1 = np.stack([axy, ayy - l_min, ayz], axis=1)
    r2 = np.stack([axz, ayz, azz - l_min], axis=1)
    cands = np.stack([np.cross(r0, r1), np.cross(r0, r2), np.cross(r1, r2)], axis=1)
    norms = np.linalg.norm(cands, axis=2)
    best = np.argmax(norms, axis=1)
    rows = np.arange(best.size)
    vec = cands[rows, best]
    n = norms[rows, best]
    vec = np.where(n[:, None] > 0.0, vec / np.where(n > 0.0, n, 1.0)[:, None],
                   np.array([0.0, 0.0, 1.0]))
    evals = np.stack([l_min, l_mid, l_max], axis=1)
    return vec, np.clip(evals, 0.0, None)


def orient_towards(points: np.ndarray, normals: np.ndarray, viewpoint: np.ndarray) -> np.ndarray:
    """Normals flipped so that each points toward `viewpoint` (the camera that saw it)."""
    flip = np.einsum("ij,ij->i", normals, np.asarray(viewpoint, dtype=float) - points) < 0.0
    out = normals.copy()
    out[flip] *= -1.0
    return out
