"""Registration of the 180 deg view onto view 0 (the station frame; identity for view 0).

Steps: balls in each view -> triangle match -> Kabsch (checked against the platform's
nominal rotation) -> fine ICP, kept only if it improves agreement. Without three
matching balls the platform's nominal rotation is used, with a note saying why.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.ball_registration import (
    ball_residuals,
    kabsch,
    match_ball_triangles,
    platform_transform,
    rank_triangle_matches,
    transform_points,
)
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
from pipeline.sphere_detection import BallFit, SphereDetectionConfig, detect_balls

DEFAULT_CAMERA = (0.0, -2.0, 0.9)  # view-0 camera centre of the default rig, station frame


@dataclass(frozen=True)
class RegistrationConfig:
    spheres: SphereDetectionConfig = field(default_factory=SphereDetectionConfig)
    triangle_tolerance: float = field(
        default=0.01,
        metadata={"doc": "largest side-length difference of matched ball triangles, metres",
                  "min": 0.0005, "max": 0.2},
    )
    ambiguity_gap: float = field(
        default=0.02,
        metadata={"doc": "a conflicting vertex match must be this much worse, metres "
                  "(the balls must form a clearly scalene triangle)", "min": 0.0},
    )
    max_ball_residual: float = field(
        default=0.005,
        metadata={"doc": "largest ball-centre residual of an accepted ball transform, metres",
                  "min": 0.0001},
    )
    max_angle_from_nominal_deg: float = field(
        default=3.0,
        metadata={"doc": "ball transform rejected if its rotation differs more from the "
                  "platform's nominal one, degrees", "min": 0.0, "max": 180.0},
    )
    max_offset_from_nominal: float = field(
        default=0.05,
        metadata={"doc": "ball transform rejected if it moves a ball farther than this from "
                  "where the nominal rotation puts it, metres", "min": 0.0},
    )
    platform_axis_xy: tuple[float, ...] = field(
        default=(0.0, 0.0),
        metadata={"doc": "calibrated platform axis (x, y) in the station frame, metres",
                  "length": 2},
    )
    fine: FineRegistrationConfig = field(default_factory=FineRegistrationConfig)
    fine_after_platform: bool = field(
        default=False,
        metadata={"doc": "also refine the platform fallback by ICP (accepted on overlap "
                  "RMSE alone: no balls to check it)"},
    )


@dataclass(frozen=True)
class RegistrationResult:
    transform: np.ndarray  # 4x4: view-180 points into the station frame
    method: str  # "balls", "balls+fine", "platform", "platform+fine"
    balls_view0: tuple[BallFit, ...]
    balls_view180: tuple[BallFit, ...]  # centres in the view-180 input frame
    ball_pairs: tuple[tuple[int, int], ...]  # (index in view 0, index in view 180)
    ball_residuals: np.ndarray  # metres, per matched ball, final transform
    coarse_transform: np.ndarray
    overlap_rmse: float  # metres, final transform (nan: no overlap measured)
    overlap_pairs: int
    fine: FineResult | None
    notes: tuple[str, ...]

    def as_record(self) -> dict[str, Any]:
        """JSON-ready summary for registration.json (the writer adds schema_version)."""
        return {
            "method": self.method,
            "transform": self.transform.tolist(),
            "ball_residuals_m": [float(r) for r in self.ball_residuals],
            "ball_centres_view0": [b.centre.tolist() for b in self.balls_view0],
            "ball_centres_view180": [b.centre.tolist() for b in self.balls_view180],
            "ball_pairs": [list(p) for p in self.ball_pairs],
            "overlap_rmse_m": None if not np.isfinite(self.overlap_rmse) else self.overlap_rmse,
            "overlap_pairs": self.overlap_pairs,
            "notes": list(self.notes),
        }


def _ball_transform(
    c0: np.ndarray, c180: np.ndarray, nominal: np.ndarray, cfg: RegistrationConfig,
    notes: list[str],
) -> tuple[np.ndarray, tuple[tuple[int, int], ...]] | None:
    """Kabsch transform of the matched triangle, or None (with a note) if unusable."""
    for name, c in (("view 0", c0), ("view 180", c180)):
        if c.shape[0] < 3:
            notes.append(f"only {c.shape[0]} balls found in {name}: fell back to the "
                         "platform's nominal rotation")
            return None
    match = match_ball_triangles(c180, c0, cfg.triangle_tolerance, cfg.ambiguity_gap)
    if match is None:
        ranked = rank_triangle_matches(c180, c0)
        best = ranked[0].side_error if ranked else float("inf")
        why = (f"no ball triangle matched within {cfg.triangle_tolerance * 1000:.1f} mm "
               f"(best side error {best * 1000:.1f} mm)" if best > cfg.triangle_tolerance
               else "the ball triangle is ambiguous (near isosceles or equilateral)")
        notes.append(f"{why}: fell back to the platform's nominal rotation")
        return None
    src, dst = c180[list(match.src)], c0[list(match.dst)]
    t = kabsch(src, dst)
    res = ball_residuals(t, src, dst)
    angle = np.degrees(np.arccos(np.clip((np.trace(t[:3, :3] @ nominal[:3, :3].T) - 1) / 2,
                                         -1.0, 1.0)))
    offset = float(np.max(np.linalg.norm(transform_points(t, src)
                                         - transform_points(nominal, src), axis=1)))
    if res.max() > cfg.max_ball_residual:
        notes.append(f"ball residual {res.max() * 1000:.1f} mm exceeds "
                     f"{cfg.max_ball_residual * 1000:.1f} mm: fell back to the platform's "
                     "nominal rotation")
        return None
    if angle > cfg.max_angle_from_nominal_deg or offset > cfg.max_offset_from_nominal:
        notes.append(f"ball transform is {angle:.2f} deg / {offset * 1000:.0f} mm from the "
                     "platform's nominal rotation: fell back to the nominal rotation")
        return None
    notes.append(f"balls matched: side error {match.side_error * 1000:.2f} mm, rotation "
                 f"{angle:.3f} deg from nominal")
    return t, tuple(zip(match.dst, match.src, strict=True))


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
) -> RegistrationResult:
    """Transform taking view-180 points (mapped through the nominal view-0 pose) into the
    station frame.

    view*_points: the clouds to search the balls in (pass-through and ground removed,
    balls and stands still there). overlap*: the clouds for the fine stage and the
    overlap RMSE (default: the same clouds; pass the cleaned tree clouds to judge the
    tree). camera_position: the view-0 camera centre, station frame (both clouds were
    mapped through that pose, so it is each view's camera in its own input frame)."""
    p0 = as_points(view0_points, "view0_points")
    p180 = as_points(view180_points, "view180_points")
    o0 = p0 if overlap0 is None else as_points(overlap0, "overlap0")
    o180 = p180 if overlap180 is None else as_points(overlap180, "overlap180")
    cam = np.asarray(camera_position, dtype=float)
    axis = (float(config.platform_axis_xy[0]), float(config.platform_axis_xy[1]))
    nominal = platform_transform(nominal_angle_rad, axis)
    notes: list[str] = []

    b0 = detect_balls(p0, ball_radius, config.spheres, seed)
    b180 = detect_balls(p180, ball_radius, config.spheres, seed + 1)
    c0 = np.array([b.centre for b in b0]).reshape(-1, 3)
    c180 = np.array([b.centre for b in b180]).reshape(-1, 3)
    coarse = _ball_transform(c0, c180, nominal, config, notes)
    pairs: tuple[tuple[int, int], ...] = ()
    if coarse is None:
        t_coarse, method = nominal, "platform"
    else:
        (t_coarse, pairs), method = coarse, "balls"
    src_b = c180[[j for _, j in pairs]] if pairs else None
    dst_b = c0[[i for i, _ in pairs]] if pairs else None

    fine: FineResult | None = None
    transform = t_coarse
    run_fine = config.fine.enabled and (method == "balls" or config.fine_after_platform)
    if run_fine and o0.shape[0] >= config.fine.min_pairs and o180.shape[0] >= 3:
        anchors = None if src_b is None else (src_b, dst_b)
        fine = fine_register(o180, o0, t_coarse, config.fine, cam, cam, seed, anchors)
        choice = choose_registration(t_coarse, fine, src_b, dst_b, config.fine)
        notes.append(("fine stage kept: " if choice.used_fine else "fine stage not kept: ")
                     + choice.reason)
        if choice.used_fine:
            transform, method = choice.transform, method + "+fine"
        final = fine.after if choice.used_fine else fine.before
    else:
        if run_fine:
            notes.append("fine stage skipped: too few points to overlap")
        final = _overlap_of(o180, o0, transform, config.fine, cam, seed)
    residuals = (ball_residuals(transform, src_b, dst_b) if src_b is not None
                 else np.zeros(0))
    return RegistrationResult(
        transform=transform, method=method, balls_view0=tuple(b0),
        balls_view180=tuple(b180), ball_pairs=pairs, ball_residuals=residuals,
        coarse_transform=t_coarse, overlap_rmse=final.rmse, overlap_pairs=final.pairs,
        fine=fine, notes=tuple(notes),
    )


def _overlap_of(src: np.ndarray, dst: np.ndarray, t: np.ndarray,
                cfg: FineRegistrationConfig, cam: np.ndarray, seed: int) -> Overlap:
    if src.shape[0] < 3 or dst.shape[0] < 3:
        return Overlap(float("nan"), 0)
    s, d = overlap_surfaces(src, dst, t, cfg, cam, cam, seed)
    if s.points.shape[0] == 0 or d.points.shape[0] == 0:
        return Overlap(float("nan"), 0)
    return overlap(s, d, t, cfg)
