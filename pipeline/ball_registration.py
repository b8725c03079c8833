"""Coarse registration from the target balls (paper section 3.2): match the ball
triangles of two views by side lengths, then the rigid transform by SVD (Kabsch).

A scalene triangle has exactly one vertex correspondence that preserves its side
lengths; an isosceles or equilateral one has two or six, which cannot be told apart
from the balls alone, so such matches are rejected as ambiguous.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations, permutations

import numpy as np

from geometry.station_pose import rotation_about_vertical_axis


@dataclass(frozen=True)
class TriangleMatch:
    src: tuple[int, int, int]  # indices into the source centres
    dst: tuple[int, int, int]  # matching indices into the destination centres
    side_error: float  # largest side-length difference, metres
    runner_up_error: float  # same for the best conflicting correspondence (inf if none)


def _sides(tri: np.ndarray) -> np.ndarray:
    """Lengths of the sides opposite vertices 0, 1, 2."""
    return np.linalg.norm(tri[[1, 2, 0]] - tri[[2, 0, 1]], axis=1)


def rank_triangle_matches(src: np.ndarray, dst: np.ndarray) -> list[TriangleMatch]:
    """Every (source triple, destination triple, vertex order), best side agreement
    first; runner_up_error is left infinite here."""
    src = np.asarray(src, dtype=float).reshape(-1, 3)
    dst = np.asarray(dst, dtype=float).reshape(-1, 3)
    out: list[TriangleMatch] = []
    for s in combinations(range(src.shape[0]), 3):
        s_sides = _sides(src[list(s)])
        for d in combinations(range(dst.shape[0]), 3):
            for perm in permutations(d):
                err = float(np.max(np.abs(s_sides - _sides(dst[list(perm)]))))
                out.append(TriangleMatch(s, perm, err, float("inf")))
    out.sort(key=lambda m: m.side_error)
    return out


def _conflicts(a: TriangleMatch, b: TriangleMatch) -> bool:
    """True when the two matches pair some ball with two different partners."""
    pa = dict(zip(a.src, a.dst, strict=True))
    pb = dict(zip(b.src, b.dst, strict=True))
    if any(pa[k] != pb[k] for k in pa.keys() & pb.keys()):
        return True
    ia = {v: k for k, v in pa.items()}
    ib = {v: k for k, v in pb.items()}
    return any(ia[k] != ib[k] for k in ia.keys() & ib.keys())


def match_ball_triangles(
    src_centres: np.ndarray, dst_centres: np.ndarray, tol: float = 0.01,
    ambiguity_gap: float = 0.02,
) -> TriangleMatch | None:
    """The vertex correspondence of two ball triangles (3 or more centres per view).

    None when no match has all side errors within `tol`, or when a conflicting
    correspondence comes within `ambiguity_gap` of the best one (isosceles or
    equilateral triangles)."""
    ranked = rank_triangle_matches(src_centres, dst_centres)
    if not ranked or ranked[0].side_error > tol:
        return None
    best = ranked[0]
    runner = next((m for m in ranked[1:] if _conflicts(best, m)), None)
    runner_err = float("inf") if runner is None else runner.side_error
    if runner_err < best.side_error + ambiguity_gap:
        return None
    return TriangleMatch(best.src, best.dst, best.side_error, runner_err)


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """4x4 rigid transform T minimising sum |T src_i - dst_i|^2 (no reflection)."""
    src = np.asarray(src, dtype=float).reshape(-1, 3)
    dst = np.asarray(dst, dtype=float).reshape(-1, 3)
    if src.shape != dst.shape or src.shape[0] < 3:
        raise ValueError(f"kabsch needs two equal (N>=3, 3) arrays, got {src.shape}, {dst.shape}")
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    h = (src - cs).T @ (dst - cd)
    u, _, vt = np.linalg.svd(h)
    sign = 1.0 if np.linalg.det(vt.T @ u.T) >= 0.0 else -1.0  # reflection guard
    rot = vt.T @ np.diag([1.0, 1.0, sign]) @ u.T
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = cd - rot @ cs
    return t


def transform_points(t: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return np.asarray(pts, dtype=float) @ t[:3, :3].T + t[:3, 3]


def ball_residuals(t: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Per-ball distance |T src_i - dst_i|, metres."""
    return np.linalg.norm(transform_points(t, src) - np.asarray(dst, dtype=float), axis=1)


def platform_transform(angle_rad: float, axis_xy: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """The nominal platform rotation about the calibrated vertical axis (the fallback)."""
    return rotation_about_vertical_axis(angle_rad, axis_xy)


def rotation_angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (radians) of the rotation taking the rotation part of b onto that of a."""
    r = a[:3, :3] @ b[:3, :3].T
    return float(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))
