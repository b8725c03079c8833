"""Registration against the true transform on synthetic two-view scans that the ball
triangle alone cannot settle: near-isosceles triangles, a fourth ball, a ball hidden in
one view, balls missing (the platform fallback and its refinement)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.axis_refinement import AxisRefinementConfig
from pipeline.ball_registration import platform_transform
from pipeline.registration import RegistrationConfig, RegistrationResult
from tests.pipeline import registered_views as rv
from tests.pipeline import synthetic_views as sv

# On the worker that holds the registered_views cache (tests/conftest.py, docs/testing.md).
pytestmark = pytest.mark.xdist_group("registered_views")

FOURTH_BALL = np.array([[0.2, 0.9, 0.9]])


def _register(tv: sv.TwoViews, config: RegistrationConfig | None = None
              ) -> RegistrationResult:
    # Cleaned and registered once per scene and configuration (rv): tests that share a
    # scene below share its registrations.
    return rv.register(tv, config)


def _tree_error(tv: sv.TwoViews, res: RegistrationResult) -> np.ndarray:
    return sv.displacement(res.transform, tv.true_transform,
                           tv.view180[tv.labels180 == sv.TREE])


def _pairs_are_true(tv: sv.TwoViews, res: RegistrationResult) -> bool:
    """Every chosen pair is the same physical ball (the truth puts them together)."""
    for i, j in res.ball_pairs:
        moved = sv.apply(tv.true_transform, res.balls_view180[j].centre[None])[0]
        if np.linalg.norm(moved - res.balls_view0[i].centre) > 0.002:
            return False
    return True


@pytest.mark.parametrize("difference", [0.006, 0.020])
def test_a_near_isosceles_triangle_registers_by_the_balls(difference: float) -> None:
    tv = sv.two_views(31, balls=sv.near_isosceles_balls(difference))
    res = _register(tv)
    assert res.method.startswith("balls"), res.notes
    assert len(res.ball_pairs) == 3 and _pairs_are_true(tv, res)
    assert _tree_error(tv, res).max() < 0.0005
    # Three balls: the Kabsch residual is the triangle misfit, not an accuracy figure.
    assert 0.0 < res.triangle_misfit < 0.0005
    assert res.leave_one_out_errors.size == 0 and np.isnan(res.leave_one_out_max)
    assert any("triangle misfit" in n for n in res.notes)


def test_a_fourth_ball_is_used_and_gives_the_leave_one_out_error() -> None:
    tv = sv.two_views(32, balls=np.vstack([sv.BALL_CENTRES, FOURTH_BALL]))
    res = _register(tv)
    assert res.method.startswith("balls") and len(res.ball_pairs) == 4
    assert _pairs_are_true(tv, res)
    err = _tree_error(tv, res)
    assert err.max() < 0.0005
    loo = res.leave_one_out_errors
    assert loo.shape == (4,) and np.all(loo > 0.0)
    # The honest figure: larger than the fit's own residuals, same order as the truth.
    assert res.ball_residuals.max() < loo.max() < 0.001
    assert loo.max() > 0.3 * err.mean()
    record = res.as_record()
    assert record["accuracy"] == "leave_one_out_max_m"
    assert record["leave_one_out_max_m"] == pytest.approx(loo.max())
    assert record["triangle_misfit_m"] is None


def test_a_ball_hidden_in_one_view_registers_by_the_two_left_and_the_axis() -> None:
    truth = sv.true_180_transform(0.7, (0.002, 0.003))
    tv = rv.two_views(33, true_transform=truth, hidden_in_180=(1,))
    res = _register(tv)
    assert res.fallback_reason == "" and res.path == "two balls + axis"
    assert res.method == "balls2+axis" and len(res.ball_pairs) == 2
    assert _pairs_are_true(tv, res) and res.refinement is None
    assert any(n.startswith("only 2 balls found in view 180: registered by 2 balls")
               for n in res.notes)
    nominal = sv.displacement(platform_transform(np.pi), truth,
                              tv.view180[tv.labels180 == sv.TREE])
    assert nominal.mean() > 0.005  # what the platform alone would leave
    err = _tree_error(tv, res)
    assert err.max() <= 0.001
    assert err.mean() <= res.estimated_error <= 0.003  # one sigma, from 0.3 mm centres
    record = res.as_record()
    assert record["path"] == "two balls + axis" and record["two_balls"]["used"]
    assert record["estimated_error_m"] == pytest.approx(res.estimated_error)
    # the platform's tilt, which two balls cannot see, is in the estimate: 0.03 deg at
    # the tree's RMS distance from the balls (about 0.5-1 m) is 0.3-0.5 mm
    own, tilt = record["two_balls"]["estimated_error_m"], record["two_balls"]["tilt_error_m"]
    assert 0.0002 < tilt < 0.0006
    assert res.estimated_error == pytest.approx(np.hypot(own, tilt))
    assert any("the platform's tilt" in n for n in res.notes)


def test_without_the_two_ball_path_the_hidden_ball_falls_back_to_the_cylinders() -> None:
    truth = sv.true_180_transform(0.7, (0.002, 0.003))
    tv = rv.two_views(33, true_transform=truth, hidden_in_180=(1,))
    res = _register(tv, RegistrationConfig(two_balls=False))
    assert res.fallback_reason == "only 2 balls found in view 180"
    assert res.path == "fallback refined" and res.method == "platform+refined"
    assert res.refinement is not None and res.refinement.anchors == 0
    assert _tree_error(tv, res).mean() <= 0.002


@pytest.mark.parametrize(("angle_deg", "offset"), [(0.8, (0.003, -0.004)),
                                                   (-0.6, (-0.004, 0.002))])
def test_balls_missing_the_stands_and_trunk_refine_the_fallback(
        angle_deg: float, offset: tuple[float, float]) -> None:
    truth = sv.true_180_transform(angle_deg, offset)
    tv = sv.two_views(34, true_transform=truth, with_balls=False)
    res = _register(tv)
    assert res.fallback_reason == "only 0 balls found in view 0"
    assert res.method == "platform+refined"
    ref = res.refinement
    assert ref is not None and ref.angle_estimated and ref.cylinders >= 3
    assert abs(np.degrees(ref.angle_correction_rad) - angle_deg) < 0.1
    err = _tree_error(tv, res)
    assert err.mean() <= 0.002 and err.max() <= 0.003
    assert any(n.startswith("fallback refined") for n in res.notes)


NO_BRANCHES = RegistrationConfig(fallback=AxisRefinementConfig(crown_segments=False))
BAND_ONLY = RegistrationConfig(fallback=AxisRefinementConfig(crown_always=False))


def test_with_only_the_trunk_the_branches_give_the_angle() -> None:
    truth = sv.true_180_transform(0.8, (0.003, -0.004))
    tv = rv.two_views(35, np.zeros((0, 3)), true_transform=truth)
    res = _register(tv)
    ref = res.refinement
    assert ref is not None and ref.used and ref.angle_estimated
    assert ref.confidence == "branches" and ref.branch_pieces >= 3
    assert abs(np.degrees(ref.angle_correction_rad) - 0.8) < 0.1
    err = _tree_error(tv, res)
    assert err.mean() <= 0.002 and err.max() <= 0.003
    # A bound on the worst point: the along-view error it cannot see is in it.
    assert err.max() <= ref.estimated_error
    assert ref.estimated_error >= AxisRefinementConfig().systematic_error
    assert any("branch pieces" in n for n in res.notes)
    assert res.as_record()["refinement"]["branch_pieces"] == ref.branch_pieces


def test_with_only_the_trunk_and_no_branches_the_angle_is_not_claimed() -> None:
    truth = sv.true_180_transform(0.8, (0.003, -0.004))
    tv = rv.two_views(35, np.zeros((0, 3)), true_transform=truth)
    res = _register(tv, NO_BRANCHES)
    ref = res.refinement
    assert ref is not None and ref.used and not ref.angle_estimated
    assert ref.angle_correction_rad == 0.0
    assert any("angle not observable" in n for n in res.notes)
    tree = tv.view180[tv.labels180 == sv.TREE]
    nominal = sv.displacement(platform_transform(np.pi), truth, tree)
    assert _tree_error(tv, res).mean() < 0.5 * nominal.mean()  # the offset part is gone


def test_ignoring_the_balls_forces_the_fallback_and_says_so() -> None:
    truth = sv.true_180_transform(0.6, (0.003, -0.002))
    tv = sv.two_views(36, true_transform=truth)
    res = _register(tv, RegistrationConfig(use_balls=False))
    assert res.fallback_reason.startswith("the balls are ignored")
    assert res.method == "platform+refined" and res.ball_pairs == ()
    assert res.refinement is not None and res.refinement.anchors == 0
    assert _tree_error(tv, res).max() <= 0.003
    assert res.as_record()["fallback_reason"] == res.fallback_reason


def _stands_pulled_toward_the_camera(tv: sv.TwoViews, by: float) -> sv.TwoViews:
    """Each view's half of every stand `by` closer to its camera (the lost grazing edges
    of a thin cylinder: its radius fits small, its centre moves toward the camera)."""
    def pull(points: np.ndarray, labels: np.ndarray) -> np.ndarray:
        out = points.copy()
        ray = out[labels == sv.STAND] - sv.CAMERA0  # both input frames see from CAMERA0
        out[labels == sv.STAND] -= by * ray / np.linalg.norm(ray, axis=1)[:, None]
        return out
    return sv.TwoViews(pull(tv.view0, tv.labels0), tv.labels0,
                       pull(tv.view180, tv.labels180), tv.labels180, tv.true_transform)


def test_the_stands_depth_bias_is_taken_up_and_the_shift_comes_from_the_trunk() -> None:
    truth = sv.true_180_transform(0.7, (0.003, -0.003))
    tv = _stands_pulled_toward_the_camera(
        sv.two_views(37, true_transform=truth, with_balls=False), 0.0015)
    before = _register(tv, RegistrationConfig(fallback=AxisRefinementConfig(
        depth_bias=False, shift_from_axis=False, crown_always=False)))  # as it was
    res = _register(tv, BAND_ONLY)  # the shift from the trunk: no branch pieces
    ref = res.refinement
    assert ref is not None and ref.used and ref.angle_estimated
    assert abs(np.degrees(ref.angle_correction_rad) - 0.7) < 0.05
    # Both halves too close to their cameras: the moving one must come back toward the
    # fixed one (negative bias).
    assert ref.depth_bias < -0.0003
    err, err_before = _tree_error(tv, res), _tree_error(tv, before)
    assert err_before.mean() > 0.0018  # the stands' bias went into the shift
    assert err.mean() <= 0.001 and err.max() <= 0.0015
    assert before.refinement is not None and np.isnan(before.refinement.depth_bias)
    # The result says how good it thinks it is: a bound the truth stays under.
    assert ref.confidence == "refined" and err.max() <= ref.estimated_error
    # With the branch pieces (the default) the shift is the joint fit's: these synthetic
    # pieces lack the stands' bias, so it is worse here (1.7 mm mean), but within its
    # bound; the band gave the angle, so the pieces do not make it "branches".
    default = _register(tv)
    full = default.refinement
    assert full is not None and full.confidence == "refined" and full.branch_pieces >= 3
    assert _tree_error(tv, default).max() <= full.estimated_error
    record = res.as_record()["refinement"]
    assert record["estimated_error_m"] == pytest.approx(ref.estimated_error)
    assert record["depth_bias_m"] == pytest.approx(ref.depth_bias)
    assert record["confidence"] == "refined"


def test_a_shift_only_refinement_claims_no_error_figure() -> None:
    truth = sv.true_180_transform(0.8, (0.003, -0.004))
    tv = rv.two_views(35, np.zeros((0, 3)), true_transform=truth)
    ref = _register(tv, NO_BRANCHES).refinement
    assert ref is not None and ref.confidence == "shift only"
    assert np.isnan(ref.estimated_error) and np.isnan(ref.depth_bias)


def _square_post(tv: sv.TwoViews, centre_xy: tuple[float, float], half: float = 0.05,
                 seed: int = 0) -> sv.TwoViews:
    """A square trellis post (from the ground to 1.2 m) added to both views: each camera
    sees its faces that face it, sampled at ~2 mm with 1.5 mm range noise."""
    rng = np.random.default_rng(seed)

    def faces(camera: np.ndarray, to_input: np.ndarray) -> np.ndarray:
        pts = []
        for normal in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)):
            n = np.array([*normal, 0.0])
            centre = np.array([*centre_xy, 0.6]) + half * n
            if (camera - centre) @ n <= 0.1 * np.linalg.norm(camera - centre):
                continue  # faces away (or grazing)
            along = np.array([-n[1], n[0], 0.0])
            k = 3000
            p = (centre + rng.uniform(-half, half, (k, 1)) * along
                 + rng.uniform(-0.6, 0.6, (k, 1)) * np.array([0.0, 0.0, 1.0]))
            ray = p - camera
            ray /= np.linalg.norm(ray, axis=1)[:, None]
            pts.append(p + 0.0015 * rng.standard_normal((k, 1)) * ray)
        world = np.vstack(pts)
        return world @ to_input[:3, :3].T + to_input[:3, 3]

    cam180 = (tv.true_transform @ np.append(sv.CAMERA0, 1.0))[:3]
    p0 = faces(sv.CAMERA0, np.eye(4))
    p180 = faces(cam180, np.linalg.inv(tv.true_transform))
    return sv.TwoViews(np.vstack([tv.view0, p0]),
                       np.concatenate([tv.labels0, np.full(len(p0), sv.NEIGHBOUR)]),
                       np.vstack([tv.view180, p180]),
                       np.concatenate([tv.labels180, np.full(len(p180), sv.NEIGHBOUR)]),
                       tv.true_transform)


def test_a_square_post_off_the_axis_is_dropped_and_does_not_turn_the_angle() -> None:
    truth = sv.true_180_transform(-0.6, (0.002, 0.003))
    tv = _square_post(sv.two_views(38, true_transform=truth, with_balls=False),
                      (0.45, -0.35), half=0.05)
    loose = _register(tv, RegistrationConfig(fallback=AxisRefinementConfig(
        max_off_axis_fit_rms=0.004, crown_always=False)))  # the post kept, as before
    res = _register(tv, BAND_ONLY)  # the low band's cylinders alone
    ref = res.refinement
    assert ref is not None and ref.used and ref.angle_estimated
    assert ref.cylinders == 4  # trunk and three stands; the post went
    assert abs(np.degrees(ref.angle_correction_rad) + 0.6) < 0.05
    err = _tree_error(tv, res)
    assert err.mean() <= 0.001 and err.max() <= 0.0015
    # With the old 4 mm limit the post stays in (this ideal box happens to fit the
    # truth anyway; the simulator's posts turned the angle by 2-7 deg).
    assert loose.refinement is not None and loose.refinement.cylinders == 5


@pytest.mark.parametrize(("stand_xy", "confidence"), [((0.0, 0.8), "weak angle"),
                                                      ((0.8, -0.35), "shift only")])
def test_one_stand_gives_the_angle_only_when_it_lies_along_the_view(
        stand_xy: tuple[float, float], confidence: str) -> None:
    truth = sv.true_180_transform(0.7, (0.003, -0.002))
    tv = sv.two_views(39, balls=np.array([[*stand_xy, 0.7]]), true_transform=truth,
                      with_balls=False)
    res = _register(tv, NO_BRANCHES)  # the low band alone
    ref = res.refinement
    assert ref is not None and ref.used and ref.confidence == confidence
    err = _tree_error(tv, res)
    if confidence == "weak angle":  # the turn moves it across the view: seen unbiased
        assert abs(np.degrees(ref.angle_correction_rad) - 0.7) < 0.1
        assert err.mean() <= 0.002 and np.isfinite(ref.estimated_error)
    else:  # here the turn moves it along the (perspective) view: not claimed
        assert not ref.angle_estimated and np.isnan(ref.estimated_error)
