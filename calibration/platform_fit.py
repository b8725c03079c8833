"""Platform calibration from target balls seen at several platform angles (pure numpy).

The camera rides on the platform and the balls stand still, so each view's ball centres
(camera frame) are the static world seen from the view-0 camera turned about the
platform axis. Each view is matched to view 0 (ball triangles, Kabsch), the axis is
initialised from those relative motions (axis direction: the common eigenvector of their
rotations; axis point: least squares of t = (I - R) q), then one bundle adjustment
refines the axis, every view's true angle and the ball positions together over all
observations (views that miss a ball still count). The view-0 camera pose in the station
frame follows from the axis and the view-0 ground plane:
  z = the axis, pointing up (the ground normal's side);
  origin = where the axis meets the ground plane;
  y = the horizontal part of the direction from the camera centre toward the axis;
  x = y cross z.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from calibration.errors import CalibrationError
from calibration.platform_fit_config import (
    PlatformFitConfig,  # re-exported: the light config module
)
from pipeline.ball_registration import (
    BallMatchConfig,
    centre_errors,
    match_balls,
    transform_points,
)

REFERENCE_ANGLE_DEG = 0.0
CAMERA_UP = np.array([0.0, -1.0, 0.0])  # camera frame: y points down


@dataclass(frozen=True)
class ViewBalls:
    """The ball centres one view found, in that view's camera frame."""

    label: str
    commanded_deg: float
    centres: np.ndarray  # (N, 3) metres


@dataclass(frozen=True)
class RotationAxis:
    """A line in the view-0 camera frame: `point` (its point nearest the camera centre)
    and unit `direction` pointing up."""

    point: np.ndarray
    direction: np.ndarray


@dataclass(frozen=True)
class ViewFit:
    label: str
    commanded_deg: float
    estimated_deg: float | None  # None: the view was not used (see the notes)
    balls: int  # view-0 balls paired in this view
    residuals_m: tuple[float, ...]  # per paired ball, after the fit

    @property
    def error_deg(self) -> float | None:
        return None if self.estimated_deg is None else self.estimated_deg - self.commanded_deg


@dataclass(frozen=True)
class PlatformCalibration:
    axis: RotationAxis  # view-0 camera frame
    view0_pose: np.ndarray  # 4x4 camera -> station
    views: tuple[ViewFit, ...]
    residuals_m: np.ndarray  # every ball observation after the fit
    ground_normal_camera: np.ndarray  # view-0 ground plane, camera frame (up)
    notes: tuple[str, ...]
    source: dict[str, Any] = field(default_factory=dict)  # where the balls came from

    @property
    def rms_residual_m(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_m**2)))

    @property
    def max_residual_m(self) -> float:
        return float(self.residuals_m.max())

    @property
    def axis_tilt_from_camera_vertical_deg(self) -> float:
        return _angle_deg(self.axis.direction, CAMERA_UP)

    @property
    def axis_tilt_from_ground_normal_deg(self) -> float:
        return _angle_deg(self.axis.direction, self.ground_normal_camera)

    @property
    def camera_height_m(self) -> float:
        return float(self.view0_pose[2, 3])


@dataclass
class _AxisFit:
    axis: RotationAxis
    angles: dict[int, float]  # view index -> radians
    balls: np.ndarray  # (B, 3) view-0 frame
    observations: list[tuple[int, int, np.ndarray]]  # (view index, ball index, centre)
    residuals: np.ndarray  # per observation, metres


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def rotation_about(direction: np.ndarray, angle: float) -> np.ndarray:
    """3x3 rotation by `angle` (right-handed) about the unit vector `direction`."""
    k = np.asarray(direction, dtype=float)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def axis_motion(axis: RotationAxis, angle: float) -> np.ndarray:
    """4x4 rotation by `angle` about the axis line: takes view-k camera coordinates into
    view-0 camera coordinates when the platform has turned by `angle`."""
    r = rotation_about(axis.direction, angle)
    t = np.eye(4)
    t[:3, :3] = r
    t[:3, 3] = axis.point - r @ axis.point
    return t


