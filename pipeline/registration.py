"""Registration of the 180 deg view onto view 0 (the station frame; identity for view 0).

Steps: balls in each view -> every correspondence of 3 or more balls, judged against the
measured ball-centre errors and the platform's nominal rotation -> Kabsch -> fine ICP,
kept only if it improves agreement. Without a correspondence of three (a ball hidden in
one view), two balls paired by the platform and the calibrated axis give the turn and
offset when they agree with each other. Otherwise the platform's nominal rotation is
refined by a search about the calibrated axis; the result says which path was taken
(`RegistrationResult.path`) and why it fell back.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial import cKDTree

from pipeline.ball_registration import (
    MIN_BALLS,
    BallMatch,
    ball_residuals,
    centre_errors,
    leave_one_out_errors,
    match_balls,
    platform_prior,
    platform_transform,
    rotation_angle_between,
    transform_points,
)
from pipeline.ball_registration_error import ball_registration_error, point_error
from pipeline.ball_tilt_prior import TiltPriorFit, fit_with_tilt_prior
from pipeline.fine_registration import (
    FineRegistrationConfig,
    FineResult,
    Overlap,
    choose_registration,
    fine_register,
    overlap,
    overlap_surfaces,
)
from pipeline.local_surface import as_points
from pipeline.registration_config import RegistrationConfig  # re-exported: the light config module
from pipeline.sphere_detection import BallFit, detect_balls
from pipeline.two_ball_registration import (
    NO_PAIRS,
    TwoBallFit,
    beyond_platform_prior,
    fit_two_balls,
    pair_by_platform,
    rms_lever,
)

if TYPE_CHECKING:
    from pipeline.axis_refinement import AxisRefinement

DEFAULT_CAMERA = (0.0, -2.0, 0.9)  # view-0 camera centre of the default rig, station frame
OVERLAP_NN_GATE = 0.01  # m: nearest neighbours closer than this are the views' overlap
BALL_EXCLUSION = 0.02  # m beyond the radius: ball surfaces left out of the overlap figure


@dataclass(frozen=True)
class RegistrationResult:
    transform: np.ndarray  # 4x4: view-180 points into the station frame
    method: str  # "balls", "balls+fine", "balls+axis", "balls2+axis", "platform", ...
    balls_view0: tuple[BallFit, ...]
    balls_view180: tuple[BallFit, ...]  # centres in the view-180 input frame
    ball_pairs: tuple[tuple[int, int], ...]  # (index in view 0, index in view 180)
    ball_residuals: np.ndarray  # metres, per matched ball, final transform
    coarse_transform: np.ndarray
    overlap_rmse: float  # metres, point-to-plane over the fine stage's pairs (nan: none)
    overlap_pairs: int
    fine: FineResult | None
    notes: tuple[str, ...]
    fallback_reason: str = ""  # why the balls were not used ("" when they were)
    ball_centre_errors_view0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ball_centre_errors_view180: np.ndarray = field(default_factory=lambda: np.zeros(0))
    leave_one_out_errors: np.ndarray = field(default_factory=lambda: np.zeros(0))
    overlap_nn_rmse: float = float("nan")  # metres, nearest neighbours within 1 cm
    overlap_nn_fraction: float = 0.0  # of the moving view's tree points within 1 cm
    refinement: AxisRefinement | None = None
    two_balls: TwoBallFit | None = None  # the two-ball + axis fit, when one was tried
    # 1-sigma error of the tree's points (RMS) of a registration by 3 or more balls, from
    # their centre errors and where they stand (pipeline.ball_registration_error)
    balls_error: float = float("nan")
    # The matched balls refitted about the calibrated axis, the tilt a prior (tried when
    # the free fit's estimated error is over `axis_fit_above_error`; used: "balls+axis")
    axis_fit: TiltPriorFit | None = None
    balls_alone_error: float = float("nan")  # the free fit's estimate when axis_fit was tried
    axis_fit_error: float = float("nan")  # the refit's estimate
    # two balls + axis: the error a tilt of the platform's prior (one sigma) adds, which
    # the two balls cannot see; in quadrature with the balls' own in estimated_error
    two_balls_tilt_error: float = float("nan")

    @property
    def path(self) -> str:
        """Which registration was used: "balls", "two balls + axis", "fallback refined"
        or "fallback nominal"."""
        if self.method.startswith("balls2"):
            return "two balls + axis"
        if self.method.startswith("balls+axis"):
            return "balls + axis"
        if self.method.startswith("balls"):
            return "balls"
        return "fallback refined" if self.method == "platform+refined" else "fallback nominal"

    @property
    def estimated_error(self) -> float:
        """Statistical error of a tree point (metres) where the path gives one: three or
        more balls or two balls + axis (from the centre errors), or a refined fallback;
        nan otherwise."""
        if self.path == "balls":
            return self.balls_error
        if self.path == "two balls + axis" and self.two_balls is not None:
            tilt = self.two_balls_tilt_error if np.isfinite(self.two_balls_tilt_error) else 0.0
            return float(np.hypot(self.two_balls.estimated_error, tilt))
        if self.path == "balls + axis":
            return self.axis_fit_error
        if self.path == "fallback refined" and self.refinement is not None:
            return self.refinement.estimated_error
        return float("nan")

    @property
    def triangle_misfit(self) -> float:
        """RMS ball residual of a 3-ball registration: how well the two triangles agree,
        not how accurate the transform is (nan otherwise)."""
        if len(self.ball_pairs) != MIN_BALLS:
            return float("nan")
        return float(np.sqrt(np.mean(self.ball_residuals**2)))

    @property
    def leave_one_out_max(self) -> float:
        """Worst leave-one-out error (4 or more balls): the honest accuracy figure."""
        return float(self.leave_one_out_errors.max()) if self.leave_one_out_errors.size \
            else float("nan")

    def as_record(self) -> dict[str, Any]:
        """JSON-ready summary for registration.json (the writer adds schema_version)."""
        def num(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        ref, two = self.refinement, self.two_balls
        return {
            "method": self.method,
            "path": self.path,
            "estimated_error_m": num(self.estimated_error),
            "transform": self.transform.tolist(),
            "fallback_reason": self.fallback_reason or None,
            "ball_residuals_m": [float(r) for r in self.ball_residuals],
            "balls_matched": len(self.ball_pairs),
            "triangle_misfit_m": num(self.triangle_misfit),
            "leave_one_out_errors_m": [float(e) for e in self.leave_one_out_errors],
            "leave_one_out_max_m": num(self.leave_one_out_max),
            "accuracy": ("leave_one_out_max_m" if self.leave_one_out_errors.size else
                         "estimated_error_m: from the three balls' centre errors and where "
                         "they stand (the triangle misfit is no accuracy)"
                         if len(self.ball_pairs) == MIN_BALLS and self.path == "balls" else
                         "estimated_error_m: from the balls' centre errors, fitted as a turn "
                         "about the calibrated axis" if self.path == "balls + axis" else
                         "estimated_error_m: from the two balls' centre errors"
                         if self.path == "two balls + axis" else
                         "not measured: no balls; see overlap_nn_rmse_m"),
            "ball_centres_view0": [b.centre.tolist() for b in self.balls_view0],
            "ball_centres_view180": [b.centre.tolist() for b in self.balls_view180],
            "ball_centre_errors_view0_m": [float(e) for e in self.ball_centre_errors_view0],
            "ball_centre_errors_view180_m": [float(e) for e in self.ball_centre_errors_view180],
            "ball_pairs": [list(p) for p in self.ball_pairs],
            "overlap_rmse_m": num(self.overlap_rmse),
            "overlap_pairs": self.overlap_pairs,
            "overlap_nn_rmse_m": num(self.overlap_nn_rmse),
            "overlap_nn_fraction": float(self.overlap_nn_fraction),
            "refinement": None if ref is None else {
                "used": ref.used, "reason": ref.reason,
                "angle_correction_deg": float(np.degrees(ref.angle_correction_rad)),
                "angle_estimated": ref.angle_estimated,
                "shift_xy_m": list(ref.shift_xy), "cylinders": ref.cylinders,
                "balls": ref.anchors,
                "cylinder_fit_rms_m": None if np.isnan(ref.fit_rms) else ref.fit_rms,
                "depth_bias_m": num(ref.depth_bias),
                "estimated_error_m": num(ref.estimated_error),
                "confidence": ref.confidence,
                "branch_pieces": ref.branch_pieces,
            },
            "two_balls": None if two is None else {
                "used": self.path == "two balls + axis", "reason": two.reason,
                "angle_correction_deg": float(np.degrees(two.angle_correction_rad)),
                "shift_xy_m": list(two.shift_xy),
                "horizontal_residuals_m": [float(r) for r in two.residuals],
                "vertical_mismatch_m": [float(z) for z in two.vertical_mismatch],
                "estimated_error_m": num(two.estimated_error),  # the balls' own
                "tilt_error_m": num(self.two_balls_tilt_error),
            },
            "balls_axis_fit": None if self.axis_fit is None else {
                "used": self.path == "balls + axis", "reason": self.axis_fit.reason,
                "consistent": self.axis_fit.consistent,
                "balls_alone_estimated_error_m": num(self.balls_alone_error),
                "estimated_error_m": num(self.axis_fit_error),
                "tilt_deg": float(np.degrees(self.axis_fit.tilt_rad)),
                "chi2": float(self.axis_fit.chi2), "dof": self.axis_fit.dof,
                "ball_residuals_m": [float(r) for r in self.axis_fit.residuals],
            },
            "notes": list(self.notes),
        }


def _match(c0: np.ndarray, c180: np.ndarray, e0: np.ndarray, e180: np.ndarray,
           nominal: np.ndarray, cfg: RegistrationConfig) -> tuple[BallMatch | None, str]:
    """The ball match (view 180 -> view 0), or None and why the platform is used."""
    if not cfg.use_balls:
        return None, "the balls are ignored (registration.use_balls = false)"
    for name, c in (("view 0", c0), ("view 180", c180)):
        if c.shape[0] < MIN_BALLS:
            return None, f"only {c.shape[0]} balls found in {name}"
    prior = platform_prior(nominal, np.radians(cfg.max_angle_from_nominal_deg),
                           cfg.max_offset_from_nominal)
    outcome = match_balls(c180, c0, e180, e0, cfg.matching, prior)
    if outcome.match is None:
        return None, outcome.reason
    m = outcome.match
    if m.residuals.max() > cfg.max_ball_residual:
        return None, (f"ball residual {m.residuals.max() * 1000:.1f} mm exceeds "
                      f"{cfg.max_ball_residual * 1000:.1f} mm")
    return m, ""


def _anchors(c0: np.ndarray, c180: np.ndarray, pairs: tuple[tuple[int, int], ...]
             ) -> tuple[np.ndarray, np.ndarray]:
    """(view-180 centres, view-0 centres) of the pairs: the refinement's anchors."""
    if not pairs:
        return NO_PAIRS
    return c180[[j for _, j in pairs]], c0[[i for i, _ in pairs]]


