"""The view-0 pose processing uses: the stored platform calibration, else rig.*."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from calibration.errors import CalibrationError
from calibration.store import save_calibration
from geometry.station_pose import rotation_about_vertical_axis, view0_camera_pose
from station.calibration_usage import CONFIG_SOURCE, resolve_view0_pose
from station.config import StationConfig, load_config

SERIAL = "012345678912"


def _cfg(root: Path, *extra: str) -> StationConfig:
    return load_config(overrides=[f"calibration.root={json.dumps(str(root))}",
                                  "rig.camera_pitch_deg=3", *extra])


def _calibrated_pose() -> np.ndarray:
    pose = rotation_about_vertical_axis(math.radians(0.2)) @ view0_camera_pose(
        (0.001, -1.98, 0.91), math.radians(2.5))
    return pose


def _save(root: Path, pose: np.ndarray | list, serial: str = SERIAL) -> Path:
    view0 = pose.tolist() if isinstance(pose, np.ndarray) else pose
    return save_calibration(root, serial, "platform",
                            {"view0_pose": view0, "source_session": "/sessions/x"})


def test_the_stored_calibration_is_used(tmp_path: Path) -> None:
    path = _save(tmp_path, _calibrated_pose())
    pose, record = resolve_view0_pose(_cfg(tmp_path), SERIAL)
    assert np.allclose(pose, _calibrated_pose())
    assert record["view0_pose"] == "calibration"
    assert record["file"] == str(path)
    assert record["created_utc"].endswith("Z")
    assert record["source_session"] == "/sessions/x"
    json.dumps(record)


def test_the_configuration_is_used_without_a_calibration(tmp_path: Path) -> None:
    _save(tmp_path, _calibrated_pose(), serial="another")
    configured = view0_camera_pose((0.0, -2.0, 0.9), math.radians(3.0))
    for cfg, serial, why in [
        (_cfg(tmp_path), SERIAL, "no platform calibration"),
        (_cfg(tmp_path, "calibration.use=false"), "another", "calibration.use is off"),
        (_cfg(tmp_path), "", "serial is unknown"),
        (_cfg(tmp_path / "nowhere"), SERIAL, "no platform calibration"),
    ]:
        pose, record = resolve_view0_pose(cfg, serial)
        assert np.allclose(pose, configured)
        assert record["view0_pose"] == CONFIG_SOURCE
        assert why in record["reason"]


@pytest.mark.parametrize("bad", [
    [[1.0, 0.0], [0.0, 1.0]],
    (np.eye(4) * 2.0).tolist(),
    [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, "x"]],
])
def test_a_damaged_pose_is_an_error_naming_the_file(tmp_path: Path, bad: list) -> None:
    path = _save(tmp_path, bad)
    with pytest.raises(CalibrationError, match=str(path)):
        resolve_view0_pose(_cfg(tmp_path), SERIAL)