def _wrap_near(angle: float, reference: float) -> float:
    return angle + 2.0 * math.pi * round((reference - angle) / (2.0 * math.pi))


def _signed_angle(r: np.ndarray, direction: np.ndarray) -> float:
    """Angle of rotation r about `direction` (exact when r turns about it)."""
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2.0
    return math.atan2(float(w @ direction), (np.trace(r) - 1.0) / 2.0)


def _pair_by_triangles(
    view: ViewBalls, ref: np.ndarray, cfg: PlatformFitConfig
) -> tuple[np.ndarray, dict[int, int]] | None:
    """Kabsch motion (view -> view 0) and ball pairs {view-0 index: view index}, or None.
    The correspondence is the registration's (pipeline.ball_registration.match_balls) with
    `centre_error` per ball; the prior: the motion turns by the commanded angle within
    max_angle_error_deg (the axis is what is being calibrated)."""
    c = view.centres
    if c.shape[0] < 3:
        return None
    folded = math.radians(abs((view.commanded_deg + 180.0) % 360.0 - 180.0))
    limit = math.radians(cfg.max_angle_error_deg)

    def turn_prior(t: np.ndarray, _s: np.ndarray, _d: np.ndarray) -> float | None:
        turn = math.acos(max(-1.0, min(1.0, (np.trace(t[:3, :3]) - 1.0) / 2.0)))
        return None if abs(turn - folded) > limit else (3.0 * (turn - folded) / limit) ** 2

    match_cfg = BallMatchConfig(centre_error_floor=cfg.centre_error)
    outcome = match_balls(c, ref, centre_errors([], c.shape[0], match_cfg),
                          centre_errors([], ref.shape[0], match_cfg), match_cfg, turn_prior)
    if outcome.match is None:
        return None
    t = outcome.match.transform
    pairs = {d: s for s, d in outcome.match.pairs}
    # Further balls beyond the triangle: paired where the motion puts them.
    moved = transform_points(t, c)
    for i in range(ref.shape[0]):
        if i in pairs:
            continue
        free = [j for j in range(c.shape[0]) if j not in pairs.values()]
        if free:
            d = np.linalg.norm(moved[free] - ref[i], axis=1)
            if d.min() <= cfg.match_distance:
                pairs[i] = free[int(np.argmin(d))]
    return t, pairs


def _pair_by_prediction(
    view: ViewBalls, ref: np.ndarray, axis: RotationAxis, cfg: PlatformFitConfig
) -> tuple[float, dict[int, int]] | None:
    """A view with too few balls for a triangle: search its angle near the commanded one
    for where the view-0 balls land on its balls; (angle, pairs) or None."""
    c = view.centres
    if c.shape[0] < 2:
        return None
    cmd = math.radians(view.commanded_deg)
    span = math.radians(cfg.max_angle_error_deg)
    best: tuple[float, float, dict[int, int]] | None = None
    for angle in cmd + np.linspace(-span, span, int(2 * cfg.max_angle_error_deg / 0.05) + 1):
        # View-0 balls as this view's camera would see them.
        predicted = transform_points(np.linalg.inv(axis_motion(axis, float(angle))), ref)
        d = np.linalg.norm(c[:, None, :] - predicted[None, :, :], axis=2)
        nearest = d.argmin(axis=1)
        if len(set(nearest.tolist())) < c.shape[0]:
            continue  # two balls on one: not a valid pairing
        cost = float(d[np.arange(c.shape[0]), nearest].max())
        if best is None or cost < best[0]:
            best = (cost, float(angle), {int(i): j for j, i in enumerate(nearest)})
    if best is None or best[0] > cfg.match_distance:
        return None
    return best[1], best[2]


