"""Reads and validates a capture session; rejects a damaged one naming the file."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from geometry.kinect_params import CameraParams
from station import frame_codec
from station.errors import SessionCorruptError, SessionError
from station.session_manifest import FRAME_KINDS, MANIFEST_NAME, validate_manifest


@dataclass(frozen=True)
class ViewFrames:
    """The stored burst of one view, decoded."""

    label: str
    angle_deg: float
    depth_mm: np.ndarray  # (F, 424, 512) float32, 0 = no data
    color_bgr: np.ndarray  # (1080, 1920, 3) uint8, the burst's middle frame
    ir: np.ndarray  # (F, 424, 512) float32


@dataclass(frozen=True)
class Session:
    directory: Path
    manifest: dict[str, Any]

    @property
    def tree_id(self) -> int:
        return int(self.manifest["tree_id"])

    @property
    def status(self) -> str:
        return str(self.manifest["status"])

    @property
    def accepted_views(self) -> list[str]:
        return [lbl for lbl, v in self.manifest["views"].items() if v["accepted"]]

    def camera_params(self) -> CameraParams:
        params = self.manifest.get("camera_params")
        if not params:
            raise SessionCorruptError(f"{self.directory / MANIFEST_NAME}: no camera parameters")
        try:
            return CameraParams.from_dict(params)
        except (KeyError, TypeError, ValueError) as exc:
            raise SessionCorruptError(
                f"{self.directory / MANIFEST_NAME}: camera parameters are damaged ({exc})"
            ) from None

    def read_view(self, label: str) -> ViewFrames:
        view = self.manifest["views"].get(label)
        if view is None:
            raise SessionError(f"session {self.directory} has no view {label}")
        depth, ir = [], []
        for frame in view["frames"]:
            depth.append(frame_codec.decode_depth(self._read(frame["depth"])))
            ir.append(frame_codec.decode_ir(self._read(frame["ir"])))
        middle = view["frames"][len(view["frames"]) // 2]
        color = frame_codec.decode_color(self._read(middle["color"]))
        return ViewFrames(
            label=label, angle_deg=float(view["angle_deg"]), depth_mm=np.stack(depth),
            color_bgr=color, ir=np.stack(ir),
        )

    def _read(self, entry: dict[str, Any]) -> bytes:
        path = self.directory / entry["file"]
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise SessionCorruptError(f"frame file {path} cannot be read: {exc.strerror}") from None
        if hashlib.sha256(data).hexdigest() != entry["sha256"]:
            raise SessionCorruptError(f"frame file {path} is damaged (checksum mismatch)")
        return data


def load_session(directory: Path, verify_checksums: bool = True) -> Session:
    """Load and validate `directory`; SessionCorruptError names the first bad file."""
    directory = Path(directory)
    if not directory.is_dir():
        raise SessionError(f"session directory {directory} does not exist")
    path = directory / MANIFEST_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SessionCorruptError(f"{path} is missing: not a session directory") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SessionCorruptError(f"{path} is damaged: {exc}") from None
    validate_manifest(data, str(path))
    session = Session(directory=directory, manifest=data)
    for label, view in data["views"].items():
        for i, frame in enumerate(view["frames"]):
            for kind in FRAME_KINDS:
                entry = frame[kind]
                file = directory / entry["file"]
                if not file.resolve().is_relative_to(directory.resolve()):
                    raise SessionCorruptError(f"{path}: view {label} frame {i} points outside")
                if not file.is_file():
                    raise SessionCorruptError(f"frame file {file} is missing (view {label})")
                if verify_checksums:
                    session._read(entry)
    return session
