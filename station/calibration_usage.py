"""Which view-0 camera pose and camera parameters processing uses: the camera's stored
calibrations ("platform"; "intrinsics_ir", "intrinsics_color" and "ir_to_color") when
`calibration.use` is on and they exist, else the configuration (rig.*) and the session's
factory parameters.

In the calibrated station frame the platform axis is the z axis by construction, so the
registration fallback's `registration.platform_axis_xy` stays (0, 0).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from calibration.errors import CalibrationError
from calibration.intrinsics import intrinsics_from_payload
from calibration.store import load_calibration
from geometry.kinect_params import CameraParams, IrParams
from geometry.pinhole_color import PinholeColor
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
        record = load_calibration(cfg.calibration.root_path(), camera_serial, PLATFORM_KIND)
        if record is not None:
            pose = pose_from_payload(record.payload, str(record.path))
            return pose, {
                "view0_pose": "calibration", "kind": PLATFORM_KIND, "serial": record.serial,
                "file": str(record.path), "created_utc": record.created_utc,
                "software_version": record.software_version,
                "source_session": record.payload.get("source_session"),
            }
        reason = (f"no platform calibration of camera {camera_serial} under "
                  f"{cfg.calibration.root_path()}")
    pose = view0_camera_pose(cfg.rig.camera_position_m, math.radians(cfg.rig.camera_pitch_deg))
    return pose, {"view0_pose": CONFIG_SOURCE, "reason": reason}


IR_SIZE = (512, 424)
COLOR_SIZE = (1920, 1080)
FACTORY_SOURCE = "session manifest (device factory values)"


def resolve_camera_params(
    cfg: StationConfig, camera_serial: str | None, factory: CameraParams
) -> tuple[CameraParams, PinholeColor | None, dict[str, Any]]:
    """The camera parameters processing uses: stored IR intrinsics ("intrinsics_ir")
    instead of the session's factory ones, and a calibrated colour mapping when both
    "intrinsics_color" and the IR-to-colour pose ("ir_to_color") are stored for this
    serial; otherwise the session's factory values. With a JSON-ready record of what was
    used (result.json: source.calibration)."""
    record: dict[str, Any] = {"camera_params": FACTORY_SOURCE}
    if not cfg.calibration.use or not camera_serial:
        return factory, None, record
    root = cfg.calibration.root_path()
    params, color_model, used, notes = factory, None, [], []
    ir = load_calibration(root, camera_serial, "intrinsics_ir")
    if ir is not None:
        params = replace(factory, ir=_ir_params(ir.payload, str(ir.path)))
        used.append(_used(ir))
    color = load_calibration(root, camera_serial, "intrinsics_color")
    pose = load_calibration(root, camera_serial, "ir_to_color")
    if color is not None and pose is not None:
        color_model = _color_model(color.payload, pose.payload, str(color.path))
        used += [_used(color), _used(pose)]
    elif color is not None or pose is not None:
        have = "intrinsics_color" if color is not None else "ir_to_color"
        need = "ir_to_color" if color is not None else "intrinsics_color"
        notes.append(f"{have} is stored but not {need}: the factory colour mapping is kept")
    if used:
        kinds = ", ".join(u["kind"] for u in used)
        record = {"camera_params": f"calibration ({kinds})", "camera_calibrations": used,
                  "color_mapping": "calibrated pinhole" if color_model else "factory"}
    if notes:
        record["camera_params_notes"] = notes
    return params, color_model, record


def _used(rec: Any) -> dict[str, Any]:
    return {"kind": rec.kind, "file": str(rec.path), "created_utc": rec.created_utc,
            "source": rec.payload.get("source")}


def _ir_params(payload: dict[str, Any], where: str) -> IrParams:
    k, d, _ = _checked_intrinsics(payload, where, IR_SIZE)
    if d.size > 5 and np.any(d[5:] != 0.0):
        raise CalibrationError(f"{where}: the depth undistortion takes k1, k2, p1, p2, k3 "
                               f"only; this calibration has {d.size} coefficients")
    c = [*d.tolist(), 0.0, 0.0, 0.0, 0.0, 0.0][:5]
    # OpenCV puts pixel centres at integer coordinates, the back-projection here at +0.5
    # (libfreenect2's getPointXYZ): shift the principal point by half a pixel.
    return IrParams(fx=float(k[0, 0]), fy=float(k[1, 1]), cx=float(k[0, 2]) + 0.5,
                    cy=float(k[1, 2]) + 0.5, k1=c[0], k2=c[1], p1=c[2], p2=c[3], k3=c[4])


def _color_model(color: dict[str, Any], pose: dict[str, Any], where: str) -> PinholeColor:
    k, d, _ = _checked_intrinsics(color, where, COLOR_SIZE)
    try:
        r = np.asarray(pose["rotation"], dtype=float).reshape(3, 3)
        t = np.asarray(pose["translation_m"], dtype=float).ravel()
        return PinholeColor(tuple(map(tuple, k.tolist())), tuple(d.tolist()),
                            tuple(map(tuple, r.tolist())), (float(t[0]), float(t[1]),
                                                            float(t[2])))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise CalibrationError(f"the ir_to_color calibration of this camera is unusable: "
                               f"{exc}") from None


def _checked_intrinsics(payload: dict[str, Any], where: str,
                        size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    k, d, got = intrinsics_from_payload(payload)
    if tuple(got) != size:
        raise CalibrationError(f"{where}: calibrated at {got[0]}x{got[1]}, but the Kinect V2 "
                               f"image is {size[0]}x{size[1]}")
    return k, d, got
