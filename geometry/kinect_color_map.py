"""Depth pixel -> colour pixel mapping of libfreenect2's registration, with its occlusion
filter, for undistorted depth images of normalised (un-mirrored) frames.

The model (polynomial in the depth pixel plus a 1/z parallax term) is the reverse
engineered factory one; it is not a pinhole extrinsic.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from geometry.kinect_params import (
    COLOR_HEIGHT,
    COLOR_Q,
    COLOR_WIDTH,
    DEPTH_Q,
    IR_HEIGHT,
    IR_WIDTH,
    POLY_TERMS,
    CameraParams,
    ColorParams,
    IrParams,
)
from geometry.kinect_undistort import KinectImageError, check_depth_image

OCCLUSION_HALF_WIDTH = 2  # window of 5 colour columns
OCCLUSION_HALF_HEIGHT = 1  # and 3 colour rows
OCCLUSION_TOLERANCE = 0.01  # relative depth difference that counts as hidden

# Exponents (of mx, my) of each coefficient, in POLY_TERMS order.
_EXPONENTS = tuple((int(t[1]), int(t[3])) for t in POLY_TERMS)


@dataclass(frozen=True)
class ColorMapping:
    """Colour pixel of every undistorted depth pixel, all arrays (424, 512)."""

    col: np.ndarray  # int32 colour column, -1 where the depth pixel has no colour pixel
    row: np.ndarray  # int32 colour row, -1 likewise
    in_image: np.ndarray  # bool: valid depth and colour pixel inside 1920x1080
    visible: np.ndarray  # bool: in_image and not hidden (occlusion filter): gets a colour


def _polynomial(m_x: np.ndarray, m_y: np.ndarray, coeffs: tuple[float, ...]) -> np.ndarray:
    out = np.zeros_like(m_x)
    for (ex, ey), c in zip(_EXPONENTS, coeffs, strict=True):
        out += c * m_x**ex * m_y**ey
    return out


def rays_at(x: np.ndarray, y: np.ndarray, ir: IrParams,
            color: ColorParams) -> tuple[np.ndarray, np.ndarray]:
    """The depth-independent part (rx, ry) of the mapping at undistorted depth-pixel
    coordinates (x, y), any shape (integers: libfreenect2's own grid)."""
    m_x = (np.asarray(x, dtype=np.float64) - ir.cx) * DEPTH_Q
    m_y = (np.asarray(y, dtype=np.float64) - ir.cy) * DEPTH_Q
    wx = _polynomial(m_x, m_y, color.mx)
    wy = _polynomial(m_x, m_y, color.my)
    rx = wx / (color.fx * COLOR_Q) - color.shift_m / color.shift_d
    ry = wy / COLOR_Q + color.cy
    return rx, ry


@lru_cache(maxsize=8)
def color_rays(ir: IrParams, color: ColorParams) -> tuple[np.ndarray, np.ndarray]:
    """(rx, ry) per depth pixel of the integer grid, (424, 512) float64 each. Read-only
    (cached)."""
    rows, cols = np.mgrid[0:IR_HEIGHT, 0:IR_WIDTH].astype(np.float64)
    rx, ry = rays_at(cols, rows, ir, color)
    rx.setflags(write=False)
    ry.setflags(write=False)
    return rx, ry


def _occlusion_min_depth(z: np.ndarray, col: np.ndarray, row: np.ndarray) -> np.ndarray:
    """For each mapped depth pixel, the minimum depth of all mapped depth pixels whose
    colour pixel lies in the 5x3 window around its own colour pixel.

    Min over a window of point depths = min over the window of the per-colour-pixel
    minimum, so: one scatter-min into a padded colour-sized buffer, then 15 gathers.
    """
    hw, hh = OCCLUSION_HALF_WIDTH, OCCLUSION_HALF_HEIGHT
    stride = COLOR_WIDTH + 2 * hw  # padded on every side, so no bounds checks
    buf = np.full((COLOR_HEIGHT + 2 * hh) * stride, np.inf, dtype=np.float32)
    idx = (row + hh).astype(np.int64) * stride + (col + hw)
    np.minimum.at(buf, idx, z)
    min_z = np.full(z.shape, np.inf, dtype=np.float32)
    for dr in range(-hh, hh + 1):
        for dc in range(-hw, hw + 1):
            np.minimum(min_z, buf[idx + dr * stride + dc], out=min_z)
    return min_z


def map_depth_to_color(
    undistorted_depth_mm: np.ndarray,
    params: CameraParams,
    filter_occlusion: bool = True,
    tolerance: float = OCCLUSION_TOLERANCE,
) -> ColorMapping:
    """Colour column/row of each undistorted depth pixel, and which pixels may take a
    colour (inside the colour image and, with the filter, not hidden behind a nearer
    surface in the colour camera's view)."""
    check_depth_image(undistorted_depth_mm, "undistorted depth image")
    color = params.color
    z = np.asarray(undistorted_depth_mm, dtype=np.float32)
    has_depth = np.isfinite(z) & (z > 0.0)
    z_safe = np.where(has_depth, z, np.float32(1.0)).astype(np.float64)
    rx, ry = color_rays(params.ir, color)
    col = np.floor((rx + color.shift_m / z_safe) * color.fx + color.cx + 0.5)
    row = np.floor(ry + 0.5)
    in_image = has_depth & (col >= 0) & (col < COLOR_WIDTH) & (row >= 0) & (row < COLOR_HEIGHT)
    col_i = np.where(in_image, col, -1).astype(np.int32)
    row_i = np.where(in_image, row, -1).astype(np.int32)
    visible = in_image.copy()
    if filter_occlusion and in_image.any():
        zs = z[in_image]
        min_z = _occlusion_min_depth(zs, col_i[in_image], row_i[in_image])
        visible[in_image] = (zs - min_z) / zs <= tolerance
    return ColorMapping(col=col_i, row=row_i, in_image=in_image, visible=visible)


def map_points_to_color(
    rx: np.ndarray,
    ry: np.ndarray,
    z_mm: np.ndarray,
    color: ColorParams,
    filter_occlusion: bool = True,
    tolerance: float = OCCLUSION_TOLERANCE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Colour (col, row) int32 of points given their rays (rays_at) and depths (> 0, mm),
    flat arrays, and which may take a colour (inside the image, not hidden)."""
    z = np.asarray(z_mm, dtype=np.float64)
    col = np.floor((rx + color.shift_m / z) * color.fx + color.cx + 0.5)
    row = np.floor(ry + 0.5)
    inside = (col >= 0) & (col < COLOR_WIDTH) & (row >= 0) & (row < COLOR_HEIGHT)
    col_i = np.where(inside, col, -1).astype(np.int32)
    row_i = np.where(inside, row, -1).astype(np.int32)
    visible = inside.copy()
    if filter_occlusion and inside.any():
        zs = z[inside].astype(np.float32)
        min_z = _occlusion_min_depth(zs, col_i[inside], row_i[inside])
        visible[inside] = (zs - min_z) / zs <= tolerance
    return col_i, row_i, visible


def sample_colors(color_bgr: np.ndarray, mapping: ColorMapping) -> tuple[np.ndarray, np.ndarray]:
    """(424, 512, 3) uint8 RGB colour per depth pixel (0 where none) and the (424, 512)
    bool mask of pixels that have one."""
    if color_bgr.shape != (COLOR_HEIGHT, COLOR_WIDTH, 3) or color_bgr.dtype != np.uint8:
        raise KinectImageError(
            f"colour image is {color_bgr.shape} {color_bgr.dtype}, expected "
            f"({COLOR_HEIGHT}, {COLOR_WIDTH}, 3) uint8 BGR"
        )
    mask = mapping.visible
    rgb = np.zeros((*mask.shape, 3), dtype=np.uint8)
    rgb[mask] = color_bgr[mapping.row[mask], mapping.col[mask], ::-1]
    return rgb, mask.copy()
