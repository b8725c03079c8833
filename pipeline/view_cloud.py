"""One view's coloured point cloud from a depth burst and a colour image:
fuse -> undistort -> back-project -> colour -> into the station frame.

Two undistortions (`undistortion`): "exact" (default) places each raw depth sample
along the exact ray of its own pixel (inverse Brown model) and maps it to colour at its
continuous undistorted coordinates; "nearest" is libfreenect2's image resampling
(undistort_depth, then the integer grid), which moves samples by up to half a pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.kinect_color_map import (
    map_depth_to_color,
    map_points_to_color,
    rays_at,
    sample_colors,
)
from geometry.kinect_params import CameraParams
from geometry.kinect_undistort import (
    KinectImageError,
    raw_pixel_coordinates,
    undistort_depth,
    undistortion_map,
)
from geometry.pinhole_color import PinholeColor
from pipeline.burst_fusion import FusionConfig, fuse_depth_burst
from pipeline.depth_points import depth_to_points, raw_depth_to_points

NO_COLOR_RGB = (128, 128, 128)  # display colour of points the colour camera cannot see


@dataclass(frozen=True)
class ViewCloud:
    points: np.ndarray  # (N, 3) float64 metres, station frame
    colors: np.ndarray  # (N, 3) uint8 RGB (NO_COLOR_RGB where has_color is False)
    has_color: np.ndarray  # (N,) bool
    pixel_index: np.ndarray  # (N,) int64 flat index (row * 512 + col), undistorted image

    def __len__(self) -> int:
        return int(self.points.shape[0])


def _check_pose(camera_to_station: np.ndarray) -> np.ndarray:
    pose = np.asarray(camera_to_station, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise KinectImageError(
            f"camera_to_station must be a finite 4x4 matrix, got shape {pose.shape}"
        )
    return pose


def prepare_camera(params: CameraParams, undistortion: str = "exact") -> None:
    """Compute (and cache) the camera's tables that build_view_cloud uses, once, before
    views are built on several threads (each would otherwise compute them)."""
    if undistortion == "nearest":
        undistortion_map(params.ir)
    else:
        raw_pixel_coordinates(params.ir)


def build_view_cloud(
    depth_frames_mm: np.ndarray,
    color_bgr: np.ndarray,
    params: CameraParams,
    fusion: FusionConfig,
    camera_to_station: np.ndarray,
    undistortion: str = "exact",
    color_model: PinholeColor | None = None,
) -> ViewCloud:
    """Coloured cloud of one view from its (F, 424, 512) depth burst (normalised frames,
    mm) and one (1080, 1920, 3) BGR colour image; points in the station frame via the
    caller's camera pose. Points without colour are kept (colour is for display).
    With `color_model` (a stored colour calibration) colours come from it instead of
    libfreenect2's factory polynomial."""
    pose = _check_pose(camera_to_station)
    fused = fuse_depth_burst(depth_frames_mm, fusion)
    if undistortion == "nearest":
        depth = undistort_depth(fused, params.ir)
        points_cam, pixel_index = depth_to_points(depth, params.ir)
        if color_model is not None:
            colors, has_color = _pinhole_colors(points_cam, color_bgr, color_model)
        else:
            rgb, mask = sample_colors(color_bgr, map_depth_to_color(depth, params))
            has_color = mask.ravel()[pixel_index]
            colors = rgb.reshape(-1, 3)[pixel_index]
    elif undistortion == "exact" and color_model is not None:
        points_cam, pixel_index, _, _ = raw_depth_to_points(fused, params.ir)
        colors, has_color = _pinhole_colors(points_cam, color_bgr, color_model)
    elif undistortion == "exact":
        points_cam, pixel_index, x, y = raw_depth_to_points(fused, params.ir)
        rx, ry = rays_at(x, y, params.ir, params.color)
        col, row, has_color = map_points_to_color(rx, ry, points_cam[:, 2] * 1e3, params.color)
        _check_color(color_bgr)
        colors = np.zeros((len(points_cam), 3), dtype=np.uint8)
        colors[has_color] = color_bgr[row[has_color], col[has_color], ::-1]
    else:
        raise KinectImageError(f"undistortion {undistortion!r} must be 'exact' or 'nearest'")
    colors[~has_color] = NO_COLOR_RGB
    points = points_cam @ pose[:3, :3].T + pose[:3, 3]
    return ViewCloud(points=points, colors=colors, has_color=has_color, pixel_index=pixel_index)


def _pinhole_colors(points_cam: np.ndarray, color_bgr: np.ndarray,
                    color_model: PinholeColor) -> tuple[np.ndarray, np.ndarray]:
    _check_color(color_bgr)
    col, row, has_color = color_model.project(points_cam)
    colors = np.zeros((len(points_cam), 3), dtype=np.uint8)
    colors[has_color] = color_bgr[row[has_color], col[has_color], ::-1]
    return colors, has_color


def _check_color(color_bgr: np.ndarray) -> None:
    if color_bgr.shape != (1080, 1920, 3) or color_bgr.dtype != np.uint8:
        raise KinectImageError(
            f"colour image is {color_bgr.shape} {color_bgr.dtype}, expected (1080, 1920, 3) uint8"
        )
