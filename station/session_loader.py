"""Reads and validates a capture session; rejects a damaged one naming the file."""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from geometry.kinect_params import CameraParams
from station import frame_codec
from station.errors import SessionCorruptError, SessionError
from station.session_manifest import FRAME_KINDS, MANIFEST_NAME, validate_manifest

_T = TypeVar("_T")
READ_THREADS = 2


@dataclass(frozen=True)
class ViewFrames:
    """The stored burst of one view, decoded."""

    label: str
    angle_deg: float
    depth_mm: np.ndarray  # (F, 424, 512) float32, 0 = no data
    color_bgr: np.ndarray  # (1080, 1920, 3) uint8, the burst's middle frame
    ir: np.ndarray | None  # (F, 424, 512) float32; None when read without IR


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
        if not params or not isinstance(params, dict):
            raise SessionCorruptError(f"{self.directory / MANIFEST_NAME}: no camera parameters")
        try:
            camera = CameraParams.from_dict(params)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise SessionCorruptError(
                f"{self.directory / MANIFEST_NAME}: camera parameters are damaged ({exc})"
            ) from None
        ir, color = camera.ir, camera.color
        values = [*(getattr(ir, f.name) for f in fields(ir)), color.fx, color.fy, color.cx,
                  color.cy, color.shift_d, color.shift_m, *color.mx, *color.my]
        if not all(math.isfinite(v) for v in values) or min(ir.fx, ir.fy, color.fx,
                                                            color.fy) <= 0:
            raise SessionCorruptError(
                f"{self.directory / MANIFEST_NAME}: camera parameters are damaged (a focal "
                "length is not positive or a value is not finite)"
            )
        return camera

    def read_view(self, label: str, ir: bool = True, verify_all: bool = False,
                  threads: int = READ_THREADS) -> ViewFrames:
        """The view's frames decoded. ir=False (processing, which never uses IR) reads
        and checks the IR files (checksum, header) without decoding them: 20 PNG
        decodes fewer for a 10-frame two-view session. verify_all: the colour frames
        that are not decoded are read and checksummed too, so that after
        `load_session(verify_checksums=False)` every file of the view is read and
        checked once (processing) instead of twice. Files are read, checked and decoded
        on `threads` threads (hashing and OpenCV's decoders release the GIL); a damaged
        file is named in the order of the manifest either way."""
        view = self.manifest["views"].get(label)
        if view is None:
            raise SessionError(f"session {self.directory} has no view {label}")
        if not view["frames"]:
            raise SessionCorruptError(
                f"{self.directory / MANIFEST_NAME}: view {label} lists no frames"
            )
        middle = len(view["frames"]) // 2
        decoders: dict[str, Callable[[bytes], Any] | None] = {
            "depth": frame_codec.decode_depth,
            "ir": frame_codec.decode_ir if ir else frame_codec.check_ir,
        }
        jobs = []
        for i, frame in enumerate(view["frames"]):
            for kind in FRAME_KINDS:
                decode = frame_codec.decode_color if (kind == "color" and i == middle) else (
                    decoders.get(kind))
                if decode is not None or verify_all:
                    jobs.append((kind, i, frame[kind], decode))
        with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
            decoded = list(pool.map(lambda job: self._decode(job[2], job[3]), jobs))
        out: dict[str, list[Any]] = {"color": [], "depth": [], "ir": []}
        for (kind, _, _, decode), value in zip(jobs, decoded, strict=True):
            if decode is not None:
                out[kind].append(value)
        return ViewFrames(
            label=label, angle_deg=float(view["angle_deg"]), depth_mm=np.stack(out["depth"]),
            color_bgr=out["color"][0], ir=np.stack(out["ir"]) if ir else None,
        )

    def verify_views(self, labels: list[str]) -> None:
        """Checksums of every frame file of the views `labels` (SessionCorruptError names
        the first bad one)."""
        for label in labels:
            for frame in self.manifest["views"][label]["frames"]:
                for kind in FRAME_KINDS:
                    self._read(frame[kind])

    def _decode(self, entry: dict[str, Any], decode: Callable[[bytes], _T] | None) -> _T | None:
        """`decode` (or check, or with None only verify) the entry's bytes; a damaged
        file is SessionCorruptError."""
        data = self._read(entry)
        if decode is None:
            return None
        try:
            return decode(data)
        except frame_codec.FrameDecodeError as exc:
            raise SessionCorruptError(
                f"frame file {self.directory / entry['file']} is damaged: {exc}"
            ) from None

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
                try:
                    inside = file.resolve().is_relative_to(directory.resolve())
                except (OSError, ValueError):  # a loop of links, a name the OS refuses
                    inside = False
                if not inside:
                    raise SessionCorruptError(f"{path}: view {label} frame {i} points outside")
                try:
                    present = file.is_file()
                except (OSError, ValueError):
                    present = False
                if not present:
                    raise SessionCorruptError(f"frame file {file} is missing (view {label})")
                if verify_checksums:
                    session._read(entry)
    return session
