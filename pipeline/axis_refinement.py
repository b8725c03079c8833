"""Refinement of the platform fallback: the platform's error is a small turn about the
calibrated vertical axis plus a small offset of that axis, so only three numbers are
estimated (angle correction, x and y shift) instead of a free 6-DOF ICP.

What two opposite views both see is not shared surface (a branch's front half in one
view, its back half in the other; nearest-point costs pull the halves together) but
shared *shapes*: the trunk's base, the ball stands, a post are vertical cylinders, and
each view sees one side of each. One joint fit puts both views' halves of every such
cylinder on a common cylinder (own centre, lean and radius) under one turn and shift,
plus one common depth bias of the halves away from the axis (a thin cylinder's radius
fits small, which pulls its halves together); the cylinders away from the axis fix the
angle. Straight branch pieces both views see join the fit as cylinders of their own
direction (pipeline/crown_segments.py); without them the shift is refitted on the trunk
(near the axis) alone with the angle held. Cylinders that fit badly (square posts,
weeds, clutter) are dropped one by one and the fit repeated; the angle is estimated
only while enough stays away from the axis. A single ball paired by the nominal
rotation enters the fit as a point term (two balls are the registration's own path:
pipeline/two_ball_registration.py). The result says how sure it is (confidence, and an
estimated error that bounds the worst tree point).
Measured: docs/pipeline-registration.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares

from pipeline.axis_refinement_config import (
    AxisRefinementConfig,  # re-exported: the light config module
)
from pipeline.ball_registration import transform_points
from pipeline.crown_segments import crown_segments
from pipeline.two_ball_registration import point_sigma
from pipeline.two_ball_registration import turn_about_axis as _turn

MAX_DROPS = 3  # cylinders dropped one by one at most (each costs a refit: ~20-50 ms)
_STEP = float(np.sqrt(np.finfo(float).eps))  # relative forward-difference step (scipy's)


@dataclass(frozen=True)
class AxisRefinement:
    transform: np.ndarray  # 4x4, moving view into the fixed view's frame
    angle_correction_rad: float  # added to the commanded angle
    shift_xy: tuple[float, float]  # translation added after the turn, metres
    cylinders: int  # vertical cylinders in the final fit
    anchors: int  # ball centres used
    fit_rms: float  # robust RMS radial residual of the cylinders, metres (nan: none)
    angle_estimated: bool  # False: only the shift was observable
    used: bool
    reason: str
    depth_bias: float = float("nan")  # estimated depth bias of off-axis halves (nan: none)
    estimated_error: float = float("nan")  # metres, typical tree-point error (nan: unknown)
    confidence: str = "none"  # "refined", "branches", "weak angle", "shift only", "none"
    branch_pieces: int = 0  # crown pieces among the cylinders (the angle came from them)


def _groups(points: np.ndarray, cfg: AxisRefinementConfig) -> list[np.ndarray]:
    """Index arrays of the band's points, one per connected group of occupied cells
    narrow enough to be a vertical cylinder."""
    if points.shape[0] == 0:
        return []
    lo = points[:, :2].min(axis=0)
    ij = np.floor((points[:, :2] - lo) / cfg.cell).astype(np.int64)
    grid = np.zeros(tuple(ij.max(axis=0) + 1), dtype=bool)
    grid[ij[:, 0], ij[:, 1]] = True
    labels, n = ndimage.label(grid, structure=np.ones((3, 3), dtype=bool))
    per_point = labels[ij[:, 0], ij[:, 1]]
    out = []
    for k in range(1, n + 1):
        idx = np.flatnonzero(per_point == k)
        if idx.size < 2:
            continue
        extent = np.ptp(points[idx, :2], axis=0).max()
        if extent <= cfg.max_cylinder_width:
            out.append(idx)
    return out


@dataclass
class _Cylinder:
    fixed: np.ndarray  # (N, 3) view-0 points, station frame
    moving: np.ndarray  # (M, 3) view-180 points, nominally placed
    direction: np.ndarray  # (3,) initial axis direction, unit (vertical)


def _cylinders(target: np.ndarray, moved: np.ndarray, cfg: AxisRefinementConfig,
               rng: np.random.Generator) -> list[_Cylinder]:
    """Vertical cylinders seen by both views in the low band (trunk base, stands, posts),
    grouped by their footprint."""
    out: list[_Cylinder] = []

    def add(f: np.ndarray, m: np.ndarray, direction: np.ndarray) -> None:
        if f.shape[0] < cfg.min_cylinder_points or m.shape[0] < cfg.min_cylinder_points:
            return
        out.append(_Cylinder(_subset(f, cfg.points_per_cylinder, rng),
                             _subset(m, cfg.points_per_cylinder, rng), direction))

    def in_band(p: np.ndarray) -> np.ndarray:
        return (p[:, 2] >= cfg.band_low) & (p[:, 2] <= cfg.band_high)

    fixed, moving = target[in_band(target)], moved[in_band(moved)]
    if fixed.shape[0] and moving.shape[0]:
        both = np.vstack([fixed, moving])
        n_fixed = fixed.shape[0]
        for idx in _groups(both, cfg):  # together: a turn moves a half by < a cell
            add(both[idx[idx < n_fixed]], both[idx[idx >= n_fixed]], np.array([0.0, 0, 1]))
    if len(out) > cfg.max_cylinders:  # the best-sampled ones
        out = sorted(out, key=lambda c: -min(c.fixed.shape[0], c.moving.shape[0]))
        out = out[:cfg.max_cylinders]
    return out


def _subset(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    if points.shape[0] <= n:
        return points
    return points[np.sort(rng.choice(points.shape[0], n, replace=False))]


def _basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(d, e1)


class _JointFit:
    """Parameters: [angle, shift x, shift y] (angle only when observable), then per
    cylinder [axis offset along e1, along e2 (from the points' centroid), direction tilt
    along e1, along e2, radius], (e1, e2) normal to its initial direction. Vectorised
    over all cylinders."""

    def __init__(self, cylinders: list[_Cylinder], axis: np.ndarray,
                 anchors: tuple[np.ndarray, np.ndarray], with_angle: bool,
                 cfg: AxisRefinementConfig, bias_dirs: np.ndarray | None = None) -> None:
        self.axis, self.with_angle, self.cfg = axis, with_angle, cfg
        # Per cylinder: the direction its moving half is displaced by the depth bias
        # (zero: no bias term, the reference).
        self.bias_dirs = bias_dirs
        self.with_bias = bias_dirs is not None
        self.n_bias = 0
        self.bias_of = np.zeros(len(cylinders), dtype=np.int64)
        if bias_dirs is not None:  # one bias for all (a per-cylinder one measured no better)
            self.n_bias = 1
        self.anchor_src, self.anchor_dst = anchors
        self.n_cyl = len(cylinders)
        self.fixed = np.vstack([c.fixed for c in cylinders])
        self.moving = np.vstack([c.moving for c in cylinders])
        self.id_f = np.concatenate([np.full(c.fixed.shape[0], k)
                                    for k, c in enumerate(cylinders)])
        self.id_m = np.concatenate([np.full(c.moving.shape[0], k)
                                    for k, c in enumerate(cylinders)])
        self.d0 = np.array([c.direction for c in cylinders])
        basis = [_basis(c.direction) for c in cylinders]
        self.e1 = np.array([b[0] for b in basis])
        self.e2 = np.array([b[1] for b in basis])
        self.centre = np.array([np.vstack([c.fixed, c.moving]).mean(axis=0)
                                for c in cylinders])

    def n_global(self) -> int:
        return (3 if self.with_angle else 2) + self.n_bias

    def motion(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        return (float(q[0]), q[1:3]) if self.with_angle else (0.0, q[0:2])

    def bias(self, q: np.ndarray) -> np.ndarray:
        """Per cylinder, the depth bias of its moving half (metres)."""
        n = self.n_global()
        return q[n - self.n_bias:n][self.bias_of] if self.n_bias else np.zeros(self.n_cyl)

    def initial(self, delta: float, shift: np.ndarray) -> np.ndarray:
        g = [delta, *shift] if self.with_angle else [*shift]
        g += [0.0] * self.n_bias
        t = _turn(delta, shift, self.axis)
        moved = transform_points(t, self.moving)
        per = np.zeros((self.n_cyl, 5))
        for k in range(self.n_cyl):
            pts = np.vstack([self.fixed[self.id_f == k], moved[self.id_m == k]])
            rel = pts - self.centre[k]
            radial = rel - np.outer(rel @ self.d0[k], self.d0[k])
            per[k, 4] = float(np.median(np.linalg.norm(radial, axis=1)))
        return np.concatenate([g, per.ravel()])

    def _distances(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        delta, shift = self.motion(q)
        per = q[self.n_global():].reshape(self.n_cyl, 5)
        point = self.centre + per[:, 0:1] * self.e1 + per[:, 1:2] * self.e2
        u = self.d0 + per[:, 2:3] * self.e1 + per[:, 3:4] * self.e2
        u /= np.linalg.norm(u, axis=1)[:, None]
        moved = transform_points(_turn(delta, shift, self.axis), self.moving)
        if self.bias_dirs is not None:
            moved = moved + (self.bias(q)[:, None] * self.bias_dirs)[self.id_m]
        pts = np.vstack([self.fixed, moved])
        ids = np.concatenate([self.id_f, self.id_m])
        rel = pts - point[ids]
        along = np.einsum("ij,ij->i", rel, u[ids])
        d = np.linalg.norm(rel - along[:, None] * u[ids], axis=1)
        return d - per[ids, 4], ids

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Forward-difference Jacobian (scipy's '2-point' steps), with one evaluation per
        global parameter and one per cylinder parameter *for all cylinders at once*: a
        cylinder's parameters move only its own points' residuals, so 5 + 4 evaluations
        replace 5 per cylinder (30 branch pieces: 9 instead of ~155)."""
        r0 = self.residuals(q)
        n_g = self.n_global()
        jac = np.zeros((r0.size, q.size))
        steps = _STEP * np.maximum(1.0, np.abs(q))
        for j in range(n_g):
            dq = q.copy()
            dq[j] += steps[j]
            jac[:, j] = (self.residuals(dq) - r0) / (dq[j] - q[j])
        ids = np.concatenate([self.id_f, self.id_m])
        rows = np.arange(ids.size)
        for k in range(5):
            cols = n_g + 5 * np.arange(self.n_cyl) + k
            dq = q.copy()
            dq[cols] += steps[cols]
            h = dq[cols] - q[cols]
            col = n_g + 5 * ids + k  # cylinder points only: the anchors ignore cylinders
            jac[rows, col] = (self.residuals(dq)[:ids.size] - r0[:ids.size]) / h[ids]
        return jac

    def cylinder_residuals(self, q: np.ndarray) -> list[np.ndarray]:
        r, ids = self._distances(q)
        return [r[ids == k] for k in range(self.n_cyl)]

    def residuals(self, q: np.ndarray) -> np.ndarray:
        r, _ = self._distances(q)
        if self.anchor_src.shape[0]:
            delta, shift = self.motion(q)
            moved = transform_points(_turn(delta, shift, self.axis), self.anchor_src)
            w = np.sqrt(self.cfg.anchor_weight)
            r = np.concatenate([r, w * (moved - self.anchor_dst)[:, :2].ravel()])
        return r


def _bias_directions(cylinders: list[_Cylinder], axis: np.ndarray,
                     camera_xy: tuple[float, float] | None, cfg: AxisRefinementConfig
                     ) -> np.ndarray | None:
    """Per cylinder, the horizontal viewing direction of the fixed camera at it for the
    cylinders away from the axis (zero near the axis: the reference that keeps the
    shift observable); None when the depth bias is not estimated."""
    if not cfg.depth_bias or camera_xy is None:
        return None
    centres = np.array([np.vstack([c.fixed, c.moving])[:, :2].mean(axis=0)
                        for c in cylinders])
    off = np.linalg.norm(centres - axis, axis=1) >= cfg.min_lever
    if off.all() or not off.any():
        return None
    d = centres - np.asarray(camera_xy, dtype=float)
    d /= np.linalg.norm(d, axis=1)[:, None]
    out = np.zeros((len(cylinders), 3))
    out[off, :2] = d[off]
    return out


@dataclass
class _Fitted:
    delta: float  # angle correction, radians (0 when not estimated)
    shift: np.ndarray  # (2,) metres
    with_angle: bool  # the angle was estimated
    weak: bool  # ... from one object away from the axis
    cylinders: list[_Cylinder]  # those kept
    rms: float  # robust RMS radial residual, metres
    n_bias: int  # 0 or 1: the depth bias was estimated
    bias: float  # metres (0 when not estimated)
    cov: np.ndarray  # covariance of (angle?, shift x, shift y)


def _fit(cylinders: list[_Cylinder], delta: float, shift: np.ndarray, axis: np.ndarray,
         anchors: tuple[np.ndarray, np.ndarray], far_anchors: int,
         cfg: AxisRefinementConfig, camera_xy: tuple[float, float] | None,
         drop_all: bool = False) -> _Fitted | None:
    """Joint fit; drop the worst cylinder over its limit and fit again, until all fit.
    The angle is estimated while `min_angle_objects` cylinders or balls stay away from
    the axis. None: no cylinder or the solver failed."""
    out: _Fitted | None = None
    for _ in range(MAX_DROPS + 1):
        if not cylinders:
            break
        levers = _levers(cylinders, axis)
        with_angle, weak = _angle_observable(cylinders, axis, far_anchors, camera_xy, cfg)
        fit = _JointFit(cylinders, axis, anchors, with_angle, cfg,
                        _bias_directions(cylinders, axis, camera_xy, cfg))
        try:
            res = least_squares(fit.residuals, fit.initial(delta if with_angle else 0.0,
                                                           shift),
                                jac=fit.jacobian, loss="cauchy", f_scale=cfg.fit_scale,
                                x_scale="jac", max_nfev=100)
        except (ValueError, np.linalg.LinAlgError):
            return None
        q = res.x[:fit.n_global()]
        per = np.array([_robust_rms(r, cfg.fit_scale) for r in fit.cylinder_residuals(res.x)])
        # A square post or a weed tuft fits 2.6-3.5 mm; stands and trunks 0.6-1.7 mm
        # (measured on the simulator's hard set at the true motion). Off the axis the
        # limit is tight: a bad cylinder there turns the angle.
        limit = np.array([cfg.max_fit_rms if lv < cfg.min_lever else
                          cfg.max_off_axis_fit_rms for lv in levers])
        ok = per <= limit
        rms = float(np.sqrt(np.mean(np.square(per[ok])))) if ok.any() else float("nan")
        d, sh = fit.motion(q)
        out = _Fitted(d, np.array(sh, dtype=float), with_angle, weak,
                      [c for c, k in zip(cylinders, ok, strict=True) if k], rms,
                      fit.n_bias, float(q[fit.n_global() - 1]) if fit.n_bias else 0.0,
                      _motion_covariance(res, fit.n_global(), 1 if with_angle else 0))
        if ok.all():
            break
        if drop_all:  # many pieces: every one over its limit goes at once
            cylinders = [c for c, k in zip(cylinders, ok, strict=True) if k]
        else:
            worst = int(np.argmax(per / limit))
            cylinders = [c for k, c in enumerate(cylinders) if k != worst]
        delta, shift = 0.0, np.zeros(2)  # the dropped cylinder may have pulled the fit
    return out


def _shift_from_axis_cylinders(cylinders: list[_Cylinder], delta: float,
                               shift: np.ndarray, axis: np.ndarray,
                               cfg: AxisRefinementConfig) -> np.ndarray:
    """The shift refitted, the angle held, on the cylinders near the axis alone (the
    trunk): the thin ones away from it carry their shape errors into the shift even with
    the depth bias term (standard set: 0.107 instead of 0.161 cm mean). `shift` when
    there is none near the axis or the fit fails."""
    near = [c for c, lv in zip(cylinders, _levers(cylinders, axis), strict=True)
            if lv < cfg.min_lever]
    if not near:
        return shift
    turn = _turn(delta, np.zeros(2), axis)  # then _turn(0, s) @ turn == _turn(delta, s)
    near = [_Cylinder(c.fixed, transform_points(turn, c.moving), c.direction) for c in near]
    fit = _JointFit(near, axis, (np.zeros((0, 3)), np.zeros((0, 3))), False, cfg)
    try:
        res = least_squares(fit.residuals, fit.initial(0.0, shift), jac=fit.jacobian,
                            loss="cauchy",
                            f_scale=cfg.fit_scale, x_scale="jac", max_nfev=100)
    except (ValueError, np.linalg.LinAlgError):
        return shift
    return np.asarray(res.x[:2], dtype=float)


def _angle_observable(cylinders: list[_Cylinder], axis: np.ndarray, far_anchors: int,
                      camera_xy: tuple[float, float] | None, cfg: AxisRefinementConfig
                      ) -> tuple[bool, bool]:
    """(the angle can be estimated, only weakly). Two things away from the axis: yes.
    One ball: yes (a point). One cylinder: only if it lies min_lever along the viewing
    direction from the axis: a turn then moves it across the view, which its fit sees
    without the depth bias (a cylinder beside the axis moves along the view, where the
    bias term takes the motion up: 4.3 cm worst on the hard set)."""
    levers = _levers(cylinders, axis)
    far = [c for c, lv in zip(cylinders, levers, strict=True) if lv >= cfg.min_lever]
    if far_anchors + len(far) >= 2:
        return True, False
    if far_anchors == 1:
        return True, True
    if len(far) != 1 or len(cylinders) < 2 or not cfg.single_object_angle \
            or camera_xy is None:  # one cylinder alone cannot give the shift and the angle
        return False, False
    centre = np.vstack([far[0].fixed, far[0].moving])[:, :2].mean(axis=0)
    view = centre - np.asarray(camera_xy, dtype=float)
    view /= np.linalg.norm(view)
    return bool(abs(float((centre - axis) @ view)) >= cfg.min_lever), True


def _error_bound(cov: np.ndarray, placed: np.ndarray, cylinders: list[_Cylinder],
                 axis: np.ndarray, cfg: AxisRefinementConfig) -> float:
    """A bound on the worst tree point's error, metres: `error_sigmas` standard errors at
    the farthest point from the axis plus the along-view error the fit cannot
    see (`systematic_error`: the shift was 2.5-3 mm off along the view on the
    simulator's worst trees, with nothing in the fit's statistics saying so).
    Without a cylinder near the axis the shift comes from thin ones whose depth bias was
    taken up, or not, by the bias term: up to `max_depth_bias` more."""
    lever = float(np.linalg.norm(placed[:, :2] - axis, axis=1).max()) if placed.size else 0.0
    along = cfg.systematic_error
    if not any(lv < cfg.min_lever for lv in _levers(cylinders, axis)):
        along = float(np.hypot(along, cfg.max_depth_bias))
    # Added, not in quadrature: the along-view error and the angle's arc can point the
    # same way at the farthest point.
    return float(along + cfg.error_sigmas * point_sigma(cov, lever))


def _implausible(fitted: _Fitted | None, cfg: AxisRefinementConfig) -> bool:
    """A depth bias or angle beyond what the platform and the sensor can do: something
    that is no cylinder took the bias term's freedom."""
    return fitted is not None and bool(fitted.n_bias) and (
        abs(fitted.bias) > cfg.max_depth_bias
        or abs(fitted.delta) > np.radians(cfg.max_angle_deg))


def _levers(cylinders: list[_Cylinder], axis: np.ndarray) -> list[float]:
    return [float(np.linalg.norm(np.vstack([c.fixed, c.moving])[:, :2].mean(axis=0) - axis))
            for c in cylinders]


def _motion_covariance(res: object, n_global: int, first_shift: int) -> np.ndarray:
    """Gauss-Newton covariance of (angle?, shift x, shift y): the first n_global - bias
    parameters; inf when singular."""
    jac = np.asarray(res.jac)  # type: ignore[attr-defined]
    dof = max(jac.shape[0] - jac.shape[1], 1)
    s2 = 2.0 * float(res.cost) / dof  # type: ignore[attr-defined]
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2
    except np.linalg.LinAlgError:
        return np.full((first_shift + 2, first_shift + 2), np.inf)
    return cov[:first_shift + 2, :first_shift + 2]


def _robust_rms(r: np.ndarray, scale: float) -> float:
    """RMS of the residuals within 3 loss scales (the points the fit follows)."""
    near = np.abs(r) <= 3.0 * scale
    return float(np.sqrt(np.mean(r[near] ** 2))) if near.any() else float("inf")


def refine_about_axis(
    source: np.ndarray, target: np.ndarray, nominal: np.ndarray,
    axis_xy: tuple[float, float], cfg: AxisRefinementConfig, seed: int = 0,
    anchors: tuple[np.ndarray, np.ndarray] | None = None,
    camera_xy: tuple[float, float] | None = None,
) -> AxisRefinement:
    """Refine `nominal` (4x4, source into the target's frame: the commanded turn about the
    calibrated axis) by a turn about that axis and a horizontal shift. anchors: paired
    ball centres (source frame, target frame), at most one is expected (two or more are
    registered by `fit_two_balls` instead)."""
    axis = np.asarray(axis_xy, dtype=float)
    rng = np.random.default_rng(seed)
    src_a, dst_a = anchors if anchors is not None else (np.zeros((0, 3)), np.zeros((0, 3)))
    src_a = transform_points(nominal, src_a)  # nominally placed, like the cylinders
    n_anchor = int(src_a.shape[0])
    placed = transform_points(nominal, source)  # the moving view, nominally turned
    cylinders = _cylinders(target, placed, cfg, rng)
    far_anchors = sum(float(np.linalg.norm(a[:2] - axis)) >= cfg.min_lever for a in dst_a)
    if not cylinders:
        return AxisRefinement(nominal, 0.0, (0.0, 0.0), 0, n_anchor, float("nan"), False,
                              False, "no cylinder (trunk, stand, post, branch) seen by "
                              "both views")
    fitted = _fit(cylinders, 0.0, np.zeros(2), axis, (src_a, dst_a), far_anchors, cfg,
                  camera_xy)
    if _implausible(fitted, cfg):
        # An implausible bias: a cylinder that is no cylinder (a post, a weed) took the
        # freedom; fit without it.
        fitted = _fit(cylinders, 0.0, np.zeros(2), axis, (src_a, dst_a), far_anchors, cfg,
                      None)
    if fitted is None:
        return AxisRefinement(nominal, 0.0, (0.0, 0.0), len(cylinders), n_anchor,
                              float("nan"), False, False, "the cylinder fit failed")
    crown = 0
    band_angle = fitted.with_angle  # the low band alone fixed the angle
    if (cfg.crown_always or not band_angle) and cfg.crown_segments:
        # The branches both views see away from the axis add levers for the angle (or
        # give it at all when nothing in the low band does).
        pieces = [_Cylinder(f, m, d) for f, m, d in crown_segments(
            target, placed, axis, cfg, rng)]
        if len(pieces) >= cfg.min_crown_segments:
            with_crown = _fit(fitted.cylinders + pieces, 0.0, np.zeros(2), axis,
                              (src_a, dst_a), far_anchors, cfg, camera_xy, drop_all=True)
            if _implausible(with_crown, cfg):  # the same rule as for the low band
                with_crown = _fit(fitted.cylinders + pieces, 0.0, np.zeros(2), axis,
                                  (src_a, dst_a), far_anchors, cfg, None, drop_all=True)
            kept = 0 if with_crown is None else sum(
                any(c is p for p in pieces) for c in with_crown.cylinders)
            if with_crown is not None and with_crown.with_angle \
                    and kept >= cfg.min_crown_segments:
                crown, fitted = kept, with_crown
    delta, shift, with_angle = fitted.delta, fitted.shift, fitted.with_angle
    weak = fitted.weak
    if with_angle and cfg.shift_from_axis and not crown:
        # With branch pieces the joint fit's shift is kept: their common depth bias
        # against the trunk measured better than the trunk's two halves alone.
        shift = _shift_from_axis_cylinders(fitted.cylinders, delta, shift, axis, cfg)
    cylinders, rms, cov = fitted.cylinders, fitted.rms, fitted.cov
    bias = fitted.bias if fitted.n_bias else float("nan")
    transform = _turn(delta, shift, axis) @ nominal
    shift_len = float(np.linalg.norm(shift))
    n_cyl = len(cylinders)
    common = (delta, (float(shift[0]), float(shift[1])), n_cyl, n_anchor, rms, with_angle)
    if n_cyl == 0:
        return AxisRefinement(nominal, *common, False,
                              "no cylinder fitted well in both views")
    if abs(delta) > np.radians(cfg.max_angle_deg) or shift_len > cfg.max_shift:
        return AxisRefinement(nominal, *common, False,
                              f"refinement left the accepted range ({np.degrees(delta):.2f} "
                              f"deg, {shift_len * 1000:.1f} mm)")
    what = (f"{n_cyl - crown} cylinder(s)" + (f" and {crown} branch pieces" if crown else "")
            + (f" and {n_anchor} ball" if n_anchor else ""))
    angle = (f"turned {np.degrees(delta):+.3f} deg about the axis"
             + (" (weak: from one cylinder away from the axis)" if weak else "")
             if with_angle else
             "angle not observable (fewer than two cylinders or balls away from the axis): "
             "shift only")
    if with_angle:
        estimated = _error_bound(cov, placed, cylinders, axis, cfg)
        confidence = ("branches" if crown and not band_angle else "weak angle" if weak
                      else "refined")
    else:  # the angle error is what it was: not known
        estimated, confidence = float("nan"), "shift only"
    bias_note = "" if np.isnan(bias) else f", depth bias {bias * 1000:+.2f} mm"
    error_note = ("" if np.isnan(estimated) else
                  f"; estimated error {estimated * 1000:.1f} mm")
    return AxisRefinement(transform, *common, True,
                          f"{angle}, shifted {shift_len * 1000:.1f} mm, from {what}"
                          + ("" if np.isnan(rms) else f" (fit RMS {rms * 1000:.2f} mm)")
                          + bias_note + error_note, bias, estimated, confidence, crown)
