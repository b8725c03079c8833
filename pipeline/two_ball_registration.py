"""Registration from two balls common to both views plus the calibrated platform axis.

With a ball hidden in one view, three balls cannot be matched, but the platform's error
is a turn about the calibrated vertical axis plus a small horizontal offset: three
numbers. Two balls paired by where the commanded turn puts them give four horizontal
equations for them (2-D Procrustes about the axis), one to spare, and two vertical ones
the prior predicts (no vertical motion). The spare and the vertical equations are the
checks: the pair is used only when both agree within the balls' measured centre errors.
The statistical error of the result follows from those errors (Gauss-Newton covariance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.ball_registration import rotation_angle_between, transform_points

NO_PAIRS = (np.zeros((0, 3)), np.zeros((0, 3)))


@dataclass(frozen=True)
class TwoBallFit:
    transform: np.ndarray  # 4x4, source input frame into the target frame
    pairs: tuple[tuple[int, int], ...]  # (target index, source index)
    angle_correction_rad: float  # added to the commanded turn
    shift_xy: tuple[float, float]  # after the turn, metres
    residuals: np.ndarray  # per pair, horizontal distance after the fit, metres
    vertical_mismatch: np.ndarray  # per pair, target z - placed source z, metres
    estimated_error: float  # metres, a tree point at the view's RMS lever (1 sigma)
    consistent: bool
    reason: str  # what was checked, or why it is refused


def turn_about_axis(delta: float, shift: np.ndarray, axis_xy: np.ndarray) -> np.ndarray:
    """4x4: turn by delta about the vertical line through axis_xy, then shift (x, y)."""
    c, s = np.cos(delta), np.sin(delta)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:2, 3] = axis_xy - t[:2, :2] @ axis_xy + shift
    return t


def pair_by_platform(src: np.ndarray, dst: np.ndarray, nominal: np.ndarray, gate: float
                     ) -> tuple[tuple[int, int], ...]:
    """(target index, source index) of the balls the nominal turn puts within `gate` of
    each other, mutual nearest."""
    src = np.asarray(src, dtype=float).reshape(-1, 3)
    dst = np.asarray(dst, dtype=float).reshape(-1, 3)
    if src.shape[0] == 0 or dst.shape[0] == 0:
        return ()
    d = np.linalg.norm(transform_points(nominal, src)[:, None, :] - dst[None, :, :], axis=2)
    out = []
    for j in range(src.shape[0]):
        i = int(np.argmin(d[j]))
        if d[j, i] <= gate and int(np.argmin(d[:, i])) == j:
            out.append((i, j))
    return tuple(out)


def procrustes_about_axis(src_xy: np.ndarray, dst_xy: np.ndarray, axis_xy: np.ndarray
                          ) -> tuple[float, np.ndarray]:
    """(angle, shift) of the turn about the axis and the shift taking the (nominally
    placed) source points onto the target points in the horizontal plane."""
    a, b = src_xy - axis_xy, dst_xy - axis_xy
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    h = (a - ca).T @ (b - cb)
    delta = float(np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1]))
    c, s = np.cos(delta), np.sin(delta)
    return delta, cb - np.array([[c, -s], [s, c]]) @ ca


def _covariance(placed_xy: np.ndarray, delta: float, axis_xy: np.ndarray,
                variances: np.ndarray) -> np.ndarray:
    """Covariance of (angle, shift x, shift y) from the pairs' combined centre variances."""
    c, s = np.cos(delta), np.sin(delta)
    turned = (placed_xy - axis_xy) @ np.array([[c, -s], [s, c]]).T
    jac = np.zeros((2 * placed_xy.shape[0], 3))
    jac[0::2, 0], jac[1::2, 0] = -turned[:, 1], turned[:, 0]
    jac[0::2, 1] = 1.0
    jac[1::2, 2] = 1.0
    w = np.repeat(1.0 / variances, 2)
    try:
        return np.linalg.inv(jac.T @ (jac * w[:, None]))
    except np.linalg.LinAlgError:
        return np.full((3, 3), np.inf)


def rms_lever(points: np.ndarray, nominal: np.ndarray, axis_xy: np.ndarray | tuple[float, float]
              ) -> float:
    """RMS horizontal distance of the nominally placed points from the axis, metres: the
    lever a registration's angle error acts on."""
    if points.shape[0] == 0:
        return 0.0
    rel = transform_points(nominal, points)[:, :2] - np.asarray(axis_xy, dtype=float)
    return float(np.sqrt(np.mean(np.sum(rel**2, axis=1))))


