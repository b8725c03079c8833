"""Synthetic views of calibration patterns through a camera of known intrinsics (test code).

Each pattern element (chessboard square, circle) is outlined densely on the board plane,
projected with cv2.projectPoints (so edges bend with the lens distortion as they would)
and filled at 4x resolution, then area-averaged down. Poses are seeded: tilted up to ~35
degrees, the board spread over the whole image so the distortion is observable.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from calibration.intrinsics import PatternSpec, object_points

SHIFT = 4  # fillPoly fixed-point bits: 1/16 px vertex precision
SUPERSAMPLE = 4


@dataclass(frozen=True)
class SyntheticCamera:
    width: int
    height: int
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray


COLOR_CAMERA = SyntheticCamera(
    1920, 1080, np.array([[1060.0, 0.0, 955.0], [0.0, 1062.0, 522.0], [0.0, 0.0, 1.0]]),
    np.array([0.045, -0.06, 0.0008, -0.0005, 0.015]),
)
IR_CAMERA = SyntheticCamera(
    512, 424, np.array([[366.0, 0.0, 255.0], [0.0, 366.5, 206.0], [0.0, 0.0, 1.0]]),
    np.array([0.0905, -0.268, 0.0, 0.0, 0.095]),
)


def _outline(corners: np.ndarray, per_edge: int = 10) -> np.ndarray:
    """Points along a closed polygon's edges (board plane, z = 0)."""
    out = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        t = np.linspace(0.0, 1.0, per_edge, endpoint=False)[:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)


def _shapes(spec: PatternSpec) -> tuple[list[np.ndarray], np.ndarray]:
    """Dark shapes (board plane, metres) and the white board outline."""
    s = spec.spacing_m
    shapes: list[np.ndarray] = []
    if spec.kind == "chessboard":
        # (columns+1) x (rows+1) squares; inner corner (0, 0) at the board origin.
        for i in range(-1, spec.rows):
            for j in range(-1, spec.columns):
                if (i + j) % 2 == 0:
                    x0, y0 = j * s, i * s
                    sq = np.array([[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]])
                    shapes.append(_outline(sq))
        lo, hi = np.array([-2 * s, -2 * s]), np.array([(spec.columns + 1) * s,
                                                       (spec.rows + 1) * s])
    else:
        pts = object_points(spec)[:, :2].astype(float)
        radius = 0.3 * s if spec.kind == "circles" else 0.35 * s
        t = np.linspace(0.0, 2.0 * np.pi, 48, endpoint=False)
        ring = np.stack([np.cos(t), np.sin(t)], axis=1) * radius
        shapes = [p + ring for p in pts]
        lo, hi = pts.min(axis=0) - 1.5 * s, pts.max(axis=0) + 1.5 * s
    board = _outline(np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]),
                     40)
    return shapes, board


def random_poses(
    spec: PatternSpec, camera: SyntheticCamera, n: int, seed: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """n (rvec, tvec) with the whole board (plus margin) inside the image."""
    rng = np.random.default_rng(seed)
    _, board = _shapes(spec)
    board3 = np.column_stack([board, np.zeros(len(board))])
    centre = board3.mean(axis=0)
    width_m = float(np.ptp(board3[:, 0]))
    fx = float(camera.camera_matrix[0, 0])
    poses: list[tuple[np.ndarray, np.ndarray]] = []
    while len(poses) < n:
        tilt = np.radians(rng.uniform(-35, 35, size=2))
        spin = np.radians(rng.uniform(-20, 20))
        rot = (cv2.Rodrigues(np.array([tilt[0], 0.0, 0.0]))[0]
               @ cv2.Rodrigues(np.array([0.0, tilt[1], 0.0]))[0]
               @ cv2.Rodrigues(np.array([0.0, 0.0, spin]))[0])
        frac = rng.uniform(0.35, 0.65)  # board width as a fraction of the image width
        z = fx * width_m / (frac * camera.width)
        u = rng.uniform(0.25, 0.75) * camera.width
        v = rng.uniform(0.25, 0.75) * camera.height
        k = camera.camera_matrix
        target = np.array([(u - k[0, 2]) / k[0, 0] * z, (v - k[1, 2]) / k[1, 1] * z, z])
        tvec = target - rot @ centre
        rvec = cv2.Rodrigues(rot)[0].ravel()
        img, _ = cv2.projectPoints(board3, rvec, tvec, camera.camera_matrix,
                                   camera.dist_coeffs)
        img = img.reshape(-1, 2)
        m = 4.0
        if (img.min(axis=0) > m).all() and (img < [camera.width - m, camera.height - m]).all():
            poses.append((rvec, tvec))
    return poses


def render(
    spec: PatternSpec, camera: SyntheticCamera, rvec: np.ndarray, tvec: np.ndarray,
) -> np.ndarray:
    """8-bit grey view: background 70, board 235, dark shapes 25. Drawn at 4x and
    area-averaged down (fillPoly's own anti-aliasing biases corners by ~0.1 px)."""
    shapes, board = _shapes(spec)
    img = np.full((camera.height * SUPERSAMPLE, camera.width * SUPERSAMPLE), 70, np.uint8)

    def polygon(pts2: np.ndarray) -> np.ndarray:
        pts3 = np.column_stack([pts2, np.zeros(len(pts2))])
        p, _ = cv2.projectPoints(pts3, rvec, tvec, camera.camera_matrix, camera.dist_coeffs)
        # pixel centres: fine pixel k covers coarse [k/S - 0.5, (k+1)/S - 0.5)
        fine = (p.reshape(-1, 2) + 0.5) * SUPERSAMPLE - 0.5
        return np.round(fine * (1 << SHIFT)).astype(np.int32)

    cv2.fillPoly(img, [polygon(board)], 235, cv2.LINE_8, SHIFT)
    cv2.fillPoly(img, [polygon(s) for s in shapes], 25, cv2.LINE_8, SHIFT)
    return cv2.resize(img, (camera.width, camera.height), interpolation=cv2.INTER_AREA)


def render_views(
    spec: PatternSpec, camera: SyntheticCamera, n: int, seed: int
) -> list[np.ndarray]:
    return [render(spec, camera, r, t) for r, t in random_poses(spec, camera, n, seed)]


def as_ir(grey: np.ndarray, seed: int) -> np.ndarray:
    """An IR-like float32 frame: 0-65535 intensities, sensor noise, a few hot pixels."""
    rng = np.random.default_rng(seed)
    ir = grey.astype(np.float32) * 90.0 + rng.normal(0.0, 150.0, grey.shape).astype(np.float32)
    hot = rng.integers(0, grey.size, size=grey.size // 2000)
    ir.ravel()[hot] = 65535.0
    return np.clip(ir, 0.0, 65535.0).astype(np.float32)
