"""Ball correspondence (measured centre errors + the platform prior), Kabsch,
leave-one-out error, platform transform."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.station_pose import rotation_about_vertical_axis
from pipeline.ball_registration import (
    BallMatchConfig,
    MatchOutcome,
    Prior,
    ball_residuals,
    centre_errors,
    kabsch,
    leave_one_out_errors,
    match_balls,
    platform_prior,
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


NOMINAL = platform_transform(np.pi)
PRIOR = platform_prior(NOMINAL, np.radians(3.0), 0.05)
CFG = BallMatchConfig()
SIGMA = 0.0002  # centre noise of these tests, metres (a sphere fit gives 0.1-0.3 mm)


def _seen_from_180(balls: np.ndarray, rng: np.random.Generator,
                   order: list[int] | None = None) -> np.ndarray:
    """The balls as the 180 deg view has them (its input frame), shuffled, noisy."""
    src = transform_points(np.linalg.inv(sv.true_180_transform()), balls)
    src = src[order] if order is not None else src
    return src + SIGMA * rng.standard_normal(src.shape)


def _errors(n: int) -> np.ndarray:
    return centre_errors([SIGMA] * n, n, CFG)


def _match(src: np.ndarray, dst: np.ndarray, prior: Prior = PRIOR) -> MatchOutcome:
    return match_balls(src, dst, _errors(len(src)), _errors(len(dst)), CFG, prior)


def test_scalene_triangle_is_matched_through_shuffled_noisy_centres() -> None:
    rng = np.random.default_rng(1)
    dst = sv.BALL_CENTRES + SIGMA * rng.standard_normal((3, 3))
    src = _seen_from_180(sv.BALL_CENTRES, rng, [2, 0, 1])
    m = _match(src, dst).match
    assert m is not None
    assert dict(m.pairs) == {0: 2, 1: 0, 2: 1}
    assert m.residuals.max() < 0.001
    assert np.degrees(rotation_angle_between(m.transform, sv.true_180_transform())) < 0.1


@pytest.mark.parametrize("difference", [0.006, 0.010, 0.020])
def test_near_isosceles_triangles_are_matched(difference: float) -> None:
    # The long sides differ by 6-20 mm: under the old fixed 2 cm gap this was "ambiguous";
    # against 0.2 mm centre errors and the platform's rotation it is not.
    rng = np.random.default_rng(2)
    balls = sv.near_isosceles_balls(difference)
    sides = np.linalg.norm(balls[[1, 2, 0]] - balls[[2, 0, 1]], axis=1)
    assert abs(sides[1] - sides[2]) == pytest.approx(difference, abs=1e-9)
    for order in ([0, 1, 2], [1, 2, 0], [2, 1, 0]):
        out = _match(_seen_from_180(balls, rng, order), balls)
        assert out.match is not None, out.reason
        assert dict(out.match.pairs) == {k: order[k] for k in range(3)}


def test_even_an_equilateral_triangle_is_told_apart_by_the_platform_prior() -> None:
    ang = np.radians([90.0, 210.0, 330.0])
    tri = np.column_stack([0.95 * np.cos(ang), 0.95 * np.sin(ang), [0.7, 0.7, 0.7]])
    rng = np.random.default_rng(3)
    out = _match(_seen_from_180(tri, rng, [1, 2, 0]), tri)
    assert out.match is not None and dict(out.match.pairs) == {0: 1, 1: 2, 2: 0}
    # Without the prior the three turns fit the same: refused, with the reason.
    any_turn = _match(_seen_from_180(tri, rng, [1, 2, 0]), tri, lambda t, s, d: 0.0)
    assert any_turn.match is None and "equally well" in any_turn.reason


def test_no_correspondence_agreeing_with_the_platform_is_a_fallback_with_a_reason() -> None:
    rng = np.random.default_rng(4)
    src = _seen_from_180(sv.BALL_CENTRES, rng)
    wrong = platform_prior(platform_transform(np.pi / 2), np.radians(3.0), 0.05)
    out = _match(src, sv.BALL_CENTRES, wrong)
    assert out.match is None and "agrees with the platform" in out.reason


def test_triangles_of_different_shape_do_not_match() -> None:
    other = sv.BALL_CENTRES + np.array([[0.0, 0.0, 0.0], [0.005, 0.0, 0.0], [0.0, 0.0, 0.0]])
    src = _seen_from_180(sv.BALL_CENTRES, np.random.default_rng(5))
    out = _match(src, other)
    assert out.match is None and "side lengths" in out.reason


def test_a_spurious_fourth_ball_does_not_break_the_match() -> None:
    dst = np.vstack([sv.BALL_CENTRES, [[0.1, 0.2, 1.4]]])
    src = _seen_from_180(sv.BALL_CENTRES, np.random.default_rng(6))
    m = _match(src, dst).match
    assert m is not None and dict(m.pairs) == {0: 0, 1: 1, 2: 2}


def test_four_balls_are_all_used_and_give_a_leave_one_out_error() -> None:
    rng = np.random.default_rng(7)
    balls = np.vstack([sv.BALL_CENTRES, [[0.2, 0.9, 0.9]]])
    dst = balls + SIGMA * rng.standard_normal(balls.shape)
    src = _seen_from_180(balls, rng, [3, 1, 0, 2])
    m = _match(src, dst).match
    assert m is not None and dict(m.pairs) == {0: 3, 1: 1, 2: 0, 3: 2}
    s = src[[p[0] for p in m.pairs]]
    d = dst[[p[1] for p in m.pairs]]
    loo = leave_one_out_errors(s, d)
    assert loo.shape == (4,)
    # Each left-out ball is predicted from three others: a few times the centre noise.
    assert 0.0 < loo.max() < 10 * SIGMA
    assert loo.max() > m.residuals.max()  # the residual flatters; LOO does not
    # A ball moved by 3 mm in one view is caught by the left-out error...
    d_bad = d.copy()
    d_bad[0] += [0.003, 0.0, 0.0]
    assert leave_one_out_errors(s, d_bad)[0] > 0.002
    # ...and the matcher keeps the three that agree instead of all four.
    dst_bad = dst.copy()
    dst_bad[3] += [0.003, 0.0, 0.0]
    m3 = _match(src, dst_bad).match
    assert m3 is not None and len(m3.pairs) == 3 and (0, 3) not in m3.pairs
    assert leave_one_out_errors(s[:3], d[:3]).size == 0  # 3 balls: no LOO figure


def test_centre_errors_never_go_below_the_floor() -> None:
    e = centre_errors([0.00001, 0.001, float("nan")], 3, CFG)
    assert e[0] == CFG.centre_error_floor and e[1] == 0.001 and e[2] == 1.0


def test_platform_transform_is_the_nominal_rotation_about_the_axis() -> None:
    t = platform_transform(np.pi, (0.004, -0.002))
    assert np.allclose(t, rotation_about_vertical_axis(np.pi, (0.004, -0.002)))
    assert np.allclose(transform_points(t, np.array([[0.004, -0.002, 1.0]])),
                       [[0.004, -0.002, 1.0]])
    assert np.allclose(transform_points(t, np.array([[1.0, 0.0, 0.0]]))[0, :2],
                       [-1.0 + 0.008, -0.004])
