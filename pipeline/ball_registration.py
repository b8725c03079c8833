"""Coarse registration from the target balls (paper section 3.2): find which ball of one
view is which ball of the other, then the rigid transform by SVD (Kabsch).

Every injective correspondence of at least three balls is tried. One is consistent when
its side lengths and its Kabsch residuals agree within the balls' measured centre errors
(from the sphere fits, sub-millimetre), and it must also agree with a prior: for the
station, the platform's commanded rotation about the calibrated axis. A near-isosceles or
even equilateral triangle is therefore not ambiguous: the other vertex orders are turns
of 120 or 180 degrees away from the commanded one. The largest consistent correspondence
wins (a fourth ball is used), then the lowest cost.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import combinations, permutations

import numpy as np

from geometry.station_pose import rotation_about_vertical_axis
from pipeline.ball_registration_config import BallMatchConfig  # re-exported: light module

MIN_BALLS = 3


@dataclass(frozen=True)
class BallMatch:
    pairs: tuple[tuple[int, int], ...]  # (source index, destination index), 3 or more
    transform: np.ndarray  # 4x4 Kabsch fit, source into destination
    residuals: np.ndarray  # per pair, metres
    chi2: float  # sum of squared residuals over their combined variances
    prior_cost: float  # from the prior (0: agrees perfectly)
    considered: int  # correspondences that passed the side-length test

    @property
    def cost(self) -> float:
        return self.chi2 + self.prior_cost


@dataclass(frozen=True)
class MatchOutcome:
    match: BallMatch | None
    reason: str  # why there is no match ("" when there is one)


# A prior judges a candidate transform (4x4) given the paired source and destination
# centres: None when it disagrees, else a cost in squared standard deviations.
Prior = Callable[[np.ndarray, np.ndarray, np.ndarray], float | None]


def centre_errors(sigmas: Sequence[float], n: int, cfg: BallMatchConfig) -> np.ndarray:
    """Per-ball centre standard errors: the fit's own, never below the floor."""
    s = np.asarray(list(sigmas) if len(sigmas) else [0.0] * n, dtype=float)
    s = np.where(np.isfinite(s), s, 1.0)
    return np.maximum(s, cfg.centre_error_floor)


def _distances(c: np.ndarray) -> np.ndarray:
    return np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2)


def match_balls(
    src: np.ndarray, dst: np.ndarray, src_err: np.ndarray, dst_err: np.ndarray,
    cfg: BallMatchConfig, prior: Prior,
) -> MatchOutcome:
    """The ball correspondence of two views (each with 3 or more centres, metres).

    src_err, dst_err: per-ball centre standard errors (`centre_errors`). Consistent
    correspondences are the injective pairings of k >= 3 balls whose pairwise distances
    and Kabsch residuals lie within `gate_sigmas` of the combined errors, and whose chi2
    stays within `gate_sigmas` standard deviations of its 3k - 6 degrees of freedom
    (one ball off in a set of four); among those the
    prior accepts, the largest k wins, then the lowest chi2 + prior cost. When a
    different correspondence of the same size is accepted within 3 sigma of the best
    one, the balls cannot tell them apart: no match."""
    src = np.asarray(src, dtype=float).reshape(-1, 3)
    dst = np.asarray(dst, dtype=float).reshape(-1, 3)
    ns, nd = src.shape[0], dst.shape[0]
    if min(ns, nd) < MIN_BALLS:
        return MatchOutcome(None, f"fewer than {MIN_BALLS} balls")
    var_s, var_d = np.square(src_err), np.square(dst_err)
    ds, dd = _distances(src), _distances(dst)
    g2 = cfg.gate_sigmas**2
    considered, rejected_by_prior = 0, 0
    for k in range(min(ns, nd), MIN_BALLS - 1, -1):
        accepted: list[BallMatch] = []
        for s_idx in combinations(range(ns), k):
            si = np.array(s_idx)
            iu = np.triu_indices(k, 1)
            for d_idx in permutations(range(nd), k):
                di = np.array(d_idx)
                diff = ds[si[:, None], si[None, :]][iu] - dd[di[:, None], di[None, :]][iu]
                # Variance of a distance difference: the four centres' errors add up.
                vs = var_s[si][:, None] + var_s[si][None, :]
                vd = var_d[di][:, None] + var_d[di][None, :]
                if np.any(diff**2 > g2 * (vs + vd)[iu]):
                    continue
                considered += 1
                t = kabsch(src[si], dst[di])
                res = ball_residuals(t, src[si], dst[di])
                var = var_s[si] + var_d[di]
                chi2 = float(np.sum(res**2 / var))
                dof = 3 * k - 6  # a rigid fit takes 6 of the 3k coordinates
                if np.any(res**2 > g2 * var) or chi2 > dof + cfg.gate_sigmas * np.sqrt(2 * dof):
                    continue
                pc = prior(t, src[si], dst[di])
                if pc is None:
                    rejected_by_prior += 1
                    continue
                accepted.append(BallMatch(tuple(zip(s_idx, d_idx, strict=True)), t, res,
                                          chi2, float(pc), 0))
        if accepted:
            accepted.sort(key=lambda m: m.cost)
            best = accepted[0]
            rival = next((m for m in accepted[1:] if _conflicts(m.pairs, best.pairs)
                          and m.cost < best.cost + 9.0), None)
            if rival is not None:
                return MatchOutcome(None, "two ball correspondences agree with the platform's "
                                          "rotation equally well")
            return MatchOutcome(BallMatch(best.pairs, best.transform, best.residuals,
                                          best.chi2, best.prior_cost, considered), "")
    if considered == 0:
        return MatchOutcome(None, "no correspondence of 3 balls has side lengths that agree "
                                  "within the measured ball-centre error")
    if rejected_by_prior:
        return MatchOutcome(None, f"no ball correspondence agrees with the platform's rotation "
                                  f"({rejected_by_prior} consistent ones disagree)")
    return MatchOutcome(None, "no ball correspondence fits within the measured ball-centre "
                              "error")


