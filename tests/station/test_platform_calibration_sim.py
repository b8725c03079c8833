"""`station calibrate platform --sim` against the simulator's hidden truth."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from calibration.errors import CalibrationError
from drivers.sim.rig import RigMechanics
from geometry.station_pose import rotation_about_vertical_axis, view0_camera_pose
from station.calibration_usage import resolve_view0_pose
from station.cli.calibrate_cmd import calibrate_app
from station.cli.sim_wiring import rig_seed
from station.config import load_config
from station.platform_calibration import calibrate_platform_from_session
from tests.sim_speed import quick_scan_keys

FAST = quick_scan_keys(2)


def _run(*args: str) -> Any:
    return CliRunner().invoke(calibrate_app, ["platform", *args])


# A calibration scan at six angles, then fits: several seconds for the module.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("platform")
    cal_root = root / "cal"
    sets = [f"--set={s}" for s in [*FAST, f"calibration.root={json.dumps(str(cal_root))}"]]
    result = _run("--sim", "--tree", "1", "--sessions", str(root / "sessions"), *sets)
    assert result.exit_code == 0, result.output
    path = Path(result.stdout.strip().splitlines()[-1])
    doc = json.loads(path.read_text())
    session = Path(doc["payload"]["source_session"])
    manifest = json.loads((session / "manifest.json").read_text())
    return {"path": path, "doc": doc, "session": session, "cal_root": cal_root,
            "cfg": load_config(base=manifest["config"]),
            "truth": json.loads((session / "ground_truth.json").read_text())}


def _sim_truth(cfg: Any) -> tuple[np.ndarray, tuple[float, float]]:
    """The simulator's configured view-0 pose and its true axis (nominal station frame)."""
    mech = RigMechanics.seeded(rig_seed(cfg), cfg.sim.angle_error_max_deg,
                               cfg.sim.axis_offset_max_m)
    pose = view0_camera_pose(cfg.rig.camera_position_m, math.radians(cfg.rig.camera_pitch_deg))
    return pose, mech.axis_offset_m


def _rotation_deg(a: np.ndarray, b: np.ndarray) -> float:
    r = a[:3, :3] @ b[:3, :3].T
    return math.degrees(math.acos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))


def test_the_saved_file_is_the_last_stdout_line(calibrated: dict[str, Any]) -> None:
    doc = calibrated["doc"]
    assert calibrated["path"] == calibrated["cal_root"] / "SIM0000001" / "platform.json"
    assert doc["kind"] == "platform" and doc["serial"] == "SIM0000001"
    payload = doc["payload"]
    assert np.asarray(payload["view0_pose"]).shape == (4, 4)
    assert [a["commanded_deg"] for a in payload["angles"]] == [0, 60, 120, 180, 240, 300]
    assert payload["residuals_m"]["max"] < 0.001


def test_view0_pose_matches_the_simulated_rig(calibrated: dict[str, Any]) -> None:
    pose0, (ox, oy) = _sim_truth(calibrated["cfg"])
    got = np.asarray(calibrated["doc"]["payload"]["view0_pose"])
    # The calibrated station origin is on the true axis: the configured pose, shifted.
    shifted = pose0.copy()
    shifted[:2, 3] -= (ox, oy)
    assert _rotation_deg(got, shifted) < 0.2
    assert np.linalg.norm(got[:3, 3] - shifted[:3, 3]) < 0.005
    # Exactly, y is horizontal from the camera toward the true axis: undo that small yaw.
    dx, dy = ox - pose0[0, 3], oy - pose0[1, 3]
    expected = rotation_about_vertical_axis(-math.atan2(-dx, dy)) @ shifted
    assert _rotation_deg(got, expected) < 0.02
    assert np.linalg.norm(got[:3, 3] - expected[:3, 3]) < 0.001


def test_axis_in_the_camera_frame_matches_the_simulated_rig(
    calibrated: dict[str, Any],
) -> None:
    pose0, (ox, oy) = _sim_truth(calibrated["cfg"])
    payload = calibrated["doc"]["payload"]
    inv = np.linalg.inv(pose0)
    true_dir = inv[:3, :3] @ [0.0, 0.0, 1.0]
    true_point = inv[:3, :3] @ [ox, oy, 0.0] + inv[:3, 3]
    d = np.asarray(payload["axis_direction_camera"])
    assert math.degrees(math.acos(min(1.0, float(d @ true_dir)))) < 0.05
    off = np.asarray(payload["axis_point_camera"]) - true_point
    assert np.linalg.norm(off - (off @ true_dir) * true_dir) < 0.001


def test_estimated_angles_are_the_true_ones(calibrated: dict[str, Any]) -> None:
    views = calibrated["truth"]["views"]
    for a in calibrated["doc"]["payload"]["angles"]:
        true = views[a["label"]]["true_angle_deg"]
        assert a["estimated_deg"] == pytest.approx(true, abs=0.02)
        if a["commanded_deg"]:
            assert abs(true - a["commanded_deg"]) > 0.05  # the error was really there


def test_processing_picks_up_the_calibration(calibrated: dict[str, Any]) -> None:
    root = json.dumps(str(calibrated["cal_root"]))
    cfg = load_config(overrides=[f"calibration.root={root}"])
    pose, record = resolve_view0_pose(cfg, "SIM0000001")
    assert np.allclose(pose, calibrated["doc"]["payload"]["view0_pose"])
    assert record["file"] == str(calibrated["path"])


def test_a_wrong_ball_radius_finds_no_balls(calibrated: dict[str, Any]) -> None:
    with pytest.raises(CalibrationError, match="target ball"):
        calibrate_platform_from_session(calibrated["session"], ball_radius=0.04,
                                        config=calibrated["cfg"])


@pytest.mark.parametrize(("angles", "message"), [
    ("60,120,180", "must include 0"),
    ("0,abc,120", "degrees separated by commas"),
    ("0,90", "at least 3"),
    ("0,90,400", "0-360"),
    ("0,90,90.2", "repeats"),
])
def test_bad_angles_are_refused_before_any_scan(angles: str, message: str) -> None:
    result = _run("--sim", "--angles", angles)
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output
