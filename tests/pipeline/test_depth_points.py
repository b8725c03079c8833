"""Back-projection, and undistort + back-project against scenes with known geometry that
are rendered into raw depth by forward projection through the distortion model."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.kinect_params import IR_HEIGHT, IR_WIDTH, IrParams
from geometry.kinect_undistort import KinectImageError, undistort_depth
from pipeline.depth_points import depth_to_points
from tests.geometry.kinect_test_params import FACTORY_IR, SECOND_IR

FACTORY = FACTORY_IR
SECOND = SECOND_IR


def _distort(x: np.ndarray, y: np.ndarray, ir: IrParams) -> tuple[np.ndarray, np.ndarray]:
    dx, dy = (x - ir.cx) / ir.fx, (y - ir.cy) / ir.fy
    r2 = dx * dx + dy * dy
    kr = 1 + ((ir.k3 * r2 + ir.k2) * r2 + ir.k1) * r2
    xd = ir.fx * (dx * kr + ir.p2 * (r2 + 2 * dx * dx) + 2 * ir.p1 * dx * dy) + ir.cx
    yd = ir.fy * (dy * kr + ir.p1 * (r2 + 2 * dy * dy) + 2 * ir.p2 * dx * dy) + ir.cy
    return xd, yd


def raw_pixel_rays(ir: IrParams) -> np.ndarray:
    """(424, 512, 3) ray (z = 1) seen by each raw pixel: the undistorted (x, y) with
    distort(x, y) = raw pixel, found by fixed-point iteration, through its pixel centre."""
    yd, xd = np.mgrid[0:IR_HEIGHT, 0:IR_WIDTH].astype(np.float64)
    x, y = xd.copy(), yd.copy()
    for _ in range(100):
        fx, fy = _distort(x, y, ir)
        x += xd - fx
        y += yd - fy
    fx, fy = _distort(x, y, ir)
    assert np.max(np.hypot(fx - xd, fy - yd)) < 1e-6
    return np.stack([(x + 0.5 - ir.cx) / ir.fx, (y + 0.5 - ir.cy) / ir.fy, np.ones_like(x)], -1)


def render_plane(ir: IrParams, normal: np.ndarray, offset_m: float) -> np.ndarray:
    rays = raw_pixel_rays(ir)
    t = offset_m / (rays @ normal)
    return np.where(t > 0, t * 1000.0, 0.0).astype(np.float32)


def render_sphere(ir: IrParams, centre: np.ndarray, radius: float) -> np.ndarray:
    rays = raw_pixel_rays(ir)
    a = np.sum(rays * rays, -1)
    b = rays @ centre
    disc = b * b - a * (centre @ centre - radius * radius)
    t = (b - np.sqrt(np.maximum(disc, 0.0))) / a
    return np.where(disc > 0, t * 1000.0, 0.0).astype(np.float32)


def test_points_match_per_pixel_formula() -> None:
    rng = np.random.default_rng(11)
    depth = rng.uniform(500.0, 4500.0, (IR_HEIGHT, IR_WIDTH)).astype(np.float32)
    specials = np.array([0.0, 0.5, 1.0, np.nan, np.inf], dtype=np.float32)
    holes = rng.random(depth.shape) < 0.1
    depth[holes] = rng.choice(specials, holes.sum())
    points, index = depth_to_points(depth, SECOND)
    ref_pts, ref_idx = [], []
    for r in range(0, IR_HEIGHT):
        for c in range(0, IR_WIDTH):
            z = float(depth[r, c])
            if not np.isfinite(z) or z <= 1.0:
                continue
            z /= 1000.0
            ref_idx.append(r * IR_WIDTH + c)
            ref_pts.append(
                ((c + 0.5 - SECOND.cx) * z / SECOND.fx, (r + 0.5 - SECOND.cy) * z / SECOND.fy, z)
            )
    assert points.dtype == np.float64 and index.dtype == np.int64
    np.testing.assert_array_equal(index, ref_idx)
    np.testing.assert_allclose(points, np.array(ref_pts), rtol=0, atol=1e-12)


def test_empty_depth_gives_no_points() -> None:
    points, index = depth_to_points(np.zeros((IR_HEIGHT, IR_WIDTH), np.float32), FACTORY)
    assert points.shape == (0, 3) and index.shape == (0,)


def test_non_image_is_rejected() -> None:
    with pytest.raises(KinectImageError):
        depth_to_points(np.zeros(10, np.float32), FACTORY)


@pytest.mark.parametrize("ir", [FACTORY, SECOND], ids=["factory", "second"])
def test_tilted_plane_is_recovered(ir: IrParams) -> None:
    normal = np.array([0.3, -0.2, 1.0])
    normal /= np.linalg.norm(normal)
    offset = 1.6  # metres from the camera centre
    depth = undistort_depth(render_plane(ir, normal, offset), ir)
    points, _ = depth_to_points(depth, ir)
    error = np.abs(points @ normal - offset)
    assert len(points) > 0.95 * IR_WIDTH * IR_HEIGHT
    assert error.max() < 0.005
    assert np.median(error) < 0.0015


@pytest.mark.parametrize("ir", [FACTORY, SECOND], ids=["factory", "second"])
def test_sphere_is_recovered(ir: IrParams) -> None:
    centre, radius = np.array([0.12, -0.08, 1.3]), 0.3
    depth = undistort_depth(render_sphere(ir, centre, radius), ir)
    points, _ = depth_to_points(depth, ir)
    to_centre = points - centre
    distance = np.linalg.norm(to_centre, axis=1)
    # Away from the silhouette, where nearest-neighbour resampling is well behaved.
    facing = -np.sum(to_centre / distance[:, None] * points, 1) / np.linalg.norm(points, axis=1)
    front = facing > 0.5
    assert front.sum() > 5000
    assert np.max(np.abs(distance[front] - radius)) < 0.005
    assert np.median(np.abs(distance[front] - radius)) < 0.0015
    # Every point lies on the sphere's near side (no stray depth).
    assert np.all(np.abs(distance - radius) < 0.05)


def test_raw_depth_points_lie_on_their_own_pixel_rays() -> None:
    """A raw pixel sees the ray of the undistorted point that distorts onto it: points of a
    plane rebuilt from raw depth land on the plane along exactly those rays."""
    from geometry.kinect_params import IrParams
    from geometry.kinect_undistort import distort
    from pipeline.depth_points import raw_depth_to_points

    ir = IrParams()
    raw = np.full((424, 512), 1800.0, np.float32)
    raw[:5] = 0.0
    points, index, x, y = raw_depth_to_points(raw, ir)
    assert len(points) == 424 * 512 - 5 * 512 and index.min() == 5 * 512
    assert np.allclose(points[:, 2], 1.8)
    # Project each point back through the model: it lands on its raw pixel's centre grid.
    u = points[:, 0] / points[:, 2] * ir.fx + ir.cx - 0.5
    v = points[:, 1] / points[:, 2] * ir.fy + ir.cy - 0.5
    xd, yd = distort(u, v, ir)
    rows, cols = np.divmod(index, 512)
    assert np.abs(xd - cols).max() < 1e-6 and np.abs(yd - rows).max() < 1e-6
    assert np.allclose(u, x) and np.allclose(v, y)
