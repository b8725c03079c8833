"""Which view-0 camera pose processing uses: the camera's stored "platform" calibration
when `calibration.use` is on and one exists, else the configuration (rig.*).

In the calibrated station frame the platform axis is the z axis by construction, so the
registration fallback's `registration.platform_axis_xy` stays (0, 0).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from calibration.errors import CalibrationError
from calibration.store import load_calibration
from geometry.station_pose import view0_camera_pose
from station.config import StationConfig

PLATFORM_KIND = "platform"
CONFIG_SOURCE = "configuration (rig.*)"


def pose_from_payload(payload: dict[str, Any], where: str) -> np.ndarray:
    """The payload's view0_pose as a checked rigid 4x4; CalibrationError naming `where`."""
    try:
        pose = np.asarray(payload["view0_pose"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise CalibrationError(f"{where}: view0_pose is missing or not numbers") from None
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise CalibrationError(f"{where}: view0_pose must be a finite 4x4 matrix")
    r = pose[:3, :3]
    if (not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0.0
            or not np.allclose(pose[3], [0.0, 0.0, 0.0, 1.0])):
        raise CalibrationError(f"{where}: view0_pose is not a rigid transform")
    return pose


def resolve_view0_pose(
    cfg: StationConfig, camera_serial: str | None
) -> tuple[np.ndarray, dict[str, Any]]:
    """(4x4 view-0 camera -> station pose, JSON-ready record of where it came from)."""
    reason = ""
    if not cfg.calibration.use:
        reason = "calibration.use is off"
    elif not camera_serial:
        reason = "the camera's serial is unknown"
    else:
        record = load_calibration(Path(cfg.calibration.root), camera_serial, PLATFORM_KIND)
        if record is not None:
            pose = pose_from_payload(record.payload, str(record.path))
            return pose, {
                "view0_pose": "calibration", "kind": PLATFORM_KIND, "serial": record.serial,
                "file": str(record.path), "created_utc": record.created_utc,
                "software_version": record.software_version,
                "source_session": record.payload.get("source_session"),
            }
        reason = (f"no platform calibration of camera {camera_serial} under "
                  f"{cfg.calibration.root}")
    pose = view0_camera_pose(cfg.rig.camera_position_m, math.radians(cfg.rig.camera_pitch_deg))
    return pose, {"view0_pose": CONFIG_SOURCE, "reason": reason}
