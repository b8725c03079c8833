"""Fine registration: curvature, gated ICP, the thin-branch caution, acceptance rule."""

from __future__ import annotations

import numpy as np

from pipeline.ball_registration import transform_points
from pipeline.fine_registration import (
    FineRegistrationConfig,
    FineResult,
    Overlap,
    choose_registration,
    fine_register,
)
from pipeline.local_surface import local_surface, orient_towards
from tests.pipeline import synthetic_views as sv


def _small_motion(angle_deg: float, axis: np.ndarray, shift: np.ndarray) -> np.ndarray:
    a = np.radians(angle_deg)
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    t = np.eye(4)
    t[:3, :3] = np.eye(3) + np.sin(a) * kx + (1 - np.cos(a)) * kx @ kx
    t[:3, 3] = shift
    return t


def _bumpy_patch(rng: np.random.Generator, n: int = 12000) -> np.ndarray:
    """A surface seen by both cameras (both above it): a genuine shared overlap."""
    x, y = rng.uniform(-0.5, 0.5, (2, n))
    z = 0.05 * np.sin(6 * x) * np.cos(5 * y) + 0.03 * np.cos(9 * y)
    return np.column_stack([x, y, z + 1.0 + 0.0015 * rng.standard_normal(n)])


def test_curvature_is_low_on_planes_and_higher_on_thin_branches() -> None:
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-0.2, 0.2, (2, 4000))
    plane = np.column_stack([x, y, 0.0005 * rng.standard_normal(4000)])
    surf = local_surface(plane, 16)
    assert np.median(surf.curvature) < 0.01
    assert np.all(np.abs(np.abs(surf.normals[:, 2]) - 1.0) < 0.05)
    up = orient_towards(plane, surf.normals, np.array([0.0, 0.0, 2.0]))
    assert np.all(up[:, 2] > 0)
    branch = sv.cylinder(np.zeros(3), np.array([0.0, 0.0, 0.5]), 0.008, sv.CAMERA0, rng)
    assert np.median(local_surface(branch, 16).curvature) > 3 * np.median(surf.curvature)


def test_icp_converges_on_a_shared_surface_with_both_metrics() -> None:
    rng = np.random.default_rng(1)
    target, source_true = _bumpy_patch(rng, 30000), _bumpy_patch(rng, 30000)
    motion = _small_motion(0.5, np.array([0.3, -0.5, 1.0]), np.array([0.004, -0.003, 0.002]))
    source = transform_points(np.linalg.inv(motion), source_true)  # truth: `motion`
    start = sv.displacement(np.eye(4), motion, source)
    cam = np.array([0.0, 0.0, 3.0])
    plane = fine_register(source, target, np.eye(4), FineRegistrationConfig(), cam, cam)
    err = sv.displacement(plane.transform, motion, source)
    assert start.max() > 0.009 and err.mean() < 0.001 and err.max() < 0.0015
    assert plane.after.rmse < plane.before.rmse and plane.converged
    # Point-to-point converges slowly and is biased by the ~5 mm sampling: it improves,
    # but less (one reason point-to-plane is the default).
    cfg = FineRegistrationConfig(metric="point_to_point", max_iterations=60)
    point = fine_register(source, target, np.eye(4), cfg, cam, cam)
    assert sv.displacement(point.transform, motion, source).mean() < 0.5 * start.mean()


def _half_cylinders(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Thin horizontal branches seen from -y (front halves) and from +y (back halves)."""
    cam_back = np.array([0.0, 2.0, 0.9])
    front, back = [], []
    for z, az in ((1.0, 0.0), (1.2, 30.0), (1.4, -40.0), (0.8, 60.0)):
        d = np.array([np.cos(np.radians(az)), np.sin(np.radians(az)), 0.3])
        p0, p1 = np.array([0.0, 0.0, z]) - 0.4 * d, np.array([0.0, 0.0, z]) + 0.4 * d
        front.append(sv.cylinder(p0, p1, 0.01, sv.CAMERA0, rng))
        back.append(sv.cylinder(p0, p1, 0.01, cam_back, rng))
    return np.concatenate(front), np.concatenate(back)


def test_thin_branches_seen_from_both_sides_are_not_pulled_together() -> None:
    rng = np.random.default_rng(2)
    front, back = _half_cylinders(rng)
    cam_back = np.array([0.0, 2.0, 0.9])
    # Plain point-to-point ICP, no normal or curvature gate: the halves collapse.
    plain = FineRegistrationConfig(metric="point_to_point", normal_gate_deg=180.0,
                                   curvature_tolerance=1.0)
    res = fine_register(back, front, np.eye(4), plain, cam_back, sv.CAMERA0)
    assert sv.displacement(res.transform, np.eye(4), back).mean() > 0.004
    # The default gates (normals facing their cameras must agree) leave them in place.
    gated = fine_register(back, front, np.eye(4), FineRegistrationConfig(), cam_back,
                          sv.CAMERA0)
    assert sv.displacement(gated.transform, np.eye(4), back).max() < 0.0005


def _fine(before: float, after: float, t: np.ndarray, note: str = "") -> FineResult:
    return FineResult(t, np.eye(4), 500, 10, True, Overlap(before, 600), Overlap(after, 620),
                      note)


def test_choose_registration_keeps_only_improvements() -> None:
    cfg = FineRegistrationConfig()
    balls = sv.BALL_CENTRES
    nudge = _small_motion(0.02, np.array([0.0, 0.0, 1.0]), np.zeros(3))
    far = _small_motion(0.5, np.array([0.0, 0.0, 1.0]), np.zeros(3))

    kept = choose_registration(np.eye(4), _fine(0.002, 0.0015, nudge), balls, balls, cfg)
    assert kept.used_fine and np.array_equal(kept.transform, nudge)

    worse = choose_registration(np.eye(4), _fine(0.002, 0.0021, nudge), balls, balls, cfg)
    assert not worse.used_fine and "not improved" in worse.reason

    apart = choose_registration(np.eye(4), _fine(0.002, 0.001, far), balls, balls, cfg)
    assert not apart.used_fine and "balls apart" in apart.reason
    assert np.array_equal(apart.transform, np.eye(4))

    failed = choose_registration(np.eye(4), _fine(0.002, 0.002, np.eye(4), "only 3 pairs"),
                                 balls, balls, cfg)
    assert not failed.used_fine and "only 3 pairs" in failed.reason
    assert not choose_registration(np.eye(4), None, balls, balls, cfg).used_fine


def test_fine_register_is_deterministic() -> None:
    rng = np.random.default_rng(3)
    target, source = _bumpy_patch(rng), _bumpy_patch(rng)
    cam = np.array([0.0, 0.0, 3.0])
    cfg = FineRegistrationConfig(max_source_points=3000)
    a = fine_register(source, target, np.eye(4), cfg, cam, cam, seed=5)
    b = fine_register(source, target, np.eye(4), cfg, cam, cam, seed=5)
    assert np.array_equal(a.transform, b.transform) and a.pairs == b.pairs
