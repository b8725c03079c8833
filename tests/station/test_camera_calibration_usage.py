"""Stored camera calibrations in processing (issue 9, item 12): IR intrinsics replace the
session's factory ones, colour intrinsics + the IR-to-colour pose replace the factory
colour polynomial, and result.json records what was used."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from calibration.errors import CalibrationError
from calibration.intrinsics import camera_payload
from calibration.store import save_calibration
from geometry.kinect_params import CameraParams, ColorParams, IrParams
from geometry.pinhole_color import PinholeColor
from pipeline.burst_fusion import FusionConfig
from pipeline.view_cloud import build_view_cloud
from station.calibration_usage import FACTORY_SOURCE, resolve_camera_params
from station.config import StationConfig, load_config
from station.processing import process_session

SERIAL = "012345678912"
K_IR = np.array([[366.5, 0.0, 255.2], [0.0, 366.1, 206.9], [0.0, 0.0, 1.0]])
D_IR = np.array([0.09, -0.27, 0.001, -0.002, 0.095])  # OpenCV order: k1 k2 p1 p2 k3
K_COLOR = np.array([[1064.0, 0.0, 950.0], [0.0, 1063.0, 522.0], [0.0, 0.0, 1.0]])
D_COLOR = np.array([0.03, -0.05, 0.0005, 0.0003, 0.01])
R_IR_TO_COLOR = cv2.Rodrigues(np.array([0.002, -0.004, 0.001]))[0]
T_IR_TO_COLOR = np.array([0.052, 0.001, -0.002])


def _cfg(root: Path, *extra: str) -> StationConfig:
    return load_config(overrides=[f"calibration.root={json.dumps(str(root))}", *extra])


def _factory() -> CameraParams:
    return CameraParams(IrParams(), ColorParams(1081.37, 1081.37, 959.5, 539.5, 863.0, 52.0,
                                                (0.0,) * 10, (0.0,) * 10))


def _store(root: Path, *kinds: str, serial: str = SERIAL) -> None:
    payloads = {
        "intrinsics_ir": camera_payload(K_IR, D_IR, (512, 424), source="test"),
        "intrinsics_color": camera_payload(K_COLOR, D_COLOR, (1920, 1080), source="test"),
        "ir_to_color": {"rotation": R_IR_TO_COLOR.tolist(),
                        "translation_m": T_IR_TO_COLOR.tolist(), "source": "test"},
    }
    for kind in kinds:
        save_calibration(root, serial, kind, payloads[kind])


def test_stored_ir_intrinsics_replace_the_factory_ones(tmp_path: Path) -> None:
    _store(tmp_path, "intrinsics_ir")
    params, color_model, record = resolve_camera_params(_cfg(tmp_path), SERIAL, _factory())
    ir = params.ir
    assert (ir.fx, ir.fy) == (366.5, 366.1)
    assert (ir.cx, ir.cy) == (255.7, 207.4)  # OpenCV centres at integers: +0.5 here
    assert (ir.k1, ir.k2, ir.p1, ir.p2, ir.k3) == tuple(D_IR)
    assert params.color == _factory().color and color_model is None
    assert record["camera_params"] == "calibration (intrinsics_ir)"
    assert record["color_mapping"] == "factory"
    assert record["camera_calibrations"][0]["file"].endswith("intrinsics_ir.json")
    json.dumps(record)


def test_colour_intrinsics_need_the_pose_too(tmp_path: Path) -> None:
    _store(tmp_path, "intrinsics_color")
    params, color_model, record = resolve_camera_params(_cfg(tmp_path), SERIAL, _factory())
    assert color_model is None and params == _factory()
    assert record["camera_params"] == FACTORY_SOURCE
    assert "not ir_to_color" in record["camera_params_notes"][0]
    _store(tmp_path, "ir_to_color")
    _, color_model, record = resolve_camera_params(_cfg(tmp_path), SERIAL, _factory())
    assert color_model is not None
    assert record["color_mapping"] == "calibrated pinhole"


def test_factory_values_without_calibration_or_when_off(tmp_path: Path) -> None:
    _store(tmp_path, "intrinsics_ir", serial="another")
    for cfg, serial in [(_cfg(tmp_path), SERIAL), (_cfg(tmp_path), ""),
                        (_cfg(tmp_path, "calibration.use=false"), "another")]:
        params, color_model, record = resolve_camera_params(cfg, serial, _factory())
        assert params == _factory() and color_model is None
        assert record == {"camera_params": FACTORY_SOURCE}


def test_an_intrinsics_file_of_another_image_size_is_refused(tmp_path: Path) -> None:
    save_calibration(tmp_path, SERIAL, "intrinsics_ir",
                     camera_payload(K_IR, D_IR, (640, 480), source="test"))
    with pytest.raises(CalibrationError, match="640x480"):
        resolve_camera_params(_cfg(tmp_path), SERIAL, _factory())


def test_pinhole_colour_projection_matches_opencv() -> None:
    rng = np.random.default_rng(7)
    points = np.column_stack([rng.uniform(-0.8, 0.8, 500), rng.uniform(-0.6, 0.6, 500),
                              rng.uniform(0.8, 3.0, 500)])
    model = PinholeColor(tuple(map(tuple, K_COLOR)), tuple(D_COLOR),
                         tuple(map(tuple, R_IR_TO_COLOR)), tuple(T_IR_TO_COLOR))
    col, row, _ = model.project(points, filter_occlusion=False)
    expected, _ = cv2.projectPoints(points, cv2.Rodrigues(R_IR_TO_COLOR)[0], T_IR_TO_COLOR,
                                    K_COLOR, D_COLOR)
    expected = np.floor(expected.reshape(-1, 2) + 0.5).astype(int)
    inside = (col >= 0)
    assert inside.mean() > 0.9
    assert np.array_equal(col[inside], expected[inside, 0])
    assert np.array_equal(row[inside], expected[inside, 1])


def test_view_cloud_takes_its_colours_from_the_calibrated_camera() -> None:
    """A wall 1.5 m away; the colour image codes each pixel's column and row, so every
    point's colour says which colour pixel it was sampled from."""
    depth = np.full((2, 424, 512), 1500.0, dtype=np.float32)
    rows, cols = np.mgrid[0:1080, 0:1920]
    image = np.zeros((1080, 1920, 3), dtype=np.uint8)
    image[..., 0] = cols % 256  # B
    image[..., 1] = rows % 256  # G
    model = PinholeColor(tuple(map(tuple, K_COLOR)), (), tuple(map(tuple, np.eye(3))),
                         (0.052, 0.0, 0.0))
    vc = build_view_cloud(depth, image, _factory(), FusionConfig(), np.eye(4),
                          color_model=model)
    cam = vc.points  # identity pose: camera frame
    u = K_COLOR[0, 0] * (cam[:, 0] + 0.052) / cam[:, 2] + K_COLOR[0, 2]
    v = K_COLOR[1, 1] * cam[:, 1] / cam[:, 2] + K_COLOR[1, 2]
    seen = vc.has_color
    assert seen.mean() > 0.5
    assert np.array_equal(vc.colors[seen, 2], (np.floor(u[seen] + 0.5) % 256).astype(np.uint8))
    assert np.array_equal(vc.colors[seen, 1], (np.floor(v[seen] + 0.5) % 256).astype(np.uint8))


