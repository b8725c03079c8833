"""Platform calibration from a session captured at several platform angles.

Each view's depth burst becomes a cloud in its own camera frame; the target balls are
searched where processing searches them (the view mapped through the configured view-0
pose, pass-through box and ground removed), and their centres mapped back to the camera
frame, so the configured pose only has to be roughly right. The view-0 ground plane
places the station origin. Then `platform_fit.fit_platform`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from calibration.errors import CalibrationError
from calibration.platform_fit import (
    PlatformCalibration,
    PlatformFitConfig,
    ViewBalls,
    fit_platform,
)
from geometry.errors import GeometryError
from geometry.station_pose import view0_camera_pose
from pipeline.cleaning import clean_view
from pipeline.errors import PipelineError
from pipeline.sphere_detection import detect_balls
from pipeline.view_cloud import build_view_cloud
from station.config import StationConfig, capture_part, load_config
from station.session_loader import load_session

PAYLOAD_METHOD = "target balls at several platform angles (bundle adjustment of the axis)"


def _inverse(t: np.ndarray) -> np.ndarray:
    inv = np.eye(4)
    inv[:3, :3] = t[:3, :3].T
    inv[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return inv


def _is_reference(angle_deg: float) -> bool:
    return abs((angle_deg + 180.0) % 360.0 - 180.0) < 1e-6


def calibrate_platform_from_session(
    session_dir: Path,
    ball_radius: float | None = None,
    config: StationConfig | None = None,
    fit_config: PlatformFitConfig | None = None,
) -> PlatformCalibration:
    """The platform calibration of a session's accepted views (one of them at 0 deg).

    config: fusion, cleaning, sphere detection, the rough view-0 pose (rig.*) and the
    seed; default: the configuration saved in the session. ball_radius default:
    config.targets.ball_radius."""
    session = load_session(Path(session_dir), verify_checksums=True)
    if config is None:
        config = load_config(base=capture_part(session.manifest["config"]))
    cfg = config
    radius = cfg.targets.ball_radius if ball_radius is None else float(ball_radius)
    nominal = view0_camera_pose(cfg.rig.camera_position_m,
                                math.radians(cfg.rig.camera_pitch_deg))
    to_camera = _inverse(nominal)
    params = session.camera_params()
    seed = cfg.processing.seed
    views: list[ViewBalls] = []
    found: dict[str, int] = {}
    ground: tuple[np.ndarray, float] | None = None
    labels = sorted(session.accepted_views)
    if not labels:
        raise CalibrationError(f"session {session_dir} has no accepted view")
    for n, label in enumerate(labels):
        vf = session.read_view(label, ir=False)
        depth = np.where(np.isfinite(vf.depth_mm), vf.depth_mm, 0.0).astype(np.float32)
        try:
            cloud = build_view_cloud(depth, vf.color_bgr, params, cfg.fusion, np.eye(4),
                                     cfg.fusion.undistortion)
            pts = cloud.points @ nominal[:3, :3].T + nominal[:3, 3]
            cleaned = clean_view(pts, None, cfg.cleaning, keep_mask_for_balls=True, seed=seed)
            search = pts[cleaned.target_search_indices]
            balls = detect_balls(search, radius, cfg.registration.spheres, seed + n)
        except (PipelineError, GeometryError) as exc:
            raise CalibrationError(f"session {session_dir} view {label}: {exc}") from None
        centres = np.array([b.centre for b in balls]).reshape(-1, 3)
        views.append(ViewBalls(label, vf.angle_deg,
                               centres @ to_camera[:3, :3].T + to_camera[:3, 3]))
        found[label] = int(centres.shape[0])
        if _is_reference(vf.angle_deg) and cleaned.ground_plane is not None:
            plane = cleaned.ground_plane  # nominal frame -> camera frame
            ground = (nominal[:3, :3].T @ plane.normal,
                      float(plane.normal @ nominal[:3, 3] + plane.d))
    if not any(_is_reference(v.commanded_deg) for v in views):
        raise CalibrationError(
            f"session {session_dir} has no view at 0 deg (views: {', '.join(labels)}): "
            "view 0 is the reference"
        )
    if ground is None:
        raise CalibrationError(
            f"session {session_dir}: no ground plane found in the 0 deg view (the station "
            "origin is where the platform axis meets the ground; is the ground in view?)"
        )
    result = fit_platform(views, ground[0], ground[1], fit_config)
    serial = str((session.manifest.get("devices") or {}).get("camera", {}).get("serial", ""))
    source = {"session": str(session.directory), "camera_serial": serial,
              "ball_radius_m": radius, "balls_found": found}
    return dataclasses.replace(result, source=source)


def _floats(v: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


def platform_payload(result: PlatformCalibration) -> dict[str, Any]:
    """The JSON-ready payload of the "platform" calibration (docs/calibration.md)."""
    per_view = {v.label: list(v.residuals_m) for v in result.views}
    return {
        "method": PAYLOAD_METHOD,
        "view0_pose": [_floats(row) for row in result.view0_pose],
        "axis_point_camera": _floats(result.axis.point),
        "axis_direction_camera": _floats(result.axis.direction),
        "axis_tilt_from_camera_vertical_deg": result.axis_tilt_from_camera_vertical_deg,
        "axis_tilt_from_ground_normal_deg": result.axis_tilt_from_ground_normal_deg,
        "ground_normal_camera": _floats(result.ground_normal_camera),
        "camera_height_m": result.camera_height_m,
        "angles": [
            {"label": v.label, "commanded_deg": v.commanded_deg,
             "estimated_deg": v.estimated_deg, "error_deg": v.error_deg, "balls": v.balls}
            for v in result.views
        ],
        "residuals_m": {"rms": result.rms_residual_m, "max": result.max_residual_m,
                        "per_view": per_view},
        "ball_radius_m": result.source.get("ball_radius_m"),
        "balls_found": dict(result.source.get("balls_found", {})),
        "source_session": result.source.get("session"),
        "notes": list(result.notes),
    }
