"""Import the calibration files iai_kinect2's kinect2_calibration writes (OpenCV YAML).

    calib_color.yaml  cameraMatrix, distortionCoefficients, rotation, projection  (required)
    calib_ir.yaml     the same for the IR / depth camera                           (required)
    calib_pose.yaml   rotation, translation, essential, fundamental                (optional)
    calib_depth.yaml  depthShift, millimetres                                      (optional)

iai_kinect2 calibrates on full-resolution (1920x1080) colour and 512x424 IR images,
flipped to the true view like ours; its pose comes from cv2.stereoCalibrate with the IR
points first, so X_color = R @ X_ir + t, with t in the unit of the board size (metres).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from calibration.errors import CalibrationError
from calibration.intrinsics import camera_payload
from calibration.store import save_calibration
from geometry.kinect_params import COLOR_HEIGHT, COLOR_WIDTH, IR_HEIGHT, IR_WIDTH

COLOR_FILE = "calib_color.yaml"
IR_FILE = "calib_ir.yaml"
POSE_FILE = "calib_pose.yaml"
DEPTH_FILE = "calib_depth.yaml"
SOURCE = "iai_kinect2"
MAX_BASELINE_M = 0.5  # the Kinect V2 colour camera sits ~0.052 m from the IR camera
MAX_DEPTH_SHIFT_MM = 200.0  # reported offsets are 13-24 mm


def read_iai_calibration(directory: Path) -> dict[str, dict[str, Any]]:
    """Payloads by store kind: intrinsics_color, intrinsics_ir, and ir_to_color /
    depth_offset when their files are present."""
    directory = Path(directory)
    if not directory.is_dir():
        raise CalibrationError(f"{directory} is not a directory")
    for required in (COLOR_FILE, IR_FILE):
        if not (directory / required).is_file():
            raise CalibrationError(
                f"{directory / required} is missing: an iai_kinect2 folder needs "
                f"{COLOR_FILE} and {IR_FILE}"
            )
    payloads: dict[str, dict[str, Any]] = {
        "intrinsics_color": _read(directory / COLOR_FILE, _intrinsics(COLOR_WIDTH, COLOR_HEIGHT)),
        "intrinsics_ir": _read(directory / IR_FILE, _intrinsics(IR_WIDTH, IR_HEIGHT)),
    }
    if (directory / POSE_FILE).is_file():
        payloads["ir_to_color"] = _read(directory / POSE_FILE, _pose)
    if (directory / DEPTH_FILE).is_file():
        payloads["depth_offset"] = _read(directory / DEPTH_FILE, _depth)
    return payloads


def import_iai_calibration(root: Path, serial: str, directory: Path) -> dict[str, Path]:
    """Read every file first (nothing is stored when one is bad), then store each kind."""
    payloads = read_iai_calibration(directory)
    return {kind: save_calibration(root, serial, kind, p) for kind, p in payloads.items()}


class _File:
    """One opened OpenCV FileStorage; every problem names the file."""

    def __init__(self, path: Path, fs: cv2.FileStorage) -> None:
        self.path, self.fs = path, fs

    def fail(self, what: str) -> CalibrationError:
        return CalibrationError(f"{self.path}: {what}")

    def matrix(self, key: str, shapes: tuple[tuple[int, ...], ...]) -> np.ndarray:
        node = self.fs.getNode(key)
        m = None if node.empty() or node.isNone() else node.mat()
        if m is None:
            raise self.fail(f"no {key} matrix")
        m = np.asarray(m, dtype=float)
        if m.shape not in shapes and m.size not in {int(np.prod(s)) for s in shapes}:
            raise self.fail(f"{key} is {m.shape[0]}x{m.shape[1] if m.ndim > 1 else 1}")
        if not np.all(np.isfinite(m)):
            raise self.fail(f"{key} holds non-finite values")
        return m

    def optional_matrix(self, key: str, shape: tuple[int, ...]) -> list[Any] | None:
        node = self.fs.getNode(key)
        if node.empty() or node.isNone():
            return None
        return self.matrix(key, (shape,)).reshape(shape).tolist()

    def real(self, key: str) -> float:
        node = self.fs.getNode(key)
        if node.empty() or not (node.isReal() or node.isInt()):
            raise self.fail(f"no {key} number")
        value = float(node.real())
        if not np.isfinite(value):
            raise self.fail(f"{key} is not finite")
        return value


def _read(path: Path, parse: Callable[[_File], dict[str, Any]]) -> dict[str, Any]:
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        # OpenCV's Python binding wraps its parse error in a SystemError.
        cause = exc.__cause__ if isinstance(exc.__cause__, cv2.error) else exc
        raise CalibrationError(
            f"{path} is not a readable OpenCV YAML file ({_short(cause)})"
        ) from None
    try:
        if not fs.isOpened():
            raise CalibrationError(f"{path} cannot be opened as an OpenCV YAML file")
        try:
            payload = parse(_File(path, fs))
        except cv2.error as exc:  # a node of the wrong kind (found by tests/fuzz)
            raise CalibrationError(
                f"{path} is not a readable OpenCV YAML file ({_short(exc)})"
            ) from None
    finally:
        fs.release()
    payload.update(source=SOURCE, source_file=str(path))
    return payload


def _short(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
    m = re.search(r"error: \([-\d]+:[^)]*\) (.*)", text)
    return (m.group(1) if m else text)[:160]


def _intrinsics(width: int, height: int) -> Callable[[_File], dict[str, Any]]:
    def parse(f: _File) -> dict[str, Any]:
        k = f.matrix("cameraMatrix", ((3, 3),)).reshape(3, 3)
        d = f.matrix("distortionCoefficients", ((1, 5), (5, 1), (1, 8), (8, 1), (1, 4), (4, 1)))
        if k[0, 0] <= 0 or k[1, 1] <= 0 or not np.allclose(k[2], [0, 0, 1]):
            raise f.fail("cameraMatrix is not a camera matrix (fx, fy > 0, last row 0 0 1)")
        cx, cy = k[0, 2], k[1, 2]
        if not (0.25 * width < cx < 0.75 * width and 0.25 * height < cy < 0.75 * height):
            raise f.fail(
                f"principal point ({cx:.1f}, {cy:.1f}) is far from the centre of a "
                f"{width}x{height} image: were these made at another resolution?"
            )
        extra: dict[str, Any] = {}
        rotation = f.optional_matrix("rotation", (3, 3))
        projection = f.optional_matrix("projection", (4, 4))
        if rotation is not None or projection is not None:
            extra["rectification"] = {"rotation": rotation, "projection": projection}
        return camera_payload(k, d.ravel(), (width, height), **extra)

    return parse


def _pose(f: _File) -> dict[str, Any]:
    r = f.matrix("rotation", ((3, 3),)).reshape(3, 3)
    t = f.matrix("translation", ((3, 1), (1, 3))).ravel()
    if np.abs(r.T @ r - np.eye(3)).max() > 1e-3 or abs(np.linalg.det(r) - 1.0) > 1e-3:
        raise f.fail("rotation is not a rotation matrix")
    if np.linalg.norm(t) > MAX_BASELINE_M:
        raise f.fail(
            f"translation is {np.linalg.norm(t):.3f} long; a Kinect V2's colour camera is "
            f"~0.052 m from its IR camera: was the board size given in millimetres?"
        )
    return {
        "rotation": r.tolist(),
        "translation_m": t.tolist(),
        "convention": "X_color = rotation @ X_ir + translation_m (camera frames, metres)",
        "essential": f.optional_matrix("essential", (3, 3)),
        "fundamental": f.optional_matrix("fundamental", (3, 3)),
    }


def _depth(f: _File) -> dict[str, Any]:
    shift = f.real("depthShift")
    if abs(shift) > MAX_DEPTH_SHIFT_MM:
        raise f.fail(f"depthShift of {shift:.1f} mm is implausible (expected tens of mm)")
    return {
        "depth_shift_mm": shift,
        "convention": "corrected depth = measured depth + depth_shift_mm "
                      "(as iai_kinect2's bridge applies it)",
    }
