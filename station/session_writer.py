"""Writes a capture session: a new directory per scan, frames and an always-valid manifest.

Every file is written atomically and the manifest is rewritten after every view, so a
crash or Ctrl-C at any moment leaves a session that the loader accepts with all the
views captured so far. A session is never overwritten; it can be resumed.
"""

from __future__ import annotations

import contextlib
import copy
import datetime as dt
import fcntl
import hashlib
import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path
from typing import Any

from drivers.kinect.frames import Burst
from drivers.protocols import DeviceIdentity
from fileio.atomic_io import write_bytes_atomic, write_json_atomic
from station import __version__, frame_codec
from station.burst_checks import CheckResult
from station.errors import SessionError
from station.session_manifest import (
    KIND,
    MANIFEST_NAME,
    SCHEMA_VERSION,
    STATUS_COMPLETE,
    STATUS_IN_PROGRESS,
    STATUS_INCOMPLETE,
    utc_now,
    view_label,
)

LOCK_NAME = ".session.lock"
_WRITER_THREADS = 2
_FIELDS = {"color": "color_bgr", "depth": "depth_mm", "ir": "ir"}
_ENCODERS = {
    "color": (frame_codec.encode_color, "jpg"),
    "depth": (frame_codec.encode_depth, "png"),
    "ir": (frame_codec.encode_ir, "png"),
}


def new_session_dir(root: Path, tree_id: int, now: dt.datetime | None = None) -> Path:
    """sessions/tree-0012/20261214T183012Z, with -2, -3... if that already exists."""
    now = now or dt.datetime.now(dt.timezone.utc)
    base = root / f"tree-{tree_id:04d}"
    stamp = now.strftime("%Y%m%dT%H%M%SZ")
    for n in range(1, 1000):
        candidate = base / (stamp if n == 1 else f"{stamp}-{n}")
        try:
            candidate.mkdir(parents=True, exist_ok=False)
            return candidate
        except FileExistsError:
            continue
        except OSError as exc:
            raise SessionError(
                f"cannot create session directory {candidate}: {exc.strerror}"
            ) from None
    raise SessionError(f"too many sessions for tree {tree_id} at {stamp} in {base}")


