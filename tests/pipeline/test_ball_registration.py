"""Ball triangles: matching by side lengths, ambiguity, Kabsch, platform fallback."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.station_pose import rotation_about_vertical_axis
from pipeline.ball_registration import (
    ball_residuals,
    kabsch,
    match_ball_triangles,
    platform_transform,
    rotation_angle_between,
    transform_points,
)
from tests.pipeline import synthetic_views as sv


def _random_rigid(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    q *= np.sign(np.linalg.det(q))
    t = np.eye(4)
    t[:3, :3] = q
    t[:3, 3] = rng.uniform(-1, 1, 3)
    return t


def test_kabsch_recovers_a_rigid_transform() -> None:
    rng = np.random.default_rng(0)
    t = _random_rigid(rng)
    src = rng.uniform(-1, 1, (10, 3))
    est = kabsch(src, transform_points(t, src))
    assert np.allclose(est, t, atol=1e-10)


def test_kabsch_never_returns_a_reflection() -> None:
    # Four points off one plane: only a reflection maps them onto their mirror image
    # (three points always span a plane, and a half-turn about it mirrors them).
    src = np.vstack([sv.BALL_CENTRES, [[0.1, 0.2, 1.6]]])
    mirrored = src * [-1.0, 1.0, 1.0]
    est = kabsch(src, mirrored)
    assert np.linalg.det(est[:3, :3]) == pytest.approx(1.0)
    assert ball_residuals(est, src, mirrored).max() > 0.01


def test_scalene_triangle_is_matched_through_shuffled_noisy_centres() -> None:
    rng = np.random.default_rng(1)
    t = sv.true_180_transform()
    dst = sv.BALL_CENTRES
    src = transform_points(np.linalg.inv(t), dst)[[2, 0, 1]]
    src += 0.0005 * rng.standard_normal(src.shape)
    m = match_ball_triangles(src, dst, tol=0.01)
    assert m is not None
    assert dict(zip(m.src, m.dst, strict=True)) == {0: 2, 1: 0, 2: 1}
    assert m.side_error < 0.002 and m.runner_up_error > 0.02
    est = kabsch(src[list(m.src)], dst[list(m.dst)])
    assert ball_residuals(est, src[list(m.src)], dst[list(m.dst)]).max() < 0.002
    assert np.degrees(rotation_angle_between(est, t)) < 0.1


@pytest.mark.parametrize("shape", ["equilateral", "isosceles"])
def test_symmetric_triangles_are_rejected_as_ambiguous(shape: str) -> None:
    if shape == "equilateral":
        ang = np.radians([90.0, 210.0, 330.0])
        tri = np.column_stack([np.cos(ang), np.sin(ang), [0.7, 0.7, 0.7]])
    else:
        tri = np.array([[1.0, 0.0, 0.7], [-1.0, 0.0, 0.7], [0.0, 0.9, 0.8]])
    src = transform_points(np.linalg.inv(sv.true_180_transform()), tri)
    assert match_ball_triangles(src, tri, tol=0.01) is None


def test_triangles_of_different_shape_do_not_match() -> None:
    other = sv.BALL_CENTRES + np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert match_ball_triangles(sv.BALL_CENTRES, other, tol=0.01) is None


def test_a_spurious_fourth_ball_does_not_break_the_match() -> None:
    dst = np.vstack([sv.BALL_CENTRES, [[0.1, 0.2, 1.4]]])
    src = transform_points(np.linalg.inv(sv.true_180_transform()), sv.BALL_CENTRES)
    m = match_ball_triangles(src, dst, tol=0.01)
    assert m is not None and dict(zip(m.src, m.dst, strict=True)) == {0: 0, 1: 1, 2: 2}


def test_platform_transform_is_the_nominal_rotation_about_the_axis() -> None:
    t = platform_transform(np.pi, (0.004, -0.002))
    assert np.allclose(t, rotation_about_vertical_axis(np.pi, (0.004, -0.002)))
    assert np.allclose(transform_points(t, np.array([[0.004, -0.002, 1.0]])),
                       [[0.004, -0.002, 1.0]])
    assert np.allclose(transform_points(t, np.array([[1.0, 0.0, 0.0]]))[0, :2],
                       [-1.0 + 0.008, -0.004])
