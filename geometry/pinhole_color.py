"""Colour of depth points through a calibrated colour camera: the stored colour
intrinsics (OpenCV pinhole + distortion) and the IR-to-colour pose (X_color = R @ X_ir +
t), replacing libfreenect2's factory polynomial when a calibration exists.

OpenCV's distortion model (k1, k2, p1, p2[, k3[, k4, k5, k6]]), pixel centres at integer
coordinates; the occlusion filter is the same as libfreenect2's (kinect_color_map).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.kinect_color_map import OCCLUSION_TOLERANCE, _occlusion_min_depth
from geometry.kinect_params import COLOR_HEIGHT, COLOR_WIDTH

MIN_Z_M = 1e-3


class PinholeColorError(ValueError):
    """Calibrated colour parameters that cannot be used."""


@dataclass(frozen=True)
class PinholeColor:
    """A calibrated colour camera and its pose relative to the IR camera (metres)."""

    camera_matrix: tuple[tuple[float, float, float], ...]
    dist_coeffs: tuple[float, ...]
    rotation: tuple[tuple[float, float, float], ...]
    translation_m: tuple[float, float, float]

    def __post_init__(self) -> None:
        k = np.asarray(self.camera_matrix, dtype=float)
        r = np.asarray(self.rotation, dtype=float)
        if k.shape != (3, 3) or not np.isfinite(k).all() or k[0, 0] <= 0 or k[1, 1] <= 0:
            raise PinholeColorError("colour camera matrix must be a finite 3x3 with fx, fy > 0")
        if len(self.dist_coeffs) not in (0, 4, 5, 8):
            raise PinholeColorError(
                f"{len(self.dist_coeffs)} distortion coefficients: expected 4, 5 or 8")
        if r.shape != (3, 3) or not np.allclose(r.T @ r, np.eye(3), atol=1e-4):
            raise PinholeColorError("IR-to-colour rotation is not a rotation matrix")
        if len(self.translation_m) != 3 or not np.isfinite(self.translation_m).all():
            raise PinholeColorError("IR-to-colour translation must be three finite numbers")

    def project(
        self, points_ir_m: np.ndarray, filter_occlusion: bool = True,
        tolerance: float = OCCLUSION_TOLERANCE,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Colour (col, row) int32 of (N, 3) IR-camera points, and which may take a colour
        (in front of the camera, inside the image, not hidden)."""
        p = np.asarray(points_ir_m, dtype=np.float64)
        pc = p @ np.asarray(self.rotation).T + np.asarray(self.translation_m)
        z = pc[:, 2]
        front = z > MIN_Z_M
        zs = np.where(front, z, 1.0)
        x, y = pc[:, 0] / zs, pc[:, 1] / zs
        xd, yd = _distort(x, y, self.dist_coeffs)
        k = np.asarray(self.camera_matrix)
        col = np.floor(k[0, 0] * xd + k[0, 1] * yd + k[0, 2] + 0.5)
        row = np.floor(k[1, 1] * yd + k[1, 2] + 0.5)
        inside = front & (col >= 0) & (col < COLOR_WIDTH) & (row >= 0) & (row < COLOR_HEIGHT)
        col_i = np.where(inside, col, -1).astype(np.int32)
        row_i = np.where(inside, row, -1).astype(np.int32)
        visible = inside.copy()
        if filter_occlusion and inside.any():
            z_mm = (z[inside] * 1e3).astype(np.float32)
            min_z = _occlusion_min_depth(z_mm, col_i[inside], row_i[inside])
            visible[inside] = (z_mm - min_z) / z_mm <= tolerance
        return col_i, row_i, visible


def _distort(x: np.ndarray, y: np.ndarray, d: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    if not d:
        return x, y
    c = list(d) + [0.0] * (8 - len(d))
    k1, k2, p1, p2, k3, k4, k5, k6 = c
    r2 = x * x + y * y
    radial = (1 + ((k3 * r2 + k2) * r2 + k1) * r2) / (1 + ((k6 * r2 + k5) * r2 + k4) * r2)
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd
