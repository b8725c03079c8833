"""Synthetic two-view station scans for the cleaning and registration tests (test code).

Surfaces are sampled as a camera at 2 m would see them: only the side facing the camera,
density falling with distance and incidence (Kinect pixel ~2.4 mrad), grazing rims lost,
Gaussian noise along the viewing ray. Occlusion between objects is not modelled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.station_pose import rotation_about_vertical_axis

PIXEL_RAD = np.radians(70.6) / 512.0
CAMERA0 = np.array([0.0, -2.0, 0.9])
BALL_RADIUS = 0.08
BALL_CENTRES = np.array([[0.95, 0.25, 0.62], [-0.90, 0.45, 1.05], [-0.55, -0.75, 0.70]])
TREE, BALL, STAND, GROUND, NEIGHBOUR, OUTLIER = range(6)


def _observe(
    pts: np.ndarray, normals: np.ndarray, area_per_sample: float, camera: np.ndarray,
    rng: np.random.Generator, noise: float, density_scale: float = 1.0,
) -> np.ndarray:
    """Keep the samples a camera sees (facing it, not grazing) with the right density,
    then add range noise along the ray."""
    ray = pts - camera
    dist = np.linalg.norm(ray, axis=1)
    ray /= dist[:, None]
    cos_inc = -np.einsum("ij,ij->i", normals, ray)
    pixel_area = (dist * PIXEL_RAD) ** 2
    p_keep = density_scale * area_per_sample * np.clip(cos_inc, 0.0, None) / pixel_area
    keep = (cos_inc > 0.12) & (rng.random(pts.shape[0]) < p_keep)
    return pts[keep] + (noise * rng.standard_normal(keep.sum()))[:, None] * ray[keep]


def sphere_cap(centre: np.ndarray, radius: float, camera: np.ndarray,
               rng: np.random.Generator, noise: float = 0.0015) -> np.ndarray:
    n = int(4 * np.pi * radius**2 / 4e-6)
    v = rng.standard_normal((n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return _observe(centre + radius * v, v, 4 * np.pi * radius**2 / n, camera, rng, noise)


def cylinder(p0: np.ndarray, p1: np.ndarray, radius: float, camera: np.ndarray,
             rng: np.random.Generator, noise: float = 0.0015) -> np.ndarray:
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    a = axis / length
    e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    area = 2 * np.pi * radius * length
    n = max(10, int(area / 4e-6))
    t = rng.random(n)
    phi = rng.random(n) * 2 * np.pi
    normals = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    pts = p0 + t[:, None] * axis + radius * normals
    return _observe(pts, normals, area / n, camera, rng, noise)


def ground(camera: np.ndarray, rng: np.random.Generator, half: float = 1.3,
           density_scale: float = 0.15, noise: float = 0.0015) -> np.ndarray:
    n = int((2 * half) ** 2 / 4e-6 * density_scale)
    pts = np.column_stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                           np.zeros(n)])
    normals = np.tile([0.0, 0.0, 1.0], (n, 1))
    return _observe(pts, normals, (2 * half) ** 2 / n, camera, rng, noise, density_scale)


def tree_cylinders() -> list[tuple[np.ndarray, np.ndarray, float]]:
    """A trunk, three primaries and thin laterals (start, end, radius), station frame."""
    top = np.array([0.01, 0.0, 0.55])
    segs: list[tuple[np.ndarray, np.ndarray, float]] = [(np.zeros(3), top, 0.04)]
    for az, el, length in ((20.0, 40.0, 0.9), (140.0, 50.0, 0.8), (250.0, 45.0, 1.0)):
        a, e = np.radians(az), np.radians(el)
        d = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        end = top + length * d
        segs.append((top, end, 0.02))
        for s, lat_az in ((0.4, az + 80.0), (0.7, az - 70.0)):
            start = top + s * length * d
            b = np.radians(lat_az)
            ld = np.array([0.6 * np.cos(b), 0.6 * np.sin(b), 0.8])
            segs.append((start, start + 0.3 * ld, 0.008))
    return segs


def view_cloud(camera: np.ndarray, rng: np.random.Generator, balls: np.ndarray = BALL_CENTRES,
               with_ground: bool = True, with_neighbours: bool = True,
               outlier_fraction: float = 0.01, with_balls: bool = True,
               ) -> tuple[np.ndarray, np.ndarray]:
    """(points, labels) of the scene seen from `camera`, station frame. with_balls=False:
    the stands are there, the balls not (taken off)."""
    parts: list[tuple[np.ndarray, int]] = []
    for p0, p1, r in tree_cylinders():
        parts.append((cylinder(p0, p1, r, camera, rng), TREE))
    for c in balls:
        if with_balls:
            parts.append((sphere_cap(c, BALL_RADIUS, camera, rng), BALL))
        parts.append((cylinder(np.array([c[0], c[1], 0.0]), c - [0, 0, BALL_RADIUS], 0.012,
                               camera, rng), STAND))
    if with_ground:
        parts.append((ground(camera, rng), GROUND))
    if with_neighbours:
        for x in (-1.5, 1.5):
            parts.append((cylinder(np.array([x, 0.0, 0.0]), np.array([x, 0.0, 1.2]), 0.04,
                                   camera, rng), NEIGHBOUR))
            parts.append((cylinder(np.array([x, 0.0, 0.6]),
                                   np.array([x * 0.75, 0.1, 1.4]), 0.02, camera, rng),
                          NEIGHBOUR))
    pts = np.concatenate([p for p, _ in parts])
    labels = np.concatenate([np.full(p.shape[0], lab) for p, lab in parts])
    n_out = int(outlier_fraction * pts.shape[0])
    if n_out:
        # Flying pixels: samples pushed along their ray, plus scattered points.
        pick = rng.choice(pts.shape[0], n_out // 2, replace=False)
        ray = pts[pick] - camera
        ray /= np.linalg.norm(ray, axis=1)[:, None]
        flying = pts[pick] + rng.uniform(0.03, 0.3, (pick.size, 1)) * ray
        scattered = rng.uniform([-1.0, -1.0, 0.1], [1.0, 1.0, 1.8], (n_out - pick.size, 3))
        pts = np.concatenate([pts, flying, scattered])
        labels = np.concatenate([labels, np.full(n_out, OUTLIER)])
    return pts, labels


@dataclass(frozen=True)
class TwoViews:
    view0: np.ndarray  # station frame
    labels0: np.ndarray
    view180: np.ndarray  # mapped through the nominal view-0 pose only (not rotated)
    labels180: np.ndarray
    true_transform: np.ndarray  # takes view180 into the station frame


def true_180_transform(angle_error_deg: float = 0.4,
                       axis_offset: tuple[float, float] = (0.003, -0.0027)) -> np.ndarray:
    return rotation_about_vertical_axis(np.pi + np.radians(angle_error_deg), axis_offset)


def two_views(seed: int, balls: np.ndarray = BALL_CENTRES, *,
              true_transform: np.ndarray | None = None,
              hidden_in_180: tuple[int, ...] = (), **kwargs: object) -> TwoViews:
    """Both views of the scene. true_transform: the platform's real motion (default
    `true_180_transform()`); hidden_in_180: balls (indices) view 180 does not see."""
    rng = np.random.default_rng(seed)
    t_true = true_180_transform() if true_transform is None else true_transform
    v0, l0 = view_cloud(CAMERA0, rng, balls, **kwargs)  # type: ignore[arg-type]
    cam180 = (t_true @ np.append(CAMERA0, 1.0))[:3]
    seen = np.delete(np.asarray(balls).reshape(-1, 3), list(hidden_in_180), axis=0)
    w180, l180 = view_cloud(cam180, rng, seen, **kwargs)  # type: ignore[arg-type]
    inv = np.linalg.inv(t_true)
    v180 = w180 @ inv[:3, :3].T + inv[:3, 3]
    return TwoViews(v0, l0, v180, l180, t_true)


def near_isosceles_balls(long_side_difference: float) -> np.ndarray:
    """Three ball centres whose two long sides differ by `long_side_difference` metres
    (an operator setting the balls out by eye), 0.8-1.1 m from the axis."""
    apex = np.array([0.0, 1.0, 0.75])
    a = np.array([0.95, -0.35, 0.65])
    # Move the third ball along the direction that lengthens its side to the apex.
    b0 = np.array([-0.95, -0.35, 0.85])
    base = np.linalg.norm(a - apex)
    u = (b0 - apex) / np.linalg.norm(b0 - apex)
    b = apex + u * (base + long_side_difference)
    return np.array([apex, a, b])


def apply(t: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ t[:3, :3].T + t[:3, 3]


def displacement(t_est: np.ndarray, t_true: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Per-point distance between the estimated and the true placement."""
    return np.linalg.norm(apply(t_est, pts) - apply(t_true, pts), axis=1)