class SessionWriter:
    """The one writer of a session directory (held under an exclusive lock)."""

    def __init__(self, directory: Path, manifest: dict[str, Any]) -> None:
        self.directory = directory
        self.manifest = manifest
        self._lock_fd = self._take_lock(directory)

    @staticmethod
    def _take_lock(directory: Path) -> int:
        fd = os.open(directory / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise SessionError(
                f"session {directory} is being written by another station process"
            ) from None
        return fd

    @classmethod
    def create(
        cls, root: Path, tree_id: int, config: dict[str, Any], planned_angles_deg: list[float],
        simulated: bool, simulation: dict[str, Any] | None = None,
    ) -> SessionWriter:
        directory = new_session_dir(root, tree_id)
        manifest: dict[str, Any] = {
            "schema_version": SCHEMA_VERSION,
            "kind": KIND,
            "tree_id": tree_id,
            "session_id": directory.name,
            "created_utc": utc_now(),
            "software": {"name": "jujube-station", "version": __version__},
            "simulated": simulated,
            "config": copy.deepcopy(config),
            "frame_format": {
                "depth": "png16",
                "depth_counts_per_mm": frame_codec.DEPTH_COUNTS_PER_MM,
                "ir": "png16",
                "color": "jpeg",
                "jpeg_quality": frame_codec.JPEG_QUALITY,
            },
            "planned_views": [
                {"label": view_label(a), "angle_deg": float(a)} for a in planned_angles_deg
            ],
            "devices": {},
            "camera_params": None,
            "views": {},
            "runs": [],
            "status": STATUS_IN_PROGRESS,
        }
        if simulation is not None:
            manifest["simulation"] = copy.deepcopy(simulation)
        writer = cls(directory, manifest)
        writer.save()
        return writer

    @classmethod
    def resume(cls, directory: Path) -> SessionWriter:
        from station.session_loader import load_session  # the loader validates

        session = load_session(directory, verify_checksums=True)
        return cls(directory, copy.deepcopy(session.manifest))

    # --- state -----------------------------------------------------------------------
    @property
    def tree_id(self) -> int:
        return int(self.manifest["tree_id"])

    def missing_views(self) -> list[tuple[str, float]]:
        """(label, angle_deg) of planned views without an accepted capture."""
        views = self.manifest["views"]
        return [
            (v["label"], float(v["angle_deg"]))
            for v in self.manifest["planned_views"]
            if not views.get(v["label"], {}).get("accepted", False)
        ]

    def save(self) -> None:
        write_json_atomic(self.directory / MANIFEST_NAME, self.manifest)

    # --- records ---------------------------------------------------------------------
    def begin_run(self, resumed: bool) -> None:
        self.manifest["runs"].append(
            {"started_utc": utc_now(), "resumed": resumed, "outcome": None, "reason": ""}
        )
        self.manifest["status"] = STATUS_IN_PROGRESS
        self.save()

    def set_devices(
        self, camera: DeviceIdentity, platform: DeviceIdentity, camera_params: dict[str, Any]
    ) -> None:
        devices = {"camera": asdict(camera), "platform": asdict(platform)}
        previous = self.manifest.get("devices") or {}
        if previous and previous.get("camera", {}).get("serial") not in (None, camera.serial):
            # A resumed scan on another camera: keep the first identity, note the change.
            devices["camera_on_resume"] = devices.pop("camera")
            devices["camera"] = previous["camera"]
        self.manifest["devices"] = devices
        if self.manifest.get("camera_params") is None:
            self.manifest["camera_params"] = camera_params
        self.save()

    def write_view(
        self,
        angle_deg: float,
        commanded_deg: float,
        reported_deg: float,
        burst: Burst,
        checks: list[CheckResult],
        timing_s: dict[str, float],
    ) -> dict[str, Any]:
        """Store one burst and its record; the manifest is updated last.

        Each burst of a view is a new attempt with its own file names, so nothing
        stored is ever overwritten.
        """
        label = view_label(angle_deg)
        attempt = self._next_attempt(label)
        view_dir = self.directory / "views" / label
        view_dir.mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()

        def store(i: int, kind: str) -> tuple[int, str, dict[str, Any]]:
            frame = burst.frames[i]
            encode, ext = _ENCODERS[kind]
            data = encode(getattr(frame, _FIELDS[kind]))
            name = f"a{attempt}_f{i:02d}_{kind}.{ext}"
            write_bytes_atomic(view_dir / name, data)
            return i, kind, {"file": f"views/{label}/{name}",
                             "sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}

        # Encoding (OpenCV) and hashing release the GIL: two threads halve the time.
        jobs = [(i, kind) for i in range(len(burst.frames)) for kind in _FIELDS]
        with ThreadPoolExecutor(max_workers=_WRITER_THREADS) as pool:
            stored = list(pool.map(lambda job: store(*job), jobs))
        frames = [{"index": i, "sequence": f.sequence, "timestamp": f.timestamp}
                  for i, f in enumerate(burst.frames)]
        for i, kind, entry in stored:
            frames[i][kind] = entry
        timing_s = {**timing_s, "write": time.perf_counter() - started}
        accepted = all(c.passed for c in checks)
        record: dict[str, Any] = {
            "label": label,
            "angle_deg": float(angle_deg),
            "commanded_angle_deg": float(commanded_deg),
            "reported_angle_deg": float(reported_deg),
            "captured_utc": utc_now(),
            "attempt": attempt,
            "accepted": accepted,
            "frames": frames,
            "checks": [c.to_dict() for c in checks],
            "timing_s": {k: round(v, 4) for k, v in timing_s.items()},
        }
        previous = self.manifest["views"].get(label)
        if previous is not None:
            record["earlier_attempts"] = [
                *previous.pop("earlier_attempts", []),
                {k: previous[k] for k in ("attempt", "captured_utc", "checks", "frames")
                 if k in previous},
            ]
        self.manifest["views"][label] = record
        self.save()
        return record

    def _next_attempt(self, label: str) -> int:
        view = self.manifest["views"].get(label)
        if view is None:
            return 1
        earlier = [a.get("attempt", 0) for a in view.get("earlier_attempts", [])]
        return max([view.get("attempt", 0), *earlier]) + 1

    def write_json(self, name: str, obj: Any) -> None:
        """An extra JSON document in the session (e.g. the simulator's ground truth)."""
        json.dumps(obj)  # fail before touching the disk if it is not serialisable
        write_json_atomic(self.directory / name, obj)

    def end_run(self, outcome: str, reason: str) -> None:
        run = self.manifest["runs"][-1]
        run.update(ended_utc=utc_now(), outcome=outcome, reason=reason)
        complete = not self.missing_views()
        self.manifest["status"] = STATUS_COMPLETE if complete else STATUS_INCOMPLETE
        self.save()

    def close(self) -> None:
        if self._lock_fd >= 0:
            with contextlib.suppress(OSError):
                os.close(self._lock_fd)
            self._lock_fd = -1