def point_sigma(cov: np.ndarray, lever: float) -> float:
    """Standard error of a point `lever` from the axis given the covariance of (angle,
    shift x, shift y): the worst shift direction plus the angle's arc."""
    if not np.all(np.isfinite(cov)):
        return float("inf")
    shift_var = float(max(np.linalg.eigvalsh(cov[1:3, 1:3]).max(), 0.0))
    return float(np.sqrt(shift_var + max(float(cov[0, 0]), 0.0) * lever**2))


def fit_two_balls(
    src: np.ndarray, dst: np.ndarray, src_err: np.ndarray, dst_err: np.ndarray,
    pairs: tuple[tuple[int, int], ...], nominal: np.ndarray, axis_xy: tuple[float, float],
    gate_sigmas: float, max_angle_rad: float, max_offset: float, lever: float,
) -> TwoBallFit:
    """Turn about the axis and horizontal shift from two or more paired balls (source =
    the moving view's input frame, target = the reference), refined on top of `nominal`.

    Refused (consistent False) when the horizontal distance between two balls differs
    between the views, or a ball's vertical mismatch exceeds, `gate_sigmas` combined centre
    errors, or the result is farther from the
    commanded turn than max_angle_rad / max_offset (the ball matcher's prior limits).
    lever: RMS distance of the moving view's points from the axis (for the error)."""
    axis = np.asarray(axis_xy, dtype=float)
    tj = np.array([i for i, _ in pairs], dtype=np.int64)
    sj = np.array([j for _, j in pairs], dtype=np.int64)
    placed = transform_points(nominal, np.asarray(src, dtype=float).reshape(-1, 3)[sj])
    target = np.asarray(dst, dtype=float).reshape(-1, 3)[tj]
    var = np.square(np.asarray(src_err, dtype=float)[sj]) \
        + np.square(np.asarray(dst_err, dtype=float)[tj])
    if len(pairs) < 2:
        return TwoBallFit(nominal, pairs, 0.0, (0.0, 0.0), np.zeros(0), np.zeros(0),
                          float("nan"), False, f"{len(pairs)} ball(s) paired by the platform")
    delta, shift = procrustes_about_axis(placed[:, :2], target[:, :2], axis)
    turn = turn_about_axis(delta, shift, axis)
    transform = turn @ nominal
    moved = transform_points(turn, placed)
    res = np.linalg.norm(moved[:, :2] - target[:, :2], axis=1)
    dz = target[:, 2] - placed[:, 2]
    sigma = point_sigma(_covariance(placed[:, :2], delta, axis, var), lever)
    common = (transform, pairs, delta, (float(shift[0]), float(shift[1])), res, dz, sigma)
    limit = gate_sigmas * np.sqrt(var)
    # The spare equation: the horizontal distance between two balls, the same in both
    # views (its error: the four centres' errors, as in the ball matcher).
    iu = np.triu_indices(len(pairs), 1)
    spread = np.abs(_distances(placed[:, :2]) - _distances(target[:, :2]))[iu]
    spread_limit = gate_sigmas * np.sqrt((var[:, None] + var[None, :])[iu])
    checks = (f"distance between the balls agrees within {_mm(spread)} (limit "
              f"{_mm(spread_limit)}), vertical mismatch {_mm(np.abs(dz))} (limit {_mm(limit)})")
    if np.any(spread > spread_limit):
        return TwoBallFit(*common, False, "the balls disagree on the turn: " + checks)
    if np.any(np.abs(dz) > limit):
        return TwoBallFit(*common, False, "the balls moved vertically, which a turn about the "
                                          "calibrated axis cannot do: " + checks)
    beyond = beyond_platform_prior(transform, nominal, placed, moved, max_angle_rad,
                                   max_offset)
    if beyond:
        return TwoBallFit(*common, False, "the balls disagree with the platform's rotation "
                          + beyond)
    return TwoBallFit(*common, True, checks)


def beyond_platform_prior(transform: np.ndarray, nominal: np.ndarray, placed: np.ndarray,
                          moved: np.ndarray, max_angle_rad: float, max_offset: float) -> str:
    """"" when `transform` agrees with the commanded turn within the ball matcher's prior
    limits (rotation from `nominal`, and how far it moves the balls from where the nominal
    turn puts them: `placed` by nominal, `moved` by transform); else what it is, in words."""
    angle = rotation_angle_between(transform, nominal)
    offset = float(np.max(np.linalg.norm(moved - placed, axis=1)))
    if angle > max_angle_rad or offset > max_offset:
        return f"({np.degrees(angle):.2f} deg, {offset * 1000:.1f} mm from nominal)"
    return ""


def _distances(xy: np.ndarray) -> np.ndarray:
    return np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)


def _mm(values: np.ndarray) -> str:
    return "/".join(f"{v * 1000:.2f}" for v in np.atleast_1d(values)) + " mm"
