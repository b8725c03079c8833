"""Undistortion of Kinect V2 depth images (libfreenect2's Brown model, nearest neighbour).

Works on normalised (un-mirrored) frames. For each undistorted pixel (x, y) the raw pixel
it takes its depth from is (round(distort(x, y))); the map is computed once per IrParams.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from geometry.errors import GeometryError
from geometry.kinect_params import IR_HEIGHT, IR_WIDTH, IrParams

MAX_NEWTON_STEPS = 8
NEWTON_TOLERANCE_PX = 1e-9
NEWTON_BLOCK = 16384  # pixels a block: 128 kB a float64 array, cache-sized


class KinectImageError(GeometryError):
    """An image given to the depth stage has the wrong shape or dtype."""


def check_depth_image(depth_mm: np.ndarray, name: str = "depth image") -> None:
    """Raise KinectImageError unless `depth_mm` is a (424, 512) real array."""
    if depth_mm.shape != (IR_HEIGHT, IR_WIDTH) or not np.issubdtype(depth_mm.dtype, np.floating):
        raise KinectImageError(
            f"{name} is {depth_mm.shape} {depth_mm.dtype}, expected "
            f"({IR_HEIGHT}, {IR_WIDTH}) float millimetres"
        )


def distort(x: np.ndarray, y: np.ndarray, ir: IrParams) -> tuple[np.ndarray, np.ndarray]:
    """Raw (distorted) pixel coordinates of undistorted pixel coordinates (x, y)."""
    dx = (np.asarray(x, dtype=np.float64) - ir.cx) / ir.fx
    dy = (np.asarray(y, dtype=np.float64) - ir.cy) / ir.fy
    dx2, dy2, dxdy = dx * dx, dy * dy, dx * dy
    r2 = dx2 + dy2
    kr = 1.0 + ((ir.k3 * r2 + ir.k2) * r2 + ir.k1) * r2
    xd = ir.fx * (dx * kr + ir.p2 * (r2 + 2.0 * dx2) + 2.0 * ir.p1 * dxdy) + ir.cx
    yd = ir.fy * (dy * kr + ir.p1 * (r2 + 2.0 * dy2) + 2.0 * ir.p2 * dxdy) + ir.cy
    return xd, yd


@lru_cache(maxsize=8)
def undistortion_map(ir: IrParams) -> np.ndarray:
    """(424, 512) int64: flat index (row * 512 + col) of the raw pixel that each undistorted
    pixel reads, -1 where that raw pixel lies outside the frame. Read-only (cached)."""
    rows, cols = np.mgrid[0:IR_HEIGHT, 0:IR_WIDTH]
    xd, yd = distort(cols, rows, ir)
    # Round half up; libfreenect2 writes (int)(v + 0.5f), which differs only for
    # -1.5 < v < -0.5 (it keeps those as column/row 0; here they fall outside).
    ix = np.floor(xd + 0.5).astype(np.int64)
    iy = np.floor(yd + 0.5).astype(np.int64)
    inside = (ix >= 0) & (ix < IR_WIDTH) & (iy >= 0) & (iy < IR_HEIGHT)
    index = np.where(inside, iy * IR_WIDTH + ix, -1)
    index.setflags(write=False)
    return index


@lru_cache(maxsize=8)
def raw_pixel_coordinates(ir: IrParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous undistorted pixel coordinates (x, y), each (424, 512) float64, of every
    raw pixel: distort(x, y) = (column, row). Read-only (cached).

    The exact inverse of the Brown model, by Newton iterations from the raw position
    (the model is smooth and close to the identity over the frame, so a few suffice).
    Nearest-neighbour undistortion instead moves each depth sample by up to half a pixel
    (about 3 mm at 2 m), which biases fitted ball centres by a millimetre or two."""
    rows, cols = (g.ravel() for g in np.mgrid[0:IR_HEIGHT, 0:IR_WIDTH].astype(np.float64))
    x, y = cols.copy(), rows.copy()
    for _ in range(MAX_NEWTON_STEPS):
        # Element-wise, so block by block gives the same bits as the whole frame at once;
        # blocks that stay in the cache take about half the time (a one-off per process).
        largest = 0.0
        for start in range(0, x.size, NEWTON_BLOCK):
            block = slice(start, start + NEWTON_BLOCK)
            largest = max(largest, _newton_step(x[block], y[block], cols[block],
                                                rows[block], ir))
        # Quadratic convergence: on the Kinect's model the 5th step is at rounding level
        # already (1e-13 px); the rest would only repeat it.
        if largest < NEWTON_TOLERANCE_PX:
            break
    x, y = x.reshape(IR_HEIGHT, IR_WIDTH), y.reshape(IR_HEIGHT, IR_WIDTH)
    x.setflags(write=False)
    y.setflags(write=False)
    return x, y


def _newton_step(x: np.ndarray, y: np.ndarray, cols: np.ndarray, rows: np.ndarray,
                 ir: IrParams) -> float:
    """One Newton step of distort(x, y) = (cols, rows) in place on x and y; returns the
    step's largest component (px)."""
    h = 1e-3
    xd, yd = distort(x, y, ir)
    ex, ey = xd - cols, yd - rows
    # Numerical 2x2 Jacobian of distort at (x, y).
    ax, ay = distort(x + h, y, ir)
    bx, by = distort(x, y + h, ir)
    j11, j21 = (ax - xd) / h, (ay - yd) / h
    j12, j22 = (bx - xd) / h, (by - yd) / h
    det = j11 * j22 - j12 * j21
    step_x, step_y = (j22 * ex - j12 * ey) / det, (-j21 * ex + j11 * ey) / det
    x -= step_x
    y -= step_y
    return float(max(np.abs(step_x).max(), np.abs(step_y).max()))


def undistort_depth(depth_mm: np.ndarray, ir: IrParams) -> np.ndarray:
    """Undistorted (424, 512) float32 depth in mm; 0 where the raw pixel is outside the
    frame or holds no data (0, negative, NaN, inf)."""
    check_depth_image(depth_mm)
    index = undistortion_map(ir)
    flat = np.asarray(depth_mm, dtype=np.float32).ravel()
    out = flat[np.maximum(index, 0)]
    valid = (index >= 0) & np.isfinite(out) & (out > 0.0)
    return np.where(valid, out, np.float32(0.0)).astype(np.float32, copy=False)
