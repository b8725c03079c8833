"""Ball registration with the platform's tilt as a prior: for balls nearly in a line.

Three balls nearly in a line fix the rotation about their line only through their small
offsets from it (hard tree 490: the middle ball 18 cm off a 1.1 m line, 0.4 mm of centre
error, 3.3 mm at the tree's far points). The platform turns about its calibrated vertical
axis; it can tilt only by its bearing's wobble, which is small and is what a prior
states: `tilt_sigma` (radians, one sigma, about each horizontal axis). The fit is the
least-squares solution of the balls' centre equations (each pair weighted by its
combined centre variance) and the prior, linearised about a start that already turns
about the axis (one Gauss-Newton step: the corrections are milliradians, their square
micrometres). Its covariance, the inverse of the information of both, is what the
estimated error is computed from, so the prior's own uncertainty is in it.

The chi-square of the balls' residuals and the prior term is the check: a platform that
tilts by more than its prior allows (a ball risen by millimetres), or balls that are not
the same ones, fail it. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.ball_registration import rotation_from_vector, transform_points
from pipeline.ball_registration_error import small_motion_design


@dataclass(frozen=True)
class TiltPriorFit:
    transform: np.ndarray  # 4x4, moving view's input frame into the reference frame
    covariance: np.ndarray  # (6, 6) of the small motion (w, d), station frame
    tilt_rad: float  # the fitted tilt (horizontal part of w), radians
    chi2: float  # balls' weighted residuals plus the prior term
    dof: int  # 3 per pair less the 4 free parameters (turn and shift)
    residuals: np.ndarray  # per pair, metres, after the fit
    consistent: bool
    reason: str


def fit_with_tilt_prior(src: np.ndarray, dst: np.ndarray, variances: np.ndarray,
                        start: np.ndarray, tilt_sigma: float, gate_sigmas: float,
                        tilt_gate_sigmas: float) -> TiltPriorFit:
    """Paired centres `src` (moving view) and `dst` (reference), per-pair combined
    variances (m^2), a `start` transform that turns about the vertical axis; the tilt's
    prior standard deviation in radians. Refused (consistent False) when the chi-square
    exceeds its degrees of freedom by more than `gate_sigmas` standard deviations, or the
    fitted tilt exceeds `tilt_gate_sigmas` prior sigmas (the balls pull the view over by
    more than the platform wobbles: a tilt about their own line, which they cannot see,
    is then likely too)."""
    src = np.asarray(src, dtype=float).reshape(-1, 3)
    dst = np.asarray(dst, dtype=float).reshape(-1, 3)
    var = np.asarray(variances, dtype=float).reshape(-1)
    placed = transform_points(start, src)
    a = small_motion_design(placed).reshape(-1, 6)  # rows: x, y, z of each pair
    weight = np.repeat(1.0 / var, 3)
    info = a.T @ (a * weight[:, None])
    prior = np.zeros(6)
    prior[:2] = 1.0 / tilt_sigma**2  # w_x, w_y: the tilt; the turn and the shift are free
    info += np.diag(prior)
    residual = (dst - placed).reshape(-1)
    try:
        cov = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        return TiltPriorFit(start, np.full((6, 6), np.inf), 0.0, float("inf"), 0,
                            np.zeros(len(src)), False, "the balls and the prior fix no pose")
    x = cov @ (a.T @ (weight * residual))
    step = np.eye(4)
    step[:3, :3] = rotation_from_vector(x[:3])
    step[:3, 3] = x[3:]
    transform = step @ start
    after = dst - transform_points(transform, src)
    chi2 = float(np.sum(np.sum(after**2, axis=1) / var) + np.sum(prior * x**2))
    dof = 3 * len(src) - 4
    per_pair = np.linalg.norm(after, axis=1)
    tilt = float(np.hypot(x[0], x[1]))
    limit = dof + gate_sigmas * np.sqrt(2.0 * dof)
    what = (f"chi-square {chi2:.1f} for {dof} degrees of freedom (limit {limit:.1f}), "
            f"tilt {np.degrees(tilt):.3f} deg against its prior "
            f"{np.degrees(tilt_sigma):.3f} deg")
    if chi2 > limit or tilt > tilt_gate_sigmas * tilt_sigma:
        return TiltPriorFit(transform, cov, tilt, chi2, dof, per_pair, False,
                            "the balls disagree with a turn about the calibrated axis: " + what
                            + f" (limit {np.degrees(tilt_gate_sigmas * tilt_sigma):.3f} deg)")
    return TiltPriorFit(transform, cov, tilt, chi2, dof, per_pair, True, what)
