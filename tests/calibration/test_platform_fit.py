"""Platform calibration on synthetic ball centres: a known axis, camera pose and turns."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration.errors import CalibrationError
from calibration.platform_fit import (
    PlatformFitConfig,
    RotationAxis,
    ViewBalls,
    fit_platform,
    rotation_about,
    station_pose_from_axis,
)
from geometry.station_pose import rotation_about_vertical_axis

ANGLES = (0.0, 60.0, 120.0, 180.0, 240.0, 300.0)
BALLS = np.array([[0.95, 0.10, 0.62], [-0.90, 0.30, 0.95], [-1.02, -0.25, 0.55]])


def _true_pose() -> np.ndarray:
    """View-0 camera -> station: 4 mm off a nominal (0, -2, 0.9), looking +y, pitched down
    4 deg and rolled 0.3 deg (the axis is tilted 0.3 deg sideways in the camera's view)."""
    base = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # cam x, y, z cols
    tilt = rotation_about(np.array([1.0, 0.0, 0.0]), math.radians(-4.0)) @ rotation_about(
        np.array([0.0, 1.0, 0.0]), math.radians(0.3))
    pose = np.eye(4)
    pose[:3, :3] = tilt @ base
    pose[:3, 3] = [0.0, -2.004, 0.9]
    return pose


def _true_angle_deg(commanded: float) -> float:
    return commanded + 0.35 * math.sin(math.radians(commanded) / 2.0)


def _views(noise_m: float = 0.001, seed: int = 7, balls: np.ndarray = BALLS,
           angles: tuple[float, ...] = ANGLES,
           drop: dict[float, list[int]] | None = None) -> list[ViewBalls]:
    """Ball centres in each view's camera frame; the axis is the station z axis."""
    rng = np.random.default_rng(seed)
    pose0 = _true_pose()
    out = []
    for a in angles:
        cam = rotation_about_vertical_axis(math.radians(_true_angle_deg(a))) @ pose0
        c = (balls - cam[:3, 3]) @ cam[:3, :3]
        keep = [i for i in range(len(balls)) if i not in (drop or {}).get(a, [])]
        c = c[keep] + rng.normal(0.0, noise_m, (len(keep), 3))
        out.append(ViewBalls(f"{round(a):03d}", a, rng.permutation(c)))
    return out


def _ground_in_camera(tilt_deg: float = 0.5) -> tuple[np.ndarray, float]:
    """A ground plane through the station origin, tilted from the axis by tilt_deg."""
    n_station = rotation_about(np.array([0.0, 1.0, 0.0]), math.radians(tilt_deg)) @ [0, 0, 1.0]
    pose = _true_pose()
    n_cam = pose[:3, :3].T @ n_station
    return n_cam, float(n_station @ pose[:3, 3])


def _rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    r = a[:3, :3] @ b[:3, :3].T
    return math.degrees(math.acos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))


def _check_against_truth(result, axis_deg: float = 0.1, point_m: float = 0.002) -> None:
    pose = _true_pose()
    true_dir = pose[:3, :3].T @ [0.0, 0.0, 1.0]
    true_point = np.linalg.inv(pose)[:3, 3]  # the station origin, camera frame
    d = result.axis.direction
    assert math.degrees(math.acos(min(1.0, float(d @ true_dir)))) < axis_deg
    off = result.axis.point - true_point
    assert np.linalg.norm(off - (off @ true_dir) * true_dir) < point_m
    assert _rotation_error_deg(result.view0_pose, pose) < 0.1
    assert np.linalg.norm(result.view0_pose[:3, 3] - pose[:3, 3]) < 0.003


def test_recovers_axis_pose_and_angles_from_noisy_centres() -> None:
    n, d = _ground_in_camera()
    result = fit_platform(_views(), n, d)
    _check_against_truth(result)
    for v in result.views:
        assert v.estimated_deg is not None
        assert abs(v.estimated_deg - _true_angle_deg(v.commanded_deg)) < 0.15
        assert v.balls == 3
    assert result.max_residual_m < 0.005
    assert 0.0005 < result.rms_residual_m < 0.003  # the 1 mm noise shows, nothing more
    assert abs(result.axis_tilt_from_ground_normal_deg - 0.5) < 0.1
    assert abs(result.camera_height_m - 0.9) < 0.003