def _without_balls(points: np.ndarray, centres: np.ndarray, radius: float) -> np.ndarray:
    if centres.shape[0] == 0 or points.shape[0] == 0:
        return points
    d = cKDTree(centres).query(points, k=1)[0]
    return points[d > radius + BALL_EXCLUSION]


def overlap_nn_rmse(moved: np.ndarray, fixed: np.ndarray,
                    gate: float = OVERLAP_NN_GATE) -> tuple[float, float]:
    """(RMS nearest-neighbour distance over the overlapping part, that part's fraction of
    `moved`). The overlap is where a point has a neighbour within `gate`: robust to the
    parts only one view sees."""
    if moved.shape[0] == 0 or fixed.shape[0] == 0:
        return float("nan"), 0.0
    d = cKDTree(fixed).query(moved, k=1, distance_upper_bound=gate)[0]
    near = np.isfinite(d)
    if not near.any():
        return float("nan"), 0.0
    return float(np.sqrt(np.mean(d[near] ** 2))), float(near.mean())


def register_two_views(
    view0_points: np.ndarray,
    view180_points: np.ndarray,
    ball_radius: float,
    nominal_angle_rad: float,
    config: RegistrationConfig,
    seed: int = 0,
    *,
    overlap0: np.ndarray | None = None,
    overlap180: np.ndarray | None = None,
    camera_position: Sequence[float] = DEFAULT_CAMERA,
    workers: int = 1,
) -> RegistrationResult:
    """Transform taking view-180 points (mapped through the nominal view-0 pose) into the
    station frame.

    view*_points: the clouds to search the balls in (pass-through and ground removed,
    balls and stands still there). overlap*: the clouds for the fine stage, the fallback
    refinement and the overlap figures (default: the same clouds). camera_position: the
    view-0 camera centre, station frame (both clouds were mapped through that pose, so it
    is each view's camera in its own input frame). workers: threads for the k-NN queries
    of the ball search and the overlap surfaces (the same result with any number)."""
    p0 = as_points(view0_points, "view0_points")
    p180 = as_points(view180_points, "view180_points")
    o0 = p0 if overlap0 is None else as_points(overlap0, "overlap0")
    o180 = p180 if overlap180 is None else as_points(overlap180, "overlap180")
    cam = np.asarray(camera_position, dtype=float)
    axis = (float(config.platform_axis_xy[0]), float(config.platform_axis_xy[1]))
    nominal = platform_transform(nominal_angle_rad, axis)
    notes: list[str] = []

    b0 = detect_balls(p0, ball_radius, config.spheres, seed, workers)
    b180 = detect_balls(p180, ball_radius, config.spheres, seed + 1, workers)
    c0 = np.array([b.centre for b in b0]).reshape(-1, 3)
    c180 = np.array([b.centre for b in b180]).reshape(-1, 3)
    e0 = centre_errors([b.centre_sigma for b in b0], len(b0), config.matching)
    e180 = centre_errors([b.centre_sigma for b in b180], len(b180), config.matching)
    match, why = _match(c0, c180, e0, e180, nominal, config)

    pairs: tuple[tuple[int, int], ...] = ()
    refinement: AxisRefinement | None = None
    two: TwoBallFit | None = None
    axis_fit: TiltPriorFit | None = None
    alone = refit = float("nan")  # estimated errors: the free ball fit's, the refit's
    tilt_error = float("nan")  # two balls + axis: what the platform's tilt adds
    fine: FineResult | None = None
    src_b = dst_b = None
    platform_pairs: tuple[tuple[int, int], ...] = ()
    if match is None and config.use_balls:
        platform_pairs = pair_by_platform(c180, c0, nominal, config.fallback.anchor_gate)
    if match is not None:
        t_coarse, method = match.transform, "balls"
        pairs = tuple((d, s) for s, d in match.pairs)
        angle = np.degrees(rotation_angle_between(t_coarse, nominal))
        label = "triangle misfit" if len(pairs) == MIN_BALLS else "ball residual"
        notes.append(f"{len(pairs)} balls matched: {label} "
                     f"{np.sqrt(np.mean(match.residuals**2)) * 1000:.2f} mm RMS, rotation "
                     f"{angle:.3f} deg from nominal")
        axis_fit, alone, refit = _about_axis_if_ill_posed(
            c180, c0, e180, e0, pairs, nominal, axis, o180, t_coarse, ball_radius, config)
        if axis_fit is not None:
            notes.append(_axis_fit_note(axis_fit, alone, refit, len(pairs), config))
            if axis_fit.consistent and refit < alone:
                t_coarse, method = axis_fit.transform, "balls+axis"
    elif config.two_balls and len(platform_pairs) >= 2:
        two = fit_two_balls(c180, c0, e180, e0, platform_pairs, nominal, axis,
                            config.matching.gate_sigmas,
                            np.radians(config.max_angle_from_nominal_deg),
                            config.max_offset_from_nominal, rms_lever(o180, nominal, axis))
        if two.consistent:
            t_coarse, method, pairs = two.transform, "balls2+axis", two.pairs
            tilt_error = _tilt_error(two.transform, c180[[j for _, j in pairs]],
                                     _without_balls(o180, c180, ball_radius), config)
            total = float(np.hypot(two.estimated_error, tilt_error))
            notes.append(f"{why}: registered by {len(pairs)} balls and the calibrated axis, "
                         f"turned {np.degrees(two.angle_correction_rad):+.3f} deg from nominal; "
                         f"{two.reason}; estimated error {total * 1000:.2f} mm (the balls' "
                         f"{two.estimated_error * 1000:.2f} mm and the platform's tilt "
                         f"{tilt_error * 1000:.2f} mm, which two balls cannot see)")
            why = ""
        else:
            notes.append(f"two balls not used: {two.reason}")
    if len(platform_pairs) >= 2:  # not used, or they disagree: no anchor is trusted
        platform_pairs = ()
    if not pairs:
        t_coarse, method = nominal, "platform"
        notes.append(f"{why}: fell back to the platform's nominal rotation")
    else:
        src_b, dst_b = c180[[j for _, j in pairs]], c0[[i for i, _ in pairs]]
    transform = t_coarse

    if method == "platform" and config.fallback.enabled and o0.shape[0] >= 3 \
            and o180.shape[0] >= 3:
        # Imported here: scipy.optimize and scipy.ndimage (~0.1 s) serve the fallback only.
        from pipeline.axis_refinement import refine_about_axis

        refinement = refine_about_axis(o180, o0, nominal, axis, config.fallback, seed,
                                       _anchors(c0, c180, platform_pairs),
                                       camera_xy=(float(cam[0]), float(cam[1])))
        notes.append(("fallback refined: " if refinement.used else "fallback not refined: ")
                     + refinement.reason)
        if refinement.used:
            transform, method = refinement.transform, "platform+refined"

    if match is not None and config.fine.enabled and o0.shape[0] >= config.fine.min_pairs \
            and o180.shape[0] >= 3:
        fine = fine_register(o180, o0, t_coarse, config.fine, cam, cam, seed, (src_b, dst_b),
                             workers)
        choice = choose_registration(t_coarse, fine, src_b, dst_b, config.fine)
        notes.append(("fine stage kept: " if choice.used_fine else "fine stage not kept: ")
                     + choice.reason)
        if choice.used_fine:
            transform, method = choice.transform, method + "+fine"
        final = fine.after if choice.used_fine else fine.before
    else:
        final = _overlap_of(o180, o0, transform, config.fine, cam, seed, workers)
    residuals = (ball_residuals(transform, src_b, dst_b) if src_b is not None
                 else np.zeros(0))
    loo = leave_one_out_errors(src_b, dst_b) if src_b is not None else np.zeros(0)
    balls_error = float("nan")
    if method == "balls":  # the transform the estimate was computed at
        balls_error = alone
    elif method.startswith("balls") and not method.startswith(("balls2", "balls+axis")) \
            and src_b is not None:
        balls_error = ball_registration_error(
            transform, src_b, e180[[j for _, j in pairs]], e0[[i for i, _ in pairs]],
            _without_balls(o180, c180, ball_radius))
    nn_rmse, nn_frac = overlap_nn_rmse(
        transform_points(transform, _without_balls(o180, c180, ball_radius)),
        _without_balls(o0, c0, ball_radius))
    return RegistrationResult(
        transform=transform, method=method, balls_view0=tuple(b0),
        balls_view180=tuple(b180), ball_pairs=pairs, ball_residuals=residuals,
        coarse_transform=t_coarse, overlap_rmse=final.rmse, overlap_pairs=final.pairs,
        fine=fine, notes=tuple(notes), fallback_reason=why, ball_centre_errors_view0=e0,
        ball_centre_errors_view180=e180, leave_one_out_errors=loo,
        overlap_nn_rmse=nn_rmse, overlap_nn_fraction=nn_frac, refinement=refinement,
        two_balls=two, balls_error=balls_error, axis_fit=axis_fit,
        balls_alone_error=alone if axis_fit is not None else float("nan"),
        axis_fit_error=refit, two_balls_tilt_error=tilt_error,
    )


