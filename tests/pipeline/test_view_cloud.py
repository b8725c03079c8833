"""The whole stage: depth burst + colour image -> coloured cloud in the station frame."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.kinect_params import COLOR_HEIGHT, COLOR_WIDTH, IR_HEIGHT, IR_WIDTH, IrParams
from geometry.kinect_params import default_camera_params as camera_params
from geometry.kinect_undistort import KinectImageError, raw_pixel_coordinates, undistortion_map
from geometry.station_pose import view0_camera_pose
from pipeline.burst_fusion import FusionConfig
from pipeline.view_cloud import NO_COLOR_RGB, ViewCloud, build_view_cloud

BGR = (10, 120, 230)


def _color_image() -> np.ndarray:
    image = np.empty((COLOR_HEIGHT, COLOR_WIDTH, 3), np.uint8)
    image[:] = BGR
    return image


def _flat_burst(depth_mm: float, frames: int = 10, noise_mm: float = 3.0) -> np.ndarray:
    rng = np.random.default_rng(21)
    burst = rng.normal(depth_mm, noise_mm, (frames, IR_HEIGHT, IR_WIDTH)).astype(np.float32)
    burst[rng.random(burst.shape) < 0.2] = 0.0
    return burst


@pytest.mark.parametrize("undistortion", ["nearest", "exact"])
def test_flat_wall_in_camera_frame(undistortion: str) -> None:
    params = camera_params()
    cloud = build_view_cloud(_flat_burst(1500.0), _color_image(), params, FusionConfig(),
                             np.eye(4), undistortion)
    assert isinstance(cloud, ViewCloud)
    n = len(cloud)
    assert n > 0.95 * np.sum(undistortion_map(params.ir) >= 0)
    assert cloud.points.shape == (n, 3) and cloud.points.dtype == np.float64
    assert cloud.colors.shape == (n, 3) and cloud.colors.dtype == np.uint8
    assert cloud.has_color.shape == (n,) and cloud.pixel_index.shape == (n,)
    # Median of the valid frames (5 or more of 10): less noisy than one 3 mm frame.
    assert np.max(np.abs(cloud.points[:, 2] - 1.5)) < 0.01
    assert np.std(cloud.points[:, 2]) < 0.002
    assert abs(np.median(cloud.points[:, 2]) - 1.5) < 0.0005
    # x, y follow the pixel each point came from: the undistorted pixel (nearest) or the
    # raw pixel's exact undistorted coordinates (exact).
    rows, cols = np.divmod(cloud.pixel_index, IR_WIDTH)
    ir: IrParams = params.ir
    z = cloud.points[:, 2]
    if undistortion == "exact":
        xu, yu = raw_pixel_coordinates(ir)
        cols, rows = xu.ravel()[cloud.pixel_index], yu.ravel()[cloud.pixel_index]
    np.testing.assert_allclose(cloud.points[:, 0], (cols + 0.5 - ir.cx) * z / ir.fx)
    np.testing.assert_allclose(cloud.points[:, 1], (rows + 0.5 - ir.cy) * z / ir.fy)
    # Colour where the colour camera sees the wall (RGB order), grey elsewhere (the IR
    # camera's top and bottom rows lie outside the colour image).
    assert 0.5 < cloud.has_color.mean() < 1.0
    assert np.all(cloud.colors[cloud.has_color] == BGR[::-1])
    assert np.all(cloud.colors[~cloud.has_color] == NO_COLOR_RGB)
    uncoloured = rows[~cloud.has_color]  # undistorted rows: near the top or bottom only
    assert np.all((uncoloured < 40) | (uncoloured >= IR_HEIGHT - 40))


def test_points_are_moved_into_the_station_frame() -> None:
    params = camera_params()
    burst, image = _flat_burst(2000.0), _color_image()
    pose = view0_camera_pose([0.0, -1.8, 0.9], np.deg2rad(10.0))
    local = build_view_cloud(burst, image, params, FusionConfig(), np.eye(4))
    world = build_view_cloud(burst, image, params, FusionConfig(), pose)
    expected = local.points @ pose[:3, :3].T + pose[:3, 3]
    np.testing.assert_allclose(world.points, expected, atol=1e-12)
    np.testing.assert_array_equal(world.pixel_index, local.pixel_index)
    np.testing.assert_array_equal(world.has_color, local.has_color)
    # The wall 2 m in front of a camera at y = -1.8 looking along +y (tilted up 10 deg).
    centre = world.points[np.argmin(np.abs(world.pixel_index - (212 * IR_WIDTH + 256)))]
    assert abs(centre[1] - (-1.8 + 2.0)) < 0.05 and centre[2] > 0.9


def test_all_invalid_burst_gives_an_empty_cloud() -> None:
    burst = np.zeros((10, IR_HEIGHT, IR_WIDTH), np.float32)
    burst[3] = np.nan
    cloud = build_view_cloud(burst, _color_image(), camera_params(), FusionConfig(), np.eye(4))
    assert len(cloud) == 0
    assert cloud.points.shape == (0, 3) and cloud.colors.shape == (0, 3)
    assert cloud.has_color.shape == (0,) and cloud.pixel_index.shape == (0,)


def test_bad_inputs_are_rejected() -> None:
    params, image = camera_params(), _color_image()
    burst = _flat_burst(1500.0, frames=2)
    with pytest.raises(KinectImageError, match="4x4"):
        build_view_cloud(burst, image, params, FusionConfig(), np.eye(3))
    with pytest.raises(KinectImageError):
        build_view_cloud(burst[:, :100], image, params, FusionConfig(), np.eye(4))
    with pytest.raises(KinectImageError):
        build_view_cloud(burst, image[:, :, :1], params, FusionConfig(), np.eye(4))
