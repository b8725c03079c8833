"""What the verdict says about each registration path: two balls + the axis is no
fallback (no doubt unless its estimated error is over the limit); a platform fallback is
always a doubt, with the reason."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.reconstruction import Reconstruction
from pipeline.registration import RegistrationConfig, RegistrationResult
from station.config import StationConfig
from station.processing import _registration_checks
from tests.pipeline import registered_views as rv
from tests.pipeline import synthetic_views as sv

# On the worker that holds the registered_views cache (tests/conftest.py, docs/testing.md).
pytestmark = pytest.mark.xdist_group("registered_views")


def _registered(config: RegistrationConfig) -> RegistrationResult:
    # The hidden-ball scene of tests/pipeline/test_fallback_registration.py: registered
    # once per test process for each configuration (rv).
    tv = rv.two_views(33, true_transform=sv.true_180_transform(0.7, (0.002, 0.003)),
                      hidden_in_180=(1,))
    return rv.register(tv, config)


@pytest.fixture(scope="module")
def two_balls() -> RegistrationResult:
    return _registered(RegistrationConfig())


def _checks(reg: RegistrationResult, limit: float | None = None) -> list[str]:
    cfg = StationConfig()
    if limit is not None:
        cfg = dataclasses.replace(cfg, processing=dataclasses.replace(
            cfg.processing, max_registration_error_ok=limit))
    rec = Reconstruction({}, np.zeros((0, 3)), np.zeros((0, 3)), {"180": reg})
    return _registration_checks(rec, cfg)


def test_two_balls_and_the_axis_raise_no_doubt(two_balls: RegistrationResult) -> None:
    assert two_balls.path == "two balls + axis"
    assert _checks(two_balls) == []


def test_a_two_ball_error_over_the_limit_is_a_doubt(two_balls: RegistrationResult) -> None:
    checks = _checks(two_balls, limit=0.5 * two_balls.estimated_error)
    assert len(checks) == 1 and "two balls + axis has an estimated error" in checks[0]


def test_a_platform_fallback_is_a_doubt_with_its_reason() -> None:
    reg = _registered(RegistrationConfig(two_balls=False))
    assert reg.path == "fallback refined"
    (check,) = _checks(reg)
    assert "fell back to the platform" in check and "only 2 balls found in view 180" in check


def test_a_three_ball_error_over_the_limit_is_a_doubt() -> None:
    reg = rv.register(rv.two_views(33, true_transform=sv.true_180_transform(0.7, (0.002,
                                                                                 0.003))),
                      RegistrationConfig())
    assert reg.path == "balls" and len(reg.ball_pairs) == 3
    assert 0.0 < reg.estimated_error < 0.003  # a wide triangle: no doubt at the default
    assert _checks(reg) == []
    (check,) = _checks(reg, limit=0.5 * reg.estimated_error)
    assert "registration by 3 balls has an estimated error" in check
    assert "wide triangle" in check


def test_balls_in_a_line_refitted_about_the_axis_say_both_errors() -> None:
    """The refit's estimate decides the doubt, and the verdict's figure names the free
    fit's too (tests/pipeline/test_balls_about_axis.py: the scene)."""
    from station.processing import _registration_figure
    from tests.pipeline.test_balls_about_axis import IN_A_LINE

    reg = rv.register(rv.two_views(3, balls=IN_A_LINE), RegistrationConfig())
    assert reg.path == "balls + axis"
    assert reg.estimated_error < 0.003 < reg.balls_alone_error
    assert _checks(reg) == []
    (check,) = _checks(reg, limit=0.5 * reg.estimated_error)
    assert "registration by 3 balls + axis has an estimated error" in check
    rec = Reconstruction({}, np.zeros((0, 3)), np.zeros((0, 3)), {"180": reg})
    figure = _registration_figure(rec)
    assert "3 balls + axis: estimated error" in figure
    assert f"the balls alone {reg.balls_alone_error * 1000:.2f} mm" in figure