def _initial_axis(motions: dict[int, np.ndarray], up_hint: np.ndarray) -> RotationAxis:
    """Axis direction: the principal direction of the rotations' own axes (weighted by how
    well each turn defines it); point: least squares of t_k = (I - R_k) q."""
    m = np.zeros((3, 3))
    for t in motions.values():
        r = t[:3, :3]
        n = np.linalg.svd(r - np.eye(3))[2][2]  # R n = n
        m += (3.0 - np.trace(r)) * np.outer(n, n)  # 3 - tr R = 2 (1 - cos angle)
    direction = np.linalg.eigh(m)[1][:, -1]
    if direction @ up_hint < 0.0:
        direction = -direction
    a = np.vstack([np.eye(3) - t[:3, :3] for t in motions.values()])
    b = np.concatenate([t[:3, 3] for t in motions.values()])
    point = np.linalg.lstsq(a, b, rcond=None)[0]
    point -= (point @ direction) * direction
    return RotationAxis(point, direction)


def _tangent_basis(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(v[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(v, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(v, e1)


class _Bundle:
    """Parameters: axis direction (2, tangent to the initial one), axis point (2, in the
    plane normal to the initial direction), one angle per non-reference view, balls (3
    each). Residuals: view-k centres moved into the view-0 frame minus the ball."""

    def __init__(self, axis: RotationAxis, views: list[int], balls: np.ndarray,
                 observations: list[tuple[int, int, np.ndarray]]) -> None:
        self.a0, self.q0 = axis.direction, axis.point
        self.e = _tangent_basis(self.a0)
        self.views = [k for k in views if k != 0]
        self.slot = {k: 4 + n for n, k in enumerate(self.views)}
        self.ball0 = 4 + len(self.views)
        self.n_balls = balls.shape[0]
        self.obs = observations
        self.c = np.array([o[2] for o in observations])

    def pack(self, angles: dict[int, float], balls: np.ndarray) -> np.ndarray:
        return np.concatenate([np.zeros(4), [angles[k] for k in self.views], balls.ravel()])

    def axis(self, p: np.ndarray) -> RotationAxis:
        a = self.a0 + p[0] * self.e[0] + p[1] * self.e[1]
        a /= np.linalg.norm(a)
        q = self.q0 + p[2] * self.e[0] + p[3] * self.e[1]
        return RotationAxis(q - (q @ a) * a, a)

    def angles(self, p: np.ndarray) -> dict[int, float]:
        return {0: 0.0, **{k: float(p[s]) for k, s in self.slot.items()}}

    def balls(self, p: np.ndarray) -> np.ndarray:
        return p[self.ball0:].reshape(self.n_balls, 3)

    def residuals(self, p: np.ndarray) -> np.ndarray:
        axis, angles, balls = self.axis(p), self.angles(p), self.balls(p)
        motions = {k: axis_motion(axis, a) for k, a in angles.items()}
        out = np.empty((len(self.obs), 3))
        for n, (k, i, c) in enumerate(self.obs):
            t = motions[k]
            out[n] = t[:3, :3] @ c + t[:3, 3] - balls[i]
        return out.ravel()

    def solve(self, p: np.ndarray, iterations: int) -> np.ndarray:
        """Levenberg-Marquardt with a forward-difference Jacobian (a few dozen unknowns)."""
        r = self.residuals(p)
        cost, lam, h = float(r @ r), 1e-3, 1e-7
        for _ in range(iterations):
            jac = np.empty((r.size, p.size))
            for j in range(p.size):
                dp = p.copy()
                dp[j] += h
                jac[:, j] = (self.residuals(dp) - r) / h
            jtj, jtr = jac.T @ jac, jac.T @ r
            improved = False
            for _ in range(10):
                step = np.linalg.solve(jtj + lam * np.diag(np.diag(jtj) + 1e-12), -jtr)
                trial = p + step
                rt = self.residuals(trial)
                ct = float(rt @ rt)
                if ct < cost:
                    p, r, lam, improved = trial, rt, lam * 0.3, True
                    break
                lam *= 10.0
            if not improved or cost - ct < 1e-14:
                break
            cost = ct
        return p


def _fit_axis(views: Sequence[ViewBalls], up_hint: np.ndarray, cfg: PlatformFitConfig,
              notes: list[str]) -> tuple[_AxisFit, list[int]]:
    ref_k = next((k for k, v in enumerate(views)
                  if abs((v.commanded_deg - REFERENCE_ANGLE_DEG + 180.0) % 360.0 - 180.0)
                  < 1e-6), None)
    if ref_k is None:
        raise CalibrationError(
            "no view at 0 deg among the platform angles "
            f"{[v.commanded_deg for v in views]}: view 0 is the reference"
        )
    order = [ref_k] + [k for k in range(len(views)) if k != ref_k]
    views = [views[k] for k in order]
    ref = np.asarray(views[0].centres, dtype=float).reshape(-1, 3)
    if ref.shape[0] < 3:
        raise CalibrationError(
            f"view {views[0].label} (0 deg) shows {ref.shape[0]} target ball(s); the "
            "calibration needs 3 in view 0 (are the balls in the camera's view, and is "
            "targets.ball_radius their radius?)"
        )
    motions: dict[int, np.ndarray] = {0: np.eye(4)}
    pairs: dict[int, dict[int, int]] = {0: {i: i for i in range(ref.shape[0])}}
    commanded = {k: math.radians(v.commanded_deg) for k, v in enumerate(views)}
    for k, view in enumerate(views[1:], start=1):
        got = _pair_by_triangles(view, ref, cfg)
        if got is None:
            continue
        t, p = got
        turn = math.acos(max(-1.0, min(1.0, (np.trace(t[:3, :3]) - 1.0) / 2.0)))
        folded = abs((view.commanded_deg + 180.0) % 360.0 - 180.0)
        if abs(math.degrees(turn) - folded) > cfg.max_angle_error_deg:
            notes.append(f"view {view.label}: the ball triangle turns {math.degrees(turn):.1f} "
                         f"deg, not {folded:.1f}: match rejected")
            continue
        motions[k], pairs[k] = t, p
    full = sorted(motions)
    if len(full) < cfg.min_full_views:
        counts = ", ".join(f"{v.label}: {v.centres.shape[0]}" for v in views)
        raise CalibrationError(
            f"only {len(full)} view(s) show 3 target balls matching view 0 (balls found per "
            f"view: {counts}); the calibration needs {cfg.min_full_views}: scan at more "
            "angles or move the balls where every view sees them"
        )
    span = max(abs((math.degrees(commanded[k]) + 180.0) % 360.0 - 180.0) for k in full)
    if span < cfg.min_angle_span_deg:
        raise CalibrationError(
            f"the views with 3 balls span only {span:.1f} deg of platform rotation; the axis "
            f"needs at least {cfg.min_angle_span_deg:.0f} deg"
        )
    axis = _initial_axis({k: motions[k] for k in full if k != 0}, up_hint)
    angles = {0: 0.0}
    for k in full[1:]:
        angles[k] = _wrap_near(_signed_angle(motions[k][:3, :3], axis.direction),
                               commanded[k])
    for k, view in enumerate(views[1:], start=1):
        if k in motions:
            continue
        got_p = _pair_by_prediction(view, ref, axis, cfg)
        if got_p is None:
            notes.append(f"view {view.label}: {view.centres.shape[0]} ball(s) found, none "
                         "paired with view 0: view not used")
            continue
        angles[k], pairs[k] = got_p
        notes.append(f"view {view.label}: {len(got_p[1])} ball(s) paired by the platform "
                     "angle (too few for a triangle)")
    used = sorted(angles)
    observations = [(k, i, np.asarray(views[k].centres[j], dtype=float))
                    for k in used for i, j in sorted(pairs[k].items())]
    bundle = _Bundle(axis, used, ref.copy(), observations)
    p = bundle.solve(bundle.pack(angles, ref.copy()), cfg.iterations)
    res = np.linalg.norm(bundle.residuals(p).reshape(-1, 3), axis=1)
    fit = _AxisFit(bundle.axis(p), bundle.angles(p), bundle.balls(p), observations, res)
    return fit, order


def station_pose_from_axis(
    axis: RotationAxis, ground_normal: np.ndarray, ground_d: float
) -> np.ndarray:
    """4x4 view-0 camera -> station pose from the axis and the ground plane
    (normal . x + d = 0, camera frame, normal up)."""
    a = axis.direction / np.linalg.norm(axis.direction)
    n = np.asarray(ground_normal, dtype=float)
    n = n / np.linalg.norm(n)
    if a @ n < 0.0:
        a = -a
    denom = float(n @ a)
    if denom < math.cos(math.radians(45.0)):
        raise CalibrationError(
            f"the platform axis is {math.degrees(math.acos(denom)):.0f} deg from the ground "
            "normal: not a turntable standing on that ground"
        )
    origin = axis.point - (float(n @ axis.point) + ground_d) / denom * a
    toward = axis.point - (axis.point @ a) * a  # camera centre (0) to the axis, horizontal
    dist = float(np.linalg.norm(toward))
    if dist < 0.05:
        raise CalibrationError(
            f"the camera centre is {dist * 1000:.0f} mm from the platform axis: its view "
            "direction cannot be told"
        )
    y = toward / dist
    x = np.cross(y, a)
    rot = np.stack([x, y, a])  # rows: station axes in camera coordinates
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = -rot @ origin
    return pose


def fit_platform(
    views: Sequence[ViewBalls],
    ground_normal: np.ndarray,
    ground_d: float,
    config: PlatformFitConfig | None = None,
) -> PlatformCalibration:
    """The rotation axis, each view's true angle and the view-0 camera pose.

    views: the ball centres of every view in its own camera frame (one view at 0 deg);
    ground_normal, ground_d: the view-0 ground plane in the camera frame (normal up)."""
    cfg = config or PlatformFitConfig()
    if not views:
        raise CalibrationError("no views to calibrate the platform from")
    n = np.asarray(ground_normal, dtype=float)
    if n.shape != (3,) or not np.isfinite(n).all() or np.linalg.norm(n) < 1e-9:
        raise CalibrationError(f"the ground normal {ground_normal!r} is not a 3-vector")
    n = n / np.linalg.norm(n)
    d = float(ground_d) / float(np.linalg.norm(np.asarray(ground_normal, dtype=float)))
    notes: list[str] = []
    fit, order = _fit_axis(views, n, cfg, notes)
    ordered = [views[k] for k in order]
    bad = [k for k in {o[0] for o in fit.observations} if k != 0 and max(
        r for o, r in zip(fit.observations, fit.residuals, strict=True) if o[0] == k
    ) > cfg.max_residual]
    if fit.residuals.max() > cfg.max_residual:
        worst = ordered[fit.observations[int(fit.residuals.argmax())][0]].label
        raise CalibrationError(
            f"ball residual {fit.residuals.max() * 1000:.1f} mm (view {worst}) exceeds "
            f"{cfg.max_residual * 1000:.1f} mm: the balls moved, a ball was mistaken, or the "
            f"platform wobbles (views over the limit: "
            f"{', '.join(ordered[k].label for k in sorted(bad)) or 'view 0'})"
        )
    pose = station_pose_from_axis(fit.axis, n, d)
    tilt = _angle_deg(fit.axis.direction, n)
    if tilt > 2.0:
        notes.append(f"the platform axis is {tilt:.1f} deg from the ground normal: the "
                     "station's z follows the axis")
    view_fits = []
    for k, view in enumerate(ordered):
        obs = [(o, r) for o, r in zip(fit.observations, fit.residuals, strict=True) if o[0] == k]
        est = fit.angles.get(k)
        view_fits.append(ViewFit(
            label=view.label, commanded_deg=float(view.commanded_deg),
            estimated_deg=None if est is None else math.degrees(est),
            balls=len(obs), residuals_m=tuple(float(r) for _, r in obs),
        ))
    view_fits.sort(key=lambda v: v.commanded_deg % 360.0)
    return PlatformCalibration(
        axis=fit.axis, view0_pose=pose, views=tuple(view_fits), residuals_m=fit.residuals,
        ground_normal_camera=n, notes=tuple(notes),
    )
