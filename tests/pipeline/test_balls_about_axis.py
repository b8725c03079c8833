"""Three balls nearly in a line: the free fit leaves the rotation about their line to
millimetres (hard trees 490, 700: 3.3 and 3.7 mm off), so the match is refitted as a turn
about the calibrated axis with the platform's tilt as a prior (pipeline.ball_tilt_prior),
used when the balls agree with it; a platform that tilts by more than the prior allows is
refused by the chi-square check and keeps the free fit."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.ball_registration import transform_points
from pipeline.ball_registration_error import point_error
from pipeline.ball_tilt_prior import fit_with_tilt_prior, rotation_from_vector
from pipeline.registration import RegistrationConfig, RegistrationResult
from tests.pipeline import synthetic_views as sv
from tests.pipeline.test_registration import _cleaned, _register

# 1.9 m from end to end, the middle ball 2 cm off the line through the others
IN_A_LINE = np.array([[0.9, 0.35, 0.7], [0.15, 0.62, 0.85], [-0.85, 0.98, 1.0]])


@pytest.fixture(scope="module")
def in_a_line() -> sv.TwoViews:
    return sv.two_views(3, balls=IN_A_LINE)


def _error(tv: sv.TwoViews, res: RegistrationResult) -> float:
    tree = tv.view180[tv.labels180 == sv.TREE]
    return float(sv.displacement(res.transform, tv.true_transform, tree).max())


def test_balls_in_a_line_are_registered_as_a_turn_about_the_axis(
        in_a_line: sv.TwoViews) -> None:
    free = _register(*_cleaned(in_a_line), config=RegistrationConfig(axis_fit_above_error=0.0))
    res = _register(*_cleaned(in_a_line))
    assert free.method == "balls" and free.axis_fit is None
    assert free.estimated_error > 0.0015 and _error(in_a_line, free) > 0.0015
    assert res.method == "balls+axis" and res.path == "balls + axis"
    assert res.axis_fit is not None and res.axis_fit.consistent
    assert res.balls_alone_error == pytest.approx(free.estimated_error)
    assert res.estimated_error < 0.001 < res.balls_alone_error
    assert _error(in_a_line, res) < 0.0005
    assert any("refitted as a turn about the calibrated axis" in n for n in res.notes)
    record = json.loads(json.dumps(res.as_record()))
    assert record["path"] == "balls + axis" and record["balls_axis_fit"]["used"] is True
    assert record["estimated_error_m"] == pytest.approx(res.axis_fit_error)
    assert record["balls_axis_fit"]["estimated_error_m"] == pytest.approx(res.axis_fit_error)
    assert record["balls_axis_fit"]["balls_alone_estimated_error_m"] == pytest.approx(
        free.estimated_error)


def test_a_tilting_platform_is_refused_and_keeps_the_free_fit() -> None:
    tilt = np.eye(4)
    c, s = np.cos(np.radians(0.4)), np.sin(np.radians(0.4))
    tilt[1:3, 1:3] = [[c, -s], [s, c]]  # 0.4 deg about x: balls 0.35-0.98 m out rise 2-7 mm
    tv = sv.two_views(3, balls=IN_A_LINE, true_transform=tilt @ sv.true_180_transform())
    res = _register(*_cleaned(tv))
    assert res.method == "balls" and res.axis_fit is not None
    assert not res.axis_fit.consistent
    assert any("turn about the calibrated axis not used: the balls disagree with a turn" in n
               for n in res.notes)
    assert res.estimated_error == pytest.approx(res.balls_alone_error)


def test_a_wide_triangle_is_left_to_the_free_fit() -> None:
    tv = sv.two_views(21)
    res = _register(*_cleaned(tv))
    assert res.method.startswith("balls") and res.axis_fit is None
    assert res.estimated_error < 0.0015
    assert res.as_record()["balls_axis_fit"] is None
    assert np.isnan(res.balls_alone_error)



def _tilted(sigma: float, rng: np.random.Generator) -> np.ndarray:
    """The true platform motion: the turn and offset of sv.true_180_transform, tilted
    about a horizontal axis through the origin by a draw from the prior."""
    w = np.zeros(3)
    w[:2] = rng.normal(0.0, sigma, 2)
    t = np.eye(4)
    t[:3, :3] = rotation_from_vector(w)
    return t @ sv.true_180_transform()


def test_the_estimated_error_matches_the_spread_when_the_tilt_is_the_priors() -> None:
    """Balls in a line, 0.3 mm centre noise per view, the platform tilted by a draw from
    the 0.03 deg prior in every trial: the estimate (from the fit's covariance) must be the
    RMS true error of the tree's points within 30 %; with the prior's tilt left out of the
    truth, the estimate must not be below the spread."""
    rng = np.random.default_rng(7)
    sigma, noise = np.radians(0.03), 0.0003
    tree = np.column_stack([rng.normal(0, 0.3, 400), rng.normal(0, 0.3, 400),
                            rng.uniform(0.3, 2.2, 400)])
    start = sv.true_180_transform(angle_error_deg=0.0, axis_offset=(0.0, 0.0))
    var = np.full(3, 2 * noise**2)
    for tilt_sigma, low, high in ((sigma, 0.7, 1.3), (1e-9, 1.0, 50.0)):
        errors, estimates = [], []
        for _ in range(300):
            true = _tilted(tilt_sigma, rng)
            src = transform_points(np.linalg.inv(true), IN_A_LINE) + rng.normal(0, noise, (3, 3))
            dst = IN_A_LINE + rng.normal(0, noise, (3, 3))
            fit = fit_with_tilt_prior(src, dst, var, start, sigma, 5.0, 1e9)
            moving = transform_points(np.linalg.inv(true), tree)
            moved = transform_points(fit.transform, moving) - transform_points(true, moving)
            errors.append(np.mean(np.sum(moved**2, axis=1)))
            estimates.append(point_error(tree, fit.covariance))
        spread = float(np.sqrt(np.mean(errors)))
        assert low * spread <= float(np.median(estimates)) <= high * spread, (
            tilt_sigma, spread, np.median(estimates))


def test_a_tilt_beyond_the_prior_is_refused_even_where_the_balls_agree() -> None:
    """Exact centres, tilted 0.2 deg about y (across the balls' line, which they see): the
    residuals fit, but the tilt is over three 0.03 deg sigmas; a 0.1 deg prior takes it."""
    start = sv.true_180_transform(angle_error_deg=0.0, axis_offset=(0.0, 0.0))
    w = np.array([0.0, np.radians(0.2), 0.0])
    true = np.eye(4)
    true[:3, :3] = rotation_from_vector(w)
    true = true @ start
    src = transform_points(np.linalg.inv(true), IN_A_LINE)
    fit = fit_with_tilt_prior(src, IN_A_LINE, np.full(3, 1.8e-7), start, np.radians(0.03),
                              5.0, 3.0)
    assert not fit.consistent and "tilt" in fit.reason
    ok = fit_with_tilt_prior(src, IN_A_LINE, np.full(3, 1.8e-7), start, np.radians(0.1),
                             5.0, 3.0)
    assert ok.consistent, ok.reason