def _conflicts(a: tuple[tuple[int, int], ...], b: tuple[tuple[int, int], ...]) -> bool:
    """True when the two correspondences pair some ball with two different partners."""
    fa, fb = dict(a), dict(b)
    ra, rb = {d: s for s, d in a}, {d: s for s, d in b}
    return (any(fa[k] != fb[k] for k in fa.keys() & fb.keys())
            or any(ra[k] != rb[k] for k in ra.keys() & rb.keys()))


def platform_prior(nominal: np.ndarray, max_angle_rad: float, max_offset: float) -> Prior:
    """Agreement with the platform's commanded turn about the calibrated axis (`nominal`,
    4x4): the rotation within max_angle_rad of it and no ball moved farther than
    max_offset from where it puts the ball; cost (angle / (max_angle / 3))^2, so the
    limit is a 3-sigma gate."""

    def prior(t: np.ndarray, src: np.ndarray, _dst: np.ndarray) -> float | None:
        angle = rotation_angle_between(t, nominal)
        offset = float(np.max(np.linalg.norm(transform_points(t, src)
                                             - transform_points(nominal, src), axis=1)))
        if angle > max_angle_rad or offset > max_offset:
            return None
        return 0.0 if max_angle_rad == 0.0 else float((3.0 * angle / max_angle_rad) ** 2)

    return prior


def leave_one_out_errors(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Per pair: refit Kabsch without it, the distance at the left-out centre (metres).
    The honest accuracy figure of a ball registration; needs 4 or more pairs (empty
    otherwise: with 3, the residual only measures how well the triangles agree)."""
    src = np.asarray(src, dtype=float).reshape(-1, 3)
    dst = np.asarray(dst, dtype=float).reshape(-1, 3)
    n = src.shape[0]
    if n < MIN_BALLS + 1:
        return np.zeros(0)
    out = np.empty(n)
    for i in range(n):
        keep = np.arange(n) != i
        t = kabsch(src[keep], dst[keep])
        out[i] = float(np.linalg.norm(transform_points(t, src[i:i + 1])[0] - dst[i]))
    return out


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


def rotation_from_vector(w: np.ndarray) -> np.ndarray:
    """Rodrigues: the 3x3 rotation by |w| radians about w."""
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3)
    k = w / theta
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(theta) * kx + (1.0 - np.cos(theta)) * kx @ kx