def test_exact_centres_give_an_exact_fit() -> None:
    n, d = _ground_in_camera(0.0)
    result = fit_platform(_views(noise_m=0.0), n, d)
    assert result.max_residual_m < 1e-6
    assert _rotation_error_deg(result.view0_pose, _true_pose()) < 1e-4
    assert np.allclose(result.view0_pose[:3, 3], _true_pose()[:3, 3], atol=1e-6)
    for v in result.views:
        assert v.estimated_deg == pytest.approx(_true_angle_deg(v.commanded_deg), abs=1e-5)


def test_views_missing_a_ball_are_paired_by_their_angle() -> None:
    n, d = _ground_in_camera()
    views = _views(drop={120.0: [2], 240.0: [0], 300.0: [0, 1]})
    result = fit_platform(views, n, d)
    _check_against_truth(result)
    by_label = {v.label: v for v in result.views}
    assert by_label["120"].balls == 2 and by_label["240"].balls == 2
    assert abs(by_label["120"].estimated_deg - _true_angle_deg(120.0)) < 0.15
    # One ball cannot be told from another: that view is left out, and said so.
    assert by_label["300"].estimated_deg is None and by_label["300"].balls == 0
    assert any("300" in note for note in result.notes)


def test_a_spurious_ball_in_one_view_is_ignored() -> None:
    n, d = _ground_in_camera()
    views = _views()
    extra = np.vstack([views[2].centres, [[0.4, 0.1, 2.5]]])
    views[2] = ViewBalls(views[2].label, views[2].commanded_deg, extra)
    result = fit_platform(views, n, d)
    _check_against_truth(result)
    assert {v.label: v.balls for v in result.views}["120"] == 3


def test_fewer_than_three_views_with_three_balls_is_an_error() -> None:
    n, d = _ground_in_camera()
    views = _views(drop={120.0: [0], 180.0: [1], 240.0: [2], 300.0: [0]})
    with pytest.raises(CalibrationError, match="only 2 view"):
        fit_platform(views, n, d)
    with pytest.raises(CalibrationError, match="only 2 view"):
        fit_platform(_views(angles=(0.0, 180.0)), n, d)


def test_view_zero_must_be_there_with_three_balls() -> None:
    n, d = _ground_in_camera()
    with pytest.raises(CalibrationError, match="no view at 0 deg"):
        fit_platform(_views(angles=(60.0, 120.0, 180.0)), n, d)
    with pytest.raises(CalibrationError, match="view 000"):
        fit_platform(_views(drop={0.0: [1]}), n, d)


def test_small_turns_cannot_place_the_axis() -> None:
    n, d = _ground_in_camera()
    with pytest.raises(CalibrationError, match="span only"):
        fit_platform(_views(angles=(0.0, 5.0, 10.0, 15.0)), n, d)


def test_an_isosceles_ball_triangle_is_rejected() -> None:
    n, d = _ground_in_camera()
    iso = np.array([[1.0, 0.0, 0.7], [-0.5, 0.866, 0.7], [-0.5, -0.866, 0.7]])
    with pytest.raises(CalibrationError, match="3 target balls"):
        fit_platform(_views(balls=iso), n, d)


def test_moved_balls_give_a_residual_error() -> None:
    n, d = _ground_in_camera()
    views = _views()
    moved = views[3].centres + np.array([0.0, 0.0, 0.006])  # the platform lifted by 6 mm
    views[3] = ViewBalls(views[3].label, views[3].commanded_deg, moved)
    with pytest.raises(CalibrationError, match="residual"):
        fit_platform(views, n, d, PlatformFitConfig(max_residual=0.003))


def test_station_pose_from_axis_follows_the_definition() -> None:
    # Camera frame: axis 1.5 m ahead, vertical (camera y down), ground 1 m below.
    axis = RotationAxis(np.array([0.2, 0.0, 1.5]), np.array([0.0, -1.0, 0.0]))
    pose = station_pose_from_axis(axis, np.array([0.0, -1.0, 0.0]), 1.0)
    origin_cam = np.array([0.2, 1.0, 1.5])
    assert np.allclose(pose[:3, :3] @ origin_cam + pose[:3, 3], 0.0)
    assert np.allclose(pose[:3, :3] @ [0.0, -1.0, 0.0], [0, 0, 1])  # camera up is z
    camera = pose[:3, 3]
    assert camera[2] == pytest.approx(1.0) and camera[1] < 0.0 and abs(camera[0]) < 1e-12
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
    with pytest.raises(CalibrationError, match="from the ground normal"):
        station_pose_from_axis(axis, np.array([0.0, 0.0, -1.0]), 1.0)