@pytest.mark.slow
def test_processing_applies_and_records_them(sim_session_12: Path, tmp_path: Path) -> None:
    session = tmp_path / "tree-0012" / sim_session_12.name
    shutil.copytree(sim_session_12, session)
    manifest = json.loads((session / "manifest.json").read_text())
    serial = manifest["devices"]["camera"]["serial"]
    factory = CameraParams.from_dict(manifest["camera_params"])
    ir = factory.ir  # the sensor's own IR values, stored as a calibration would hold them
    k = np.array([[ir.fx, 0.0, ir.cx - 0.5], [0.0, ir.fy, ir.cy - 0.5], [0.0, 0.0, 1.0]])
    save_calibration(tmp_path / "cal", serial, "intrinsics_ir", camera_payload(
        k, np.array([ir.k1, ir.k2, ir.p1, ir.p2, ir.k3]), (512, 424), source="test"))
    sets = [f"calibration.root={json.dumps(str(tmp_path / 'cal'))}"]
    process_session(session, tmp_path / "out", None, sets)
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    calibration = result["source"]["calibration"]
    assert calibration["camera_params"] == "calibration (intrinsics_ir)"
    assert calibration["camera_calibrations"][0]["kind"] == "intrinsics_ir"
    assert calibration["color_mapping"] == "factory"
