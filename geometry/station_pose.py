"""The view-0 camera pose in the station frame.

Station frame (contracts.md): right-handed, z up, origin on the platform axis at ground
level; the view-0 camera stands on the -y side looking toward +y, x to its right.
Camera frame (OpenCV / Kinect): x right, y down, z forward.
"""

from __future__ import annotations

import numpy as np


def view0_camera_pose(position_m: list[float] | tuple[float, ...], pitch_rad: float) -> np.ndarray:
    """4x4 matrix taking view-0 camera coordinates (metres) into the station frame.

    With zero pitch the optical axis is +y; positive pitch tilts it up toward +z.
    """
    c, s = np.cos(pitch_rad), np.sin(pitch_rad)
    forward = np.array([0.0, c, s])
    right = np.array([1.0, 0.0, 0.0])
    down = np.cross(forward, right)  # z_cam x x_cam = y_cam
    pose = np.eye(4)
    pose[:3, 0] = right
    pose[:3, 1] = down
    pose[:3, 2] = forward
    pose[:3, 3] = np.asarray(position_m, dtype=float)
    return pose


def rotation_about_vertical_axis(
    angle_rad: float, axis_xy: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """4x4 rotation by `angle_rad` (counter-clockwise seen from above) about the vertical
    line through (x, y) = axis_xy."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    a = np.asarray(axis_xy, dtype=float)
    t[:2, 3] = a - t[:2, :2] @ a
    return t
