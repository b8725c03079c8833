"""Back-projection of an undistorted depth image to 3D points in the IR camera frame."""

from __future__ import annotations

import numpy as np

from geometry.kinect_params import IrParams
from geometry.kinect_undistort import KinectImageError, check_depth_image, raw_pixel_coordinates

MIN_DEPTH_MM = 1.0  # libfreenect2 getPointXYZ: no point at z <= 1 mm


def depth_to_points(
    undistorted_depth_mm: np.ndarray, ir: IrParams
) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) float64 metres (x right, y down, z forward) of the pixels with depth,
    and their flat pixel indices (N,) int64 (row * width + col), in row-major order.

    x = (c + 0.5 - cx) z / fx, y = (r + 0.5 - cy) z / fy: (c + 0.5, r + 0.5) is the centre
    of pixel (c, r). Depth <= 1 mm or not finite gives no point.
    """
    if undistorted_depth_mm.ndim != 2:
        raise KinectImageError(
            f"undistorted depth image must be 2-D, got shape {undistorted_depth_mm.shape}"
        )
    depth = np.asarray(undistorted_depth_mm)
    valid = np.isfinite(depth) & (depth > MIN_DEPTH_MM)
    pixel_index = np.flatnonzero(valid)
    rows, cols = np.divmod(pixel_index, depth.shape[1])
    z = depth.ravel()[pixel_index].astype(np.float64) * 1e-3
    points = np.empty((pixel_index.size, 3), dtype=np.float64)
    points[:, 0] = (cols + 0.5 - ir.cx) * z / ir.fx
    points[:, 1] = (rows + 0.5 - ir.cy) * z / ir.fy
    points[:, 2] = z
    return points, pixel_index.astype(np.int64)


def raw_depth_to_points(
    raw_depth_mm: np.ndarray, ir: IrParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points (N, 3) float64 metres of a raw (distorted) depth image, each along the exact
    ray of its own pixel (raw_pixel_coordinates), with their flat raw-pixel indices and
    their continuous undistorted coordinates (x, y) (for the colour mapping)."""
    check_depth_image(raw_depth_mm, "raw depth image")
    depth = np.asarray(raw_depth_mm)
    valid = np.isfinite(depth) & (depth > MIN_DEPTH_MM)
    pixel_index = np.flatnonzero(valid)
    xu, yu = raw_pixel_coordinates(ir)
    x = xu.ravel()[pixel_index]
    y = yu.ravel()[pixel_index]
    z = depth.ravel()[pixel_index].astype(np.float64) * 1e-3
    points = np.empty((pixel_index.size, 3), dtype=np.float64)
    points[:, 0] = (x + 0.5 - ir.cx) * z / ir.fx
    points[:, 1] = (y + 0.5 - ir.cy) * z / ir.fy
    points[:, 2] = z
    return points, pixel_index.astype(np.int64), x, y
