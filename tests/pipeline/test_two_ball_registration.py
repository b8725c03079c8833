"""Two balls + the calibrated axis: the turn and offset, the checks that refuse a pair
that disagrees, and the estimated error against the spread over seeded noise."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.ball_registration import platform_transform, transform_points
from pipeline.two_ball_registration import (
    fit_two_balls,
    pair_by_platform,
    procrustes_about_axis,
    turn_about_axis,
)

AXIS = (0.004, -0.003)
BALLS0 = np.array([[0.9, 0.1, 0.85], [-0.3, 0.85, 0.95]])  # view 0 (station frame)
ERR = np.full(2, 0.0003)


def _true(angle_deg: float, shift: tuple[float, float]) -> np.ndarray:
    """True view-180 transform: the commanded half turn, then an error turn + shift."""
    nominal = platform_transform(np.pi, AXIS)
    return turn_about_axis(np.radians(angle_deg), np.array(shift), np.array(AXIS)) @ nominal


def _view180(true: np.ndarray, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return transform_points(np.linalg.inv(true), BALLS0) + rng.normal(0, noise, (2, 3))


def _fit(src: np.ndarray, dst: np.ndarray = BALLS0, pairs: tuple = ((0, 0), (1, 1)),
         lever: float = 0.6) -> object:
    return fit_two_balls(src, dst, ERR, ERR, pairs, platform_transform(np.pi, AXIS), AXIS,
                         5.0, np.radians(3.0), 0.05, lever)


def test_procrustes_about_the_axis_recovers_turn_and_shift() -> None:
    rng = np.random.default_rng(1)
    a = rng.uniform(-1, 1, (5, 2))
    t = turn_about_axis(0.01, np.array([0.003, -0.002]), np.array(AXIS))
    b = a @ t[:2, :2].T + t[:2, 3]
    delta, shift = procrustes_about_axis(a, b, np.array(AXIS))
    assert delta == pytest.approx(0.01, abs=1e-12)
    assert shift == pytest.approx([0.003, -0.002], abs=1e-12)


def test_two_exact_balls_give_the_true_transform() -> None:
    true = _true(0.4, (0.003, -0.005))
    fit = _fit(_view180(true))
    assert fit.consistent, fit.reason
    assert np.degrees(fit.angle_correction_rad) == pytest.approx(0.4, abs=1e-9)
    assert np.allclose(fit.transform, true, atol=1e-9)
    assert np.all(fit.residuals < 1e-9) and np.all(np.abs(fit.vertical_mismatch) < 1e-9)


def test_the_estimated_error_matches_the_spread_over_noise() -> None:
    """0.3 mm centre noise per view (the centre-error floor): the fit's one-sigma error at
    the lever must be the spread of the true error there, within 30 %."""
    true = _true(-0.3, (0.002, 0.004))
    probe = np.array([[0.0, 0.6, 1.0]])  # a tree point 0.6 m from the axis
    errors, estimated = [], []
    for seed in range(300):
        rng = np.random.default_rng(seed)
        src = _view180(true, 0.0003 / np.sqrt(3), seed)
        dst = BALLS0 + rng.normal(0, 0.0003 / np.sqrt(3), (2, 3))
        fit = _fit(src, dst, lever=0.6)
        assert fit.consistent, fit.reason
        p = transform_points(np.linalg.inv(true), probe)
        errors.append(np.linalg.norm(transform_points(fit.transform, p) - probe))
        estimated.append(fit.estimated_error)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert np.ptp(estimated) < 0.01 * estimated[0]  # from the configured errors, not the fit
    # The estimate takes the worst shift direction: an upper bound, not far above.
    assert rms <= estimated[0] <= 1.6 * rms


def test_a_vertical_motion_refuses_the_pair() -> None:
    """A tilted platform moves the balls vertically; a turn about the axis cannot."""
    src = _view180(_true(0.3, (0.002, 0.0)))
    src[1, 2] += 0.004
    fit = _fit(src)
    assert not fit.consistent and "vertically" in fit.reason


def test_two_balls_that_disagree_on_the_turn_are_refused() -> None:
    src = _view180(_true(0.3, (0.002, 0.0)))
    src[1, 0] += 0.005  # one of them is not the ball the other view saw there
    fit = _fit(src)
    assert not fit.consistent and "disagree on the turn" in fit.reason


def test_a_turn_beyond_the_prior_is_refused() -> None:
    fit = _fit(_view180(_true(4.0, (0.0, 0.0))))
    assert not fit.consistent and "platform's rotation" in fit.reason


def test_balls_pair_by_where_the_commanded_turn_puts_them() -> None:
    true = _true(0.3, (0.003, 0.002))
    src = np.vstack([_view180(true)[::-1], [[0.0, -0.9, 0.9]]])  # reordered, one extra
    nominal = platform_transform(np.pi, AXIS)
    assert sorted(pair_by_platform(src, BALLS0, nominal, 0.04)) == [(0, 1), (1, 0)]
    assert pair_by_platform(src, BALLS0, nominal, 0.001) == ()
    assert pair_by_platform(np.zeros((0, 3)), BALLS0, nominal, 0.04) == ()