def _about_axis_if_ill_posed(
    c180: np.ndarray, c0: np.ndarray, e180: np.ndarray, e0: np.ndarray,
    pairs: tuple[tuple[int, int], ...], nominal: np.ndarray, axis: tuple[float, float],
    o180: np.ndarray, t_balls: np.ndarray, ball_radius: float, config: RegistrationConfig,
) -> tuple[TiltPriorFit | None, float, float]:
    """The matched balls refitted about the calibrated axis with the platform's tilt as a
    prior (pipeline.ball_tilt_prior), when the free (six-parameter) fit's estimated error
    is over `axis_fit_above_error`: balls nearly in a line leave the rotation about that
    line to millimetres. (fit or None, the free fit's error, the refit's error)."""
    moving = _without_balls(o180, c180, ball_radius)
    src, dst = c180[[j for _, j in pairs]], c0[[i for i, _ in pairs]]
    e_src, e_dst = e180[[j for _, j in pairs]], e0[[i for i, _ in pairs]]
    alone = ball_registration_error(t_balls, src, e_src, e_dst, moving)
    if not config.axis_fit_above_error > 0.0 or not alone > config.axis_fit_above_error:
        return None, alone, float("nan")
    turn = fit_two_balls(c180, c0, e180, e0, pairs, nominal, axis,
                         config.matching.gate_sigmas,
                         np.radians(config.max_angle_from_nominal_deg),
                         config.max_offset_from_nominal, rms_lever(o180, nominal, axis))
    fit = fit_with_tilt_prior(src, dst, e_src**2 + e_dst**2, turn.transform,
                              np.radians(config.platform_tilt_sigma_deg),
                              config.matching.gate_sigmas, config.platform_tilt_gate_sigmas)
    beyond = beyond_platform_prior(fit.transform, nominal, transform_points(nominal, src),
                                   transform_points(fit.transform, src),
                                   np.radians(config.max_angle_from_nominal_deg),
                                   config.max_offset_from_nominal)
    if fit.consistent and beyond:
        fit = replace(fit, consistent=False,
                      reason="the refit disagrees with the platform's rotation " + beyond)
    return fit, alone, point_error(transform_points(fit.transform, moving), fit.covariance)


