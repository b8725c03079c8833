"""Writes a capture session: a new directory per scan, frames and an always-valid manifest.

Every file is written atomically and the manifest is rewritten after every view, so a
crash or Ctrl-C at any moment leaves a session that the loader accepts with all the
views captured so far. A session is never overwritten; it can be resumed.
"""

from __future__ import annotations

import contextlib
import copy
import datetime as dt
import json
import os
import shutil
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from drivers.kinect.frames import Burst
from drivers.protocols import DeviceIdentity
from fileio.atomic_io import (
    remove_stale_temporaries,
    write_json_atomic,
)
from station import __version__, frame_codec
from station.burst_checks import CheckResult
from station.burst_store import FIELDS, BurstStore
from station.errors import SessionError, StorageError
from station.session_lock import LOCK_NAME, take_lock
from station.session_manifest import (
    KIND,
    MANIFEST_NAME,
    OUTCOME_KILLED,
    SCHEMA_VERSION,
    STATUS_COMPLETE,
    STATUS_IN_PROGRESS,
    STATUS_INCOMPLETE,
    utc_now,
    view_label,
)

__all__ = ["LOCK_NAME", "SessionWriter", "new_session_dir"]
# Room kept so that, on a disk that has filled up, the manifest can still record how the
# run ended: a manifest is ~10-60 kB; this file is deleted to make room when a save fails.
RESERVE_NAME = ".space-reserve"
RESERVE_BYTES = 512 * 1024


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
        self.repaired = False  # a killed run or a stale status was put right on resume
        self._lock_fd = take_lock(directory)
        # We own the directory now: what a killed writer left half-done goes.
        remove_stale_temporaries(directory)
        self._remove_unnamed_frames()
        self._keep_reserve()

    @classmethod
    def create(
        cls, root: Path, tree_id: int, config: dict[str, Any], planned_angles_deg: list[float],
        simulated: bool, simulation: dict[str, Any] | None = None, purpose: str = "tree",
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
            "purpose": purpose,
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
        try:
            writer = cls(directory, manifest)
            writer.save()
        except BaseException:
            # No session without a manifest: an empty directory would be listed nowhere.
            with contextlib.suppress(UnboundLocalError):
                writer.close()
            shutil.rmtree(directory, ignore_errors=True)
            with contextlib.suppress(OSError):
                directory.parent.rmdir()  # tree-NNNN/ too, when this was its only session
            raise
        return writer

    @classmethod
    def resume(cls, directory: Path) -> SessionWriter:
        from station.session_loader import load_session  # the loader validates

        session = load_session(directory, verify_checksums=True)
        writer = cls(directory, copy.deepcopy(session.manifest))
        runs = writer.manifest["runs"]
        if runs and runs[-1].get("outcome") is None:  # its writer died without a word
            writer.repaired = True
            runs[-1].update(outcome=OUTCOME_KILLED, reason="the station process was killed "
                            "(or lost power) before it could record how the scan ended")
        return writer

    # --- state -----------------------------------------------------------------------
    @property
    def tree_id(self) -> int:
        return int(self.manifest["tree_id"])

    def missing_views(self) -> list[tuple[str, float]]:
        """(label, angle_deg) of planned views without an accepted capture."""
        return self.missing_of(self.manifest)

    @staticmethod
    def missing_of(manifest: dict[str, Any]) -> list[tuple[str, float]]:
        views = manifest["views"]
        return [
            (v["label"], float(v["angle_deg"]))
            for v in manifest["planned_views"]
            if not views.get(v["label"], {}).get("accepted", False)
        ]

    def mark_complete(self) -> None:
        """Every view is in: record it (repairs a session whose writer was killed after
        its last view, which stayed in_progress)."""
        if self.manifest["status"] != STATUS_COMPLETE or self.repaired:
            self.manifest["status"] = STATUS_COMPLETE
            self.repaired = True
            self.save()

    def save(self) -> None:
        try:
            write_json_atomic(self.directory / MANIFEST_NAME, self.manifest)
        except StorageError:
            if not self._release_reserve():
                raise
            write_json_atomic(self.directory / MANIFEST_NAME, self.manifest)

    def _keep_reserve(self) -> None:
        path = self.directory / RESERVE_NAME
        if path.is_file():
            return
        try:
            with open(path, "wb") as fh:
                fh.write(bytes(RESERVE_BYTES))
        except OSError:  # no room even for that: the reserve is a comfort, not a need
            with contextlib.suppress(OSError):
                path.unlink()

    def _release_reserve(self) -> bool:
        try:
            (self.directory / RESERVE_NAME).unlink()
        except OSError:
            return False
        return True

    def named_files(self) -> set[str]:
        """Every frame file the manifest names (earlier attempts included)."""
        names: set[str] = set()
        for view in self.manifest["views"].values():
            attempts = [view, *view.get("earlier_attempts", [])]
            for attempt in attempts:
                for frame in attempt.get("frames", []):
                    for kind in FIELDS:
                        entry = frame.get(kind)
                        if isinstance(entry, dict) and isinstance(entry.get("file"), str):
                            names.add(entry["file"])
        return names

    def _remove_unnamed_frames(self) -> None:
        """Frames of a burst whose record never reached the manifest (a crash or a full
        disk mid-view) are unreachable: they only take space."""
        views = self.directory / "views"
        if not views.is_dir():
            return
        named = self.named_files()
        for path in views.glob("*/a*_f*_*.*"):
            if path.relative_to(self.directory).as_posix() not in named:
                with contextlib.suppress(OSError):
                    path.unlink()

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

    def begin_burst(self, angle_deg: float) -> BurstStore:
        """A store for the next attempt of the view at `angle_deg`: its frames are
        encoded and written as the camera hands them over (station/burst_store.py);
        `write_view(..., store=...)` then records them, or `abandon_burst` drops them."""
        label = view_label(angle_deg)
        return BurstStore(self.directory, label, self._next_attempt(label))

    def abandon_burst(self, store: BurstStore) -> None:
        """A burst that will not be recorded: stop writing it and remove its files."""
        store.abandon()
        self._remove_unnamed_frames()

    def write_view(
        self,
        angle_deg: float,
        commanded_deg: float,
        reported_deg: float,
        burst: Burst,
        checks: list[CheckResult],
        timing_s: dict[str, float],
        store: BurstStore | None = None,
    ) -> dict[str, Any]:
        """Store one burst and its record; the manifest is updated last. With `store`
        (begin_burst) the frames written during the capture are kept; the rest are
        written now.

        Each burst of a view is a new attempt with its own file names, so nothing
        stored is ever overwritten.
        """
        label = view_label(angle_deg)
        started = time.perf_counter()
        if store is None:
            store = self.begin_burst(angle_deg)
        if store.label != label or store.attempt != self._next_attempt(label):
            raise ValueError(f"store for view {store.label} attempt {store.attempt} given "
                             f"for view {label}")
        attempt = store.attempt
        try:
            stored = store.finish(burst)
        except BaseException:
            self.abandon_burst(store)  # this attempt's files: no record names them
            raise
        frames = [{"index": i, "sequence": f.sequence, "timestamp": f.timestamp}
                  for i, f in enumerate(burst.frames)]
        for i, entries in enumerate(stored):
            frames[i].update(entries)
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
        views_before = copy.deepcopy(self.manifest["views"])
        previous = self.manifest["views"].get(label)
        if previous is not None:
            record["earlier_attempts"] = [
                *previous.pop("earlier_attempts", []),
                {k: previous[k] for k in ("attempt", "captured_utc", "checks", "frames")
                 if k in previous},
            ]
        self.manifest["views"][label] = record
        try:
            self.save()
        except BaseException:
            self.manifest["views"] = views_before
            self._remove_unnamed_frames()
            raise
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
