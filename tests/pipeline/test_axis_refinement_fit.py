"""The fallback refinement's joint cylinder fit: its grouped finite-difference Jacobian
and the error bound it reports."""

from __future__ import annotations

import numpy as np
from scipy.optimize._numdiff import approx_derivative

from pipeline.axis_refinement import (
    AxisRefinementConfig,
    _Cylinder,
    _error_bound,
    _JointFit,
)
from pipeline.two_ball_registration import point_sigma

AXIS = np.array([0.0, 0.0])


def _half(centre: tuple[float, float], radius: float, facing: float, direction: np.ndarray,
          rng: np.random.Generator, n: int = 60) -> np.ndarray:
    """Points on the half of a cylinder facing the angle `facing` (radians), noisy."""
    d = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    phi = facing + rng.uniform(-1.2, 1.2, n)
    t = rng.uniform(0.0, 0.2, n)
    base = np.array([centre[0], centre[1], 0.1])
    pts = base + t[:, None] * d + radius * (np.cos(phi)[:, None] * e1
                                            + np.sin(phi)[:, None] * e2)
    return pts + rng.normal(0.0, 0.0005, pts.shape)


def _cylinders(rng: np.random.Generator) -> list[_Cylinder]:
    up = np.array([0.0, 0.0, 1.0])
    lean = np.array([0.3, 0.2, 1.0])
    out = []
    for centre, radius, d in (((0.0, 0.0), 0.03, up), ((0.7, 0.3), 0.011, up),
                              ((-0.5, 0.6), 0.01, lean)):
        out.append(_Cylinder(_half(centre, radius, -np.pi / 2, d, rng),
                             _half(centre, radius, np.pi / 2, d, rng), d / np.linalg.norm(d)))
    return out


def test_the_grouped_jacobian_is_scipys_two_point_one() -> None:
    rng = np.random.default_rng(3)
    cyl = _cylinders(rng)
    bias_dirs = np.zeros((len(cyl), 3))
    bias_dirs[1:, 1] = 1.0
    anchors = (np.array([[0.8, -0.2, 0.9]]), np.array([[0.801, -0.199, 0.9]]))
    fit = _JointFit(cyl, AXIS, anchors, True, AxisRefinementConfig(), bias_dirs)
    q = fit.initial(0.002, np.array([0.001, -0.002]))
    q = q + rng.normal(0.0, 1e-3, q.shape)  # away from any symmetric point
    ours = fit.jacobian(q)
    ref = approx_derivative(fit.residuals, q, method="2-point")
    assert ours.shape == ref.shape
    assert np.allclose(ours, ref, rtol=1e-4, atol=1e-5)  # steps of either sign
    # Every cylinder parameter column is zero outside its own cylinder's points.
    n_g = fit.n_global()
    ids = np.concatenate([fit.id_f, fit.id_m])
    col = n_g + 5 * 1 + 4  # radius of cylinder 1
    assert np.all(ours[:ids.size][ids != 1, col] == 0.0)
    assert np.all(ours[ids.size:, n_g:] == 0.0)  # the anchor rows


def test_the_error_bound_adds_the_along_view_error_to_the_farthest_points_sigmas() -> None:
    rng = np.random.default_rng(4)
    cyl = _cylinders(rng)
    cfg = AxisRefinementConfig()
    cov = np.diag([np.radians(0.02) ** 2, 0.0003 ** 2, 0.0002 ** 2])
    placed = np.array([[0.3, 0.0, 0.5], [0.0, -1.1, 1.0], [0.2, 0.4, 0.3]])
    bound = _error_bound(cov, placed, cyl, AXIS, cfg)
    expected = cfg.systematic_error + cfg.error_sigmas * point_sigma(cov, 1.1)
    assert bound == np.float64(expected)
    assert bound > point_sigma(cov, 1.1) + cfg.systematic_error  # more than one sigma
    # Without a cylinder near the axis the shift comes from thin ones: their depth bias
    # is in the bound too.
    no_trunk = _error_bound(cov, placed, cyl[1:], AXIS, cfg)
    assert no_trunk == np.float64(np.hypot(cfg.systematic_error, cfg.max_depth_bias)
                                  + cfg.error_sigmas * point_sigma(cov, 1.1))
    # Above the verdict's 3 mm limit by default: the refinement cannot promise that much.
    assert bound > 0.003
