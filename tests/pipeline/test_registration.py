"""Two-view registration end to end on synthetic scans with a known platform error
(180 deg + 0.4 deg about an axis 4 mm off the station axis)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.axis_refinement import AxisRefinementConfig
from pipeline.ball_registration import platform_transform
from pipeline.cleaning import CleaningConfig, clean_view
from pipeline.fine_registration import FineRegistrationConfig
from pipeline.registration import RegistrationConfig, RegistrationResult, register_two_views
from tests.pipeline import synthetic_views as sv


def _cleaned(tv: sv.TwoViews) -> tuple[np.ndarray, np.ndarray]:
    c0 = clean_view(tv.view0, None, CleaningConfig(), seed=0)
    c180 = clean_view(tv.view180, None, CleaningConfig(), seed=0)
    return tv.view0[c0.kept_indices], tv.view180[c180.kept_indices]


def _register(p0: np.ndarray, p180: np.ndarray, seed: int = 0,
              config: RegistrationConfig | None = None) -> RegistrationResult:
    return register_two_views(p0, p180, sv.BALL_RADIUS, np.pi, config or RegistrationConfig(),
                              seed, camera_position=tuple(sv.CAMERA0))


@pytest.fixture(scope="module")
def scan() -> sv.TwoViews:
    return sv.two_views(21)


@pytest.fixture(scope="module")
def result(scan: sv.TwoViews) -> RegistrationResult:
    return _register(*_cleaned(scan))


def test_recovers_the_true_transform_within_the_paper_figures(
    scan: sv.TwoViews, result: RegistrationResult,
) -> None:
    tree = scan.view180[scan.labels180 == sv.TREE]
    err = sv.displacement(result.transform, scan.true_transform, tree)
    assert err.mean() <= 0.003 and err.max() <= 0.005
    assert err.max() < 0.001  # in practice well inside the requirement
    # The nominal rotation alone is off by the platform's error.
    assert sv.displacement(platform_transform(np.pi), scan.true_transform, tree).max() > 0.005
    assert result.method in ("balls", "balls+fine")
    assert len(result.balls_view0) == 3 and len(result.balls_view180) == 3
    assert result.ball_residuals.shape == (3,) and result.ball_residuals.max() < 0.001
    assert np.isfinite(result.overlap_rmse) and result.overlap_pairs > 0
    assert result.fine is None  # off by default: never kept on the benchmark


def test_the_fine_stage_is_measured_and_a_reason_recorded(scan: sv.TwoViews) -> None:
    result = _register(*_cleaned(scan),
                       config=RegistrationConfig(fine=FineRegistrationConfig(enabled=True)))
    assert result.fine is not None
    assert np.array_equal(result.coarse_transform, result.fine.initial)
    used = result.method == "balls+fine"
    assert any(n.startswith("fine stage kept" if used else "fine stage not kept")
               for n in result.notes)


def test_a_missing_ball_is_registered_by_the_two_left_and_the_axis(scan: sv.TwoViews) -> None:
    p0, p180 = _cleaned(scan)
    hidden = sv.apply(np.linalg.inv(scan.true_transform), sv.BALL_CENTRES[1:2])[0]
    p180 = p180[np.linalg.norm(p180 - hidden, axis=1) > sv.BALL_RADIUS + 0.02]
    res = _register(p0, p180)
    assert res.method == "balls2+axis" and res.path == "two balls + axis"
    assert res.fallback_reason == "" and res.refinement is None
    assert any(n.startswith("only 2 balls found in view 180: registered by 2 balls")
               for n in res.notes)
    assert res.ball_residuals.shape == (2,) and res.ball_residuals.max() < 0.001
    tree = scan.view180[scan.labels180 == sv.TREE]
    assert sv.displacement(res.transform, scan.true_transform, tree).max() < 0.001


def test_an_equilateral_ball_layout_is_matched_through_the_platform_prior() -> None:
    ang = np.radians([90.0, 210.0, 330.0])
    balls = np.column_stack([0.95 * np.cos(ang), 0.95 * np.sin(ang), [0.8, 0.8, 0.8]])
    tv = sv.two_views(5, balls=balls, with_ground=False, with_neighbours=False)
    res = _register(*_cleaned(tv))
    assert res.method.startswith("balls") and len(res.ball_pairs) == 3
    tree = tv.view180[tv.labels180 == sv.TREE]
    assert sv.displacement(res.transform, tv.true_transform, tree).max() < 0.001


def test_platform_fallback_uses_the_calibrated_axis(scan: sv.TwoViews) -> None:
    p0, p180 = _cleaned(scan)
    cfg = RegistrationConfig(platform_axis_xy=(0.003, -0.0027),
                             fallback=AxisRefinementConfig(enabled=False))
    res = _register(p0[:100], p180[:100], config=cfg)  # too few points for any ball
    assert res.method == "platform" and res.refinement is None
    assert np.allclose(res.transform, platform_transform(np.pi, (0.003, -0.0027)))


def test_registration_is_deterministic_and_its_record_is_json(scan: sv.TwoViews,
                                                               result: RegistrationResult) -> None:
    again = _register(*_cleaned(scan))
    assert np.array_equal(again.transform, result.transform)
    assert again.notes == result.notes
    record = json.loads(json.dumps(result.as_record()))
    assert record["method"] == result.method
    assert np.allclose(record["transform"], result.transform)
    assert len(record["ball_residuals_m"]) == 3
    # Three balls: the residual is named for what it is; the accuracy is the one the
    # balls' centre errors and their triangle give (pipeline.ball_registration_error).
    assert record["balls_matched"] == 3 and record["fallback_reason"] is None
    assert record["triangle_misfit_m"] == pytest.approx(result.triangle_misfit)
    assert record["leave_one_out_errors_m"] == [] and record["leave_one_out_max_m"] is None
    assert record["accuracy"].startswith("estimated_error_m: from the three balls' centre")
    assert 0.0 < record["estimated_error_m"] < 0.003
    assert all(0.0 < e < 0.001 for e in record["ball_centre_errors_view0_m"])
    assert 0.0 < record["overlap_nn_rmse_m"] <= 0.01 and record["overlap_nn_fraction"] > 0.0