def _tilt_error(transform: np.ndarray, src_centres: np.ndarray, moving: np.ndarray,
                config: RegistrationConfig) -> float:
    """RMS over the moving view's points of the shift a tilt of the platform's prior (one
    sigma about each horizontal axis, through the balls' centroid) gives them: what a
    registration that assumes no tilt leaves unmeasured, m."""
    if not len(moving):
        return 0.0
    placed = transform_points(transform, moving)
    centre = transform_points(transform, src_centres).mean(axis=0)
    rel = placed - centre
    # a small rotation w about x and y moves p by w x p: |.|^2 summed over both axes'
    # independent sigmas is (y^2 + z^2) + (x^2 + z^2)
    sq = rel[:, 1] ** 2 + rel[:, 0] ** 2 + 2.0 * rel[:, 2] ** 2
    return float(np.radians(config.platform_tilt_sigma_deg) * np.sqrt(np.mean(sq)))


def _axis_fit_note(fit: TiltPriorFit, alone: float, refit: float, balls: int,
                   config: RegistrationConfig) -> str:
    head = (f"the {balls} balls alone fix the pose to {alone * 1000:.2f} mm (estimated; over "
            f"{config.axis_fit_above_error * 1000:.1f} mm: nearly in a line or close together)")
    if not fit.consistent:
        return f"{head}; the turn about the calibrated axis not used: {fit.reason}"
    if not refit < alone:
        return (f"{head}; the turn about the calibrated axis not used: its estimated error "
                f"{refit * 1000:.2f} mm is no better")
    return (f"{head}: refitted as a turn about the calibrated axis with the platform's tilt "
            f"as a prior ({fit.reason}); estimated error {refit * 1000:.2f} mm")


def _overlap_of(src: np.ndarray, dst: np.ndarray, t: np.ndarray,
                cfg: FineRegistrationConfig, cam: np.ndarray, seed: int,
                workers: int = 1) -> Overlap:
    if src.shape[0] < 3 or dst.shape[0] < 3:
        return Overlap(float("nan"), 0)
    s, d = overlap_surfaces(src, dst, t, cfg, cam, cam, seed, workers)
    if s.points.shape[0] == 0 or d.points.shape[0] == 0:
        return Overlap(float("nan"), 0)
    return overlap(s, d, t, cfg)
