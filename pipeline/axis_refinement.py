"""Refinement of the platform fallback: the platform's error is a small turn about the
calibrated vertical axis plus a small offset of that axis, so only three numbers are
estimated (angle correction, x and y shift) instead of a free 6-DOF ICP.

What two opposite views both see is not shared surface (a branch's front half in one
view, its back half in the other; nearest-point costs pull the halves together) but
shared *shapes*: the trunk's base, the ball stands, a post are vertical cylinders, and
each view sees one side of each. One joint fit puts both views' halves of every such
cylinder on a common cylinder (own centre, lean and radius) under one turn and shift:
the depth ambiguity of a half-cylinder alone cancels, the trunk (near the axis) fixes
the shift, the cylinders away from the axis fix the angle. A single ball paired by the
nominal rotation enters the fit as a point term; two balls give all three numbers on
their own (2-D Procrustes about the axis) and the cylinders are not used: their
systematic depth error (docs/pipeline-registration.md) is larger than the balls'.
Robust (Cauchy) loss; cylinders that fit badly (weeds, clutter) are dropped and the fit
repeated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares

from config_field import opt
from pipeline.ball_registration import transform_points


@dataclass(frozen=True)
class AxisRefinementConfig:
    enabled: bool = opt(
        True, "refine the platform fallback (angle about the calibrated axis and the axis "
        "offset)"
    )
    max_angle_deg: float = opt(2.0, "largest angle correction accepted, degrees", min=0.1, max=10.0)
    max_shift: float = opt(
        0.02, "largest horizontal shift accepted (about twice the axis offset), metres",
        min=0.0, max=0.2
    )
    band_low: float = opt(
        0.06, "vertical cylinders are fitted between this height and band_high, metres above "
        "the station origin (the ground)",
        min=-1.0, max=3.0
    )
    band_high: float = opt(
        0.30, "top of that band, metres (below the balls and, on most trees, the first fork)",
        min=-1.0, max=3.0
    )
    cell: float = opt(
        0.02, "grid cell that groups the band's points into cylinders, metres", min=0.002, max=0.2
    )
    max_cylinder_width: float = opt(
        0.6, "wider groups are not a cylinder (a wall, a bush), metres", min=0.01, max=5.0
    )
    min_cylinder_points: int = opt(40, "points each view needs on a cylinder", min=5)
    points_per_cylinder: int = opt(400, "random subset per cylinder and view (seeded)", min=10)
    fit_scale: float = opt(
        0.002, "scale of the robust (Cauchy) loss of radial residuals, metres",
        min=0.0001, max=0.05
    )
    max_fit_rms: float = opt(
        0.004, "a cylinder whose robust RMS residual exceeds this is dropped, metres",
        min=0.0001, max=0.05
    )
    max_cylinders: int = opt(12, "cylinders in the joint fit at most (best sampled)", min=1)
    min_lever: float = opt(
        0.25, "the angle is estimated only when two cylinders or balls are this far from the "
        "axis, metres",
        min=0.0, max=3.0
    )
    anchor_weight: float = opt(
        30.0, "weight of a paired ball centre against one cylinder point", min=0.0
    )
    anchor_gate: float = opt(
        0.04, "a ball pairs with the other view's ball predicted within this by the nominal "
        "rotation, metres",
        min=0.001, max=0.5
    )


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


def _turn(delta: float, shift: np.ndarray, axis_xy: np.ndarray) -> np.ndarray:
    """4x4: turn by delta about the vertical line through axis_xy, then shift (x, y)."""
    c, s = np.cos(delta), np.sin(delta)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:2, 3] = axis_xy - t[:2, :2] @ axis_xy + shift
    return t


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
                 cfg: AxisRefinementConfig) -> None:
        self.axis, self.with_angle, self.cfg = axis, with_angle, cfg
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
        return 3 if self.with_angle else 2

    def motion(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        return (float(q[0]), q[1:3]) if self.with_angle else (0.0, q[0:2])

    def initial(self, delta: float, shift: np.ndarray) -> np.ndarray:
        g = [delta, *shift] if self.with_angle else [*shift]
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
        pts = np.vstack([self.fixed, transform_points(_turn(delta, shift, self.axis),
                                                      self.moving)])
        ids = np.concatenate([self.id_f, self.id_m])
        rel = pts - point[ids]
        along = np.einsum("ij,ij->i", rel, u[ids])
        d = np.linalg.norm(rel - along[:, None] * u[ids], axis=1)
        return d - per[ids, 4], ids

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


def _two_ball_fit(anchors: tuple[np.ndarray, np.ndarray], axis: np.ndarray) -> np.ndarray:
    """(angle, shift x, shift y) taking the nominally placed source balls onto the target
    balls in the horizontal plane (2-D Procrustes about the axis)."""
    a = anchors[0][:, :2] - axis
    b = anchors[1][:, :2] - axis
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    h = (a - ca).T @ (b - cb)
    delta = float(np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1]))
    c, s = np.cos(delta), np.sin(delta)
    return np.array([delta, *(cb - np.array([[c, -s], [s, c]]) @ ca)])


def _robust_rms(r: np.ndarray, scale: float) -> float:
    """RMS of the residuals within 3 loss scales (the points the fit follows)."""
    near = np.abs(r) <= 3.0 * scale
    return float(np.sqrt(np.mean(r[near] ** 2))) if near.any() else float("inf")


def refine_about_axis(
    source: np.ndarray, target: np.ndarray, nominal: np.ndarray,
    axis_xy: tuple[float, float], cfg: AxisRefinementConfig, seed: int = 0,
    anchors: tuple[np.ndarray, np.ndarray] | None = None,
) -> AxisRefinement:
    """Refine `nominal` (4x4, source into the target's frame: the commanded turn about the
    calibrated axis) by a turn about that axis and a horizontal shift. anchors: paired
    ball centres (source frame, target frame)."""
    axis = np.asarray(axis_xy, dtype=float)
    rng = np.random.default_rng(seed)
    src_a, dst_a = anchors if anchors is not None else (np.zeros((0, 3)), np.zeros((0, 3)))
    src_a = transform_points(nominal, src_a)  # nominally placed, like the cylinders
    n_anchor = int(src_a.shape[0])
    cylinders = _cylinders(target, transform_points(nominal, source), cfg, rng)
    levers = [float(np.linalg.norm(np.vstack([c.fixed, c.moving])[:, :2].mean(axis=0)
                                   - axis)) for c in cylinders]
    levers += [float(np.linalg.norm(a[:2] - axis)) for a in dst_a]
    # The angle needs two things away from the axis: one alone can be a bad fit (a
    # square post, a weed) that nothing else checks.
    with_angle = n_anchor >= 2 or sum(lv >= cfg.min_lever for lv in levers) >= 2
    x0 = np.zeros(3)
    if n_anchor >= 2:
        x0 = _two_ball_fit((src_a, dst_a), axis)
    if not cylinders and n_anchor < 2:
        return AxisRefinement(nominal, 0.0, (0.0, 0.0), 0, n_anchor, float("nan"), False,
                              False, "no cylinder (trunk, stand, post, branch) seen by "
                              "both views")
    rms = float("nan")
    q = x0 if with_angle else x0[1:3]
    if n_anchor >= 2:  # two balls settle all three numbers better than any cylinder
        cylinders = []
    for _ in range(2):  # fit, drop badly fitting cylinders, fit again
        if not cylinders:
            break
        fit = _JointFit(cylinders, axis, (src_a, dst_a), with_angle, cfg)
        try:
            res = least_squares(fit.residuals, fit.initial(*fit.motion(q)), loss="cauchy",
                                f_scale=cfg.fit_scale, x_scale="jac", max_nfev=100)
        except (ValueError, np.linalg.LinAlgError):
            return AxisRefinement(nominal, 0.0, (0.0, 0.0), len(cylinders), n_anchor,
                                  float("nan"), with_angle, False, "the cylinder fit failed")
        q = res.x[:fit.n_global()]
        per = [_robust_rms(r, cfg.fit_scale) for r in fit.cylinder_residuals(res.x)]
        keep = [c for c, e in zip(cylinders, per, strict=True) if e <= cfg.max_fit_rms]
        rms = float(np.sqrt(np.mean(np.square([e for e in per if e <= cfg.max_fit_rms]))))\
            if keep else float("nan")
        if len(keep) == len(cylinders):
            break
        cylinders = keep
    delta, shift = (float(q[0]), q[1:3]) if with_angle else (0.0, q[0:2])
    transform = _turn(delta, shift, axis) @ nominal
    shift_len = float(np.linalg.norm(shift))
    n_cyl = len(cylinders)
    common = (delta, (float(shift[0]), float(shift[1])), n_cyl, n_anchor, rms, with_angle)
    if n_cyl == 0 and n_anchor < 2:
        return AxisRefinement(nominal, *common, False,
                              "no cylinder fitted well in both views")
    if abs(delta) > np.radians(cfg.max_angle_deg) or shift_len > cfg.max_shift:
        return AxisRefinement(nominal, *common, False,
                              f"refinement left the accepted range ({np.degrees(delta):.2f} "
                              f"deg, {shift_len * 1000:.1f} mm)")
    what = (f"{n_anchor} balls" if n_anchor >= 2 else
            f"{n_cyl} cylinder(s)" + (f" and {n_anchor} ball" if n_anchor else ""))
    angle = (f"turned {np.degrees(delta):+.3f} deg about the axis" if with_angle else
             "angle not observable (fewer than two cylinders or balls away from the axis): "
             "shift only")
    return AxisRefinement(transform, *common, True,
                          f"{angle}, shifted {shift_len * 1000:.1f} mm, from {what}"
                          + ("" if np.isnan(rms) else f" (fit RMS {rms * 1000:.2f} mm)"))
