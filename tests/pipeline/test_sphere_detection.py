"""Ball detection with the known radius: finds front caps, rejects what is not a ball."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.sphere_detection import SphereDetectionConfig, detect_balls
from tests.pipeline import synthetic_views as sv

CFG = SphereDetectionConfig()
R = sv.BALL_RADIUS


def _ball_scene(seed: int) -> np.ndarray:
    pts, _ = sv.view_cloud(sv.CAMERA0, np.random.default_rng(seed), with_ground=False,
                                with_neighbours=False)
    return pts


def test_single_cap_centre_and_radius() -> None:
    rng = np.random.default_rng(0)
    centre = np.array([0.3, -0.1, 0.8])
    cap = sv.sphere_cap(centre, R, sv.CAMERA0, rng, noise=0.0015)
    balls = detect_balls(cap, R, CFG, rng_seed=0)
    assert len(balls) == 1
    b = balls[0]
    assert np.linalg.norm(b.centre - centre) < 0.001
    assert abs(b.radius_fit - R) < 0.05 * R
    assert b.rms < 0.0025 and b.coverage > 0.9 and b.inliers > 300


def test_three_balls_among_the_tree_and_stands() -> None:
    pts = _ball_scene(3)
    balls = detect_balls(pts, R, CFG, rng_seed=1)
    assert len(balls) == 3
    found = np.array([b.centre for b in balls])
    err = np.linalg.norm(found[:, None] - sv.BALL_CENTRES[None], axis=2).min(axis=1)
    assert np.all(err < 0.001)
    assert [b.score for b in balls] == sorted((b.score for b in balls), reverse=True)


@pytest.mark.parametrize(
    "what",
    ["cylinder_same_radius", "trunk", "stand", "plane", "scatter", "wrong_radius"],
)
def test_non_balls_are_rejected(what: str) -> None:
    rng = np.random.default_rng(5)
    cam = sv.CAMERA0
    z0, z1 = np.array([0.2, 0.0, 0.2]), np.array([0.2, 0.0, 1.2])
    if what == "cylinder_same_radius":
        pts = sv.cylinder(z0, z1, R, cam, rng)
    elif what == "trunk":
        pts = sv.cylinder(z0, z1, 0.04, cam, rng)
    elif what == "stand":
        pts = sv.cylinder(z0, z1, 0.012, cam, rng)
    elif what == "plane":
        x, z = rng.uniform(-0.4, 0.4, (2, 30000))
        pts = np.column_stack([x, np.full_like(x, 0.3), z + 0.8])
        pts[:, 1] += 0.0015 * rng.standard_normal(len(x))
    elif what == "scatter":
        pts = rng.uniform([-0.3, -0.3, 0.5], [0.3, 0.3, 1.1], (20000, 3))
    else:
        pts = sv.sphere_cap(np.array([0.2, 0.0, 0.8]), 1.5 * R, cam, rng)
    assert detect_balls(pts, R, CFG, rng_seed=0) == []


def test_at_most_max_balls_are_returned() -> None:
    rng = np.random.default_rng(8)
    centres = [np.array([x, 0.0, 0.8]) for x in (-0.6, -0.3, 0.0, 0.3, 0.6)]
    pts = np.concatenate([sv.sphere_cap(c, R, sv.CAMERA0, rng) for c in centres])
    assert len(detect_balls(pts, R, CFG, 0)) == 5
    assert len(detect_balls(pts, R, SphereDetectionConfig(max_balls=2), 0)) == 2


def test_detection_is_deterministic_with_a_seed() -> None:
    pts = _ball_scene(4)
    cfg = SphereDetectionConfig(max_vote_points=5000)  # forces the seeded subset
    a = detect_balls(pts, R, cfg, rng_seed=9)
    b = detect_balls(pts, R, cfg, rng_seed=9)
    assert len(a) == 3
    assert all(np.array_equal(x.centre, y.centre) for x, y in zip(a, b, strict=True))


def test_invalid_radius_raises() -> None:
    with pytest.raises(ValueError):
        detect_balls(np.zeros((10, 3)), 0.0, CFG)
