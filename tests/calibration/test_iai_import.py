"""Importing iai_kinect2's calibration YAML files (written here with cv2.FileStorage)."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from calibration.errors import CalibrationError
from calibration.iai_import import import_iai_calibration, read_iai_calibration
from calibration.intrinsics import intrinsics_from_payload
from calibration.store import load_calibration

K_COLOR = np.array([[1063.9, 0.0, 951.2], [0.0, 1064.4, 522.8], [0.0, 0.0, 1.0]])
D_COLOR = np.array([[0.0381, -0.0436, 0.0007, -0.0011, 0.0094]])
K_IR = np.array([[366.7, 0.0, 257.3], [0.0, 366.9, 205.1], [0.0, 0.0, 1.0]])
D_IR = np.array([[0.0897, -0.2651, 0.0002, -0.0004, 0.0911]])
ANGLE = np.radians(0.4)
R_POSE = cv2.Rodrigues(np.array([0.0, ANGLE, 0.0]))[0]
T_POSE = np.array([[-0.0521], [0.0003], [0.0011]])
SERIAL = "003726143247"


def _write(path: Path, **nodes: object) -> None:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    for key, value in nodes.items():
        fs.write(key, value)
    fs.release()


def _intrinsics_file(path: Path, k: np.ndarray, d: np.ndarray) -> None:
    projection = np.eye(4)
    projection[:3, :3] = k
    _write(path, cameraMatrix=k, distortionCoefficients=d, rotation=np.eye(3),
           projection=projection)


def write_iai_folder(folder: Path, pose: bool = True, depth: bool = True) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    _intrinsics_file(folder / "calib_color.yaml", K_COLOR, D_COLOR)
    _intrinsics_file(folder / "calib_ir.yaml", K_IR, D_IR)
    if pose:
        e = np.cross(np.eye(3), T_POSE.ravel()) @ R_POSE  # any 3x3 will do for the import
        _write(folder / "calib_pose.yaml", rotation=R_POSE, translation=T_POSE, essential=e,
               fundamental=e * 1e-6)
    if depth:
        _write(folder / "calib_depth.yaml", depthShift=-18.4)
    return folder


def test_full_folder_gives_the_four_payloads(tmp_path: Path) -> None:
    payloads = read_iai_calibration(write_iai_folder(tmp_path / "iai"))
    assert set(payloads) == {"intrinsics_color", "intrinsics_ir", "ir_to_color", "depth_offset"}
    k, d, size = intrinsics_from_payload(payloads["intrinsics_color"])
    np.testing.assert_allclose(k, K_COLOR)
    np.testing.assert_allclose(d, D_COLOR.ravel())
    assert size == (1920, 1080)
    k, d, size = intrinsics_from_payload(payloads["intrinsics_ir"])
    np.testing.assert_allclose(k, K_IR)
    assert size == (512, 424)
    assert payloads["intrinsics_ir"]["source"] == "iai_kinect2"
    assert payloads["intrinsics_ir"]["source_file"].endswith("calib_ir.yaml")
    pose = payloads["ir_to_color"]
    np.testing.assert_allclose(pose["rotation"], R_POSE)
    np.testing.assert_allclose(pose["translation_m"], T_POSE.ravel())
    assert pose["essential"] is not None and len(pose["fundamental"]) == 3
    assert payloads["depth_offset"]["depth_shift_mm"] == pytest.approx(-18.4)


def test_import_stores_each_kind_under_the_serial(tmp_path: Path) -> None:
    root = tmp_path / "calibration"
    saved = import_iai_calibration(root, SERIAL, write_iai_folder(tmp_path / "iai"))
    assert saved["intrinsics_ir"] == root / SERIAL / "intrinsics_ir.json"
    for kind, path in saved.items():
        record = load_calibration(root, SERIAL, kind)
        assert record is not None and record.path == path and path.is_file()
    record = load_calibration(root, SERIAL, "intrinsics_color")
    assert record is not None and record.payload["fx"] == pytest.approx(1063.9)


def test_pose_and_depth_files_are_optional(tmp_path: Path) -> None:
    payloads = read_iai_calibration(write_iai_folder(tmp_path, pose=False, depth=False))
    assert set(payloads) == {"intrinsics_color", "intrinsics_ir"}


def test_files_in_the_old_opencv_header_style_are_read(tmp_path: Path) -> None:
    """iai_kinect2 was built against OpenCV 2/3, whose files start with %YAML:1.0."""
    write_iai_folder(tmp_path, pose=False, depth=False)
    (tmp_path / "calib_depth.yaml").write_text("%YAML:1.0\ndepthShift: 2.1497e+01\n")
    (tmp_path / "calib_pose.yaml").write_text(
        "%YAML:1.0\n"
        "rotation: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        "   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\n"
        "translation: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n"
        "   data: [ -5.2e-02, 1.0e-04, 2.0e-04 ]\n"
    )
    payloads = read_iai_calibration(tmp_path)
    assert payloads["depth_offset"]["depth_shift_mm"] == pytest.approx(21.497)
    assert payloads["ir_to_color"]["translation_m"] == pytest.approx([-0.052, 1e-4, 2e-4])
    assert payloads["ir_to_color"]["essential"] is None


def test_missing_required_file_is_named(tmp_path: Path) -> None:
    write_iai_folder(tmp_path)
    (tmp_path / "calib_ir.yaml").unlink()
    with pytest.raises(CalibrationError, match=r"calib_ir\.yaml is missing"):
        read_iai_calibration(tmp_path)
    with pytest.raises(CalibrationError, match="is not a directory"):
        read_iai_calibration(tmp_path / "nowhere")


def test_unparsable_file_is_named_and_nothing_is_stored(tmp_path: Path) -> None:
    folder = write_iai_folder(tmp_path / "iai")
    (folder / "calib_pose.yaml").write_text("%YAML:1.0\nrotation: !!opencv-matrix\n   rows: 3\n"
                                            "  cols: [\n")
    root = tmp_path / "calibration"
    with pytest.raises(CalibrationError, match=r"calib_pose\.yaml is not a readable"):
        import_iai_calibration(root, SERIAL, folder)
    assert not root.exists()


@pytest.mark.parametrize(("file", "nodes", "message"), [
    ("calib_color.yaml", {"distortionCoefficients": D_COLOR}, "no cameraMatrix"),
    ("calib_ir.yaml", {"cameraMatrix": K_COLOR, "distortionCoefficients": D_IR},
     "another resolution"),
    ("calib_pose.yaml", {"rotation": R_POSE, "translation": T_POSE * 1000}, "millimetres"),
    ("calib_pose.yaml", {"rotation": R_POSE * 2, "translation": T_POSE}, "not a rotation"),
    ("calib_depth.yaml", {"depthShift": "18"}, "no depthShift"),
])
def test_wrong_contents_are_named(
    tmp_path: Path, file: str, nodes: dict[str, object], message: str
) -> None:
    write_iai_folder(tmp_path)
    _write(tmp_path / file, **nodes)
    with pytest.raises(CalibrationError, match=message) as info:
        read_iai_calibration(tmp_path)
    assert file in str(info.value)


def test_rational_distortion_model_is_kept(tmp_path: Path) -> None:
    write_iai_folder(tmp_path, pose=False, depth=False)
    d8 = np.array([[0.04, -0.05, 0.0, 0.0, 0.01, 0.001, -0.002, 0.003]])
    _intrinsics_file(tmp_path / "calib_color.yaml", K_COLOR, d8)
    payload = read_iai_calibration(tmp_path)["intrinsics_color"]
    assert payload["distortion_coefficients"] == pytest.approx(d8.ravel().tolist())
    assert payload["distortion_model"] == "k1,k2,p1,p2,k3,k4,k5,k6"
