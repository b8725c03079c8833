"""The session manifest: its schema, records and validation (docs/session-format.md)."""

from __future__ import annotations

import datetime as dt
import math
from typing import Any

from station.errors import SessionCorruptError

SCHEMA_VERSION = 1
MANIFEST_NAME = "manifest.json"
GROUND_TRUTH_NAME = "ground_truth.json"
KIND = "jujube-station-session"

STATUS_IN_PROGRESS = "in_progress"
STATUS_COMPLETE = "complete"
STATUS_INCOMPLETE = "incomplete"

OUTCOME_COMPLETE = "complete"
OUTCOME_INTERRUPTED = "interrupted"
OUTCOME_FAILED = "failed"
OUTCOME_KILLED = "killed"  # recorded afterwards: the writer died without ending its run

_REQUIRED_TOP = {
    "schema_version": int,
    "kind": str,
    "tree_id": int,
    "created_utc": str,
    "software": dict,
    "config": dict,
    "planned_views": list,
    "views": dict,
    "runs": list,
    "status": str,
}
_REQUIRED_VIEW = {
    "label": str,
    "angle_deg": (int, float),
    "commanded_angle_deg": (int, float),
    "reported_angle_deg": (int, float),
    "accepted": bool,
    "frames": list,
    "checks": list,
}
FRAME_KINDS = ("color", "depth", "ir")


def utc_now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="milliseconds").replace(
        "+00:00", "Z"
    )


def camera_serial(manifest: dict[str, Any]) -> str | None:
    """The serial of the camera a session's manifest records (None: not recorded)."""
    return (manifest.get("devices") or {}).get("camera", {}).get("serial")


def view_label(angle_deg: float) -> str:
    """Three-digit label of a view angle, as in result names (view_180.ply)."""
    return f"{round(angle_deg) % 360:03d}"


def _require(obj: dict[str, Any], spec: dict[str, Any], where: str, file: str) -> None:
    for key, kind in spec.items():
        if key not in obj:
            raise SessionCorruptError(f"{file}: {where} lacks '{key}'")
        if not isinstance(obj[key], kind) or (isinstance(obj[key], bool) and kind is int):
            raise SessionCorruptError(f"{file}: {where}.{key} has the wrong type")


STATUSES = (STATUS_IN_PROGRESS, STATUS_COMPLETE, STATUS_INCOMPLETE)
_MAX_FRAMES = 1000  # scan.burst_frames is at most 300


def _angle(value: Any, where: str, file: str) -> float:
    """A view angle: a finite number of degrees in [0, 360)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
        math.isfinite(value) and 0.0 <= value < 360.0
    ):
        raise SessionCorruptError(f"{file}: {where} is {value!r}, not an angle in [0, 360)")
    return float(value)


def _finite(value: Any, where: str, file: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SessionCorruptError(f"{file}: {where} is {value!r}, not a finite number")


def _check_frames(frames: list[Any], where: str, file: str) -> None:
    if len(frames) > _MAX_FRAMES:
        raise SessionCorruptError(f"{file}: {where} lists {len(frames)} frames")
    for i, frame in enumerate(frames):
        for kind in FRAME_KINDS:
            entry = frame.get(kind) if isinstance(frame, dict) else None
            if not isinstance(entry, dict) or not {"file", "sha256"} <= entry.keys():
                raise SessionCorruptError(f"{file}: {where}[{i}].{kind} lacks file/sha256")
            name, digest = entry["file"], entry["sha256"]
            if not isinstance(name, str) or not name or not name.isprintable():
                raise SessionCorruptError(f"{file}: {where}[{i}].{kind}.file is not a file name")
            if not isinstance(digest, str) or len(digest) != 64:
                raise SessionCorruptError(f"{file}: {where}[{i}].{kind}.sha256 is not a SHA-256")


def _check_view(label: str, view: Any, file: str) -> None:
    if not isinstance(view, dict):
        raise SessionCorruptError(f"{file}: view {label} is not an object")
    _require(view, _REQUIRED_VIEW, f"views.{label}", file)
    angle = _angle(view["angle_deg"], f"views.{label}.angle_deg", file)
    if view["label"] != label or view_label(angle) != label:
        raise SessionCorruptError(
            f"{file}: views.{label} has label {view['label']!r} and angle {angle:g}°"
        )
    for key in ("commanded_angle_deg", "reported_angle_deg"):
        _finite(view[key], f"views.{label}.{key}", file)
    if view["accepted"] and not view["frames"]:
        raise SessionCorruptError(f"{file}: views.{label} is accepted but lists no frames")
    _check_frames(view["frames"], f"views.{label}.frames", file)
    earlier = view.get("earlier_attempts", [])
    if not isinstance(earlier, list) or not all(isinstance(a, dict) for a in earlier):
        raise SessionCorruptError(f"{file}: views.{label}.earlier_attempts is not a list")


def validate_manifest(data: Any, file: str) -> None:
    """Raise SessionCorruptError naming `file` unless `data` is a valid manifest."""
    if not isinstance(data, dict):
        raise SessionCorruptError(f"{file}: not a JSON object")
    _require(data, {"schema_version": int}, "manifest", file)
    if data["schema_version"] != SCHEMA_VERSION:
        raise SessionCorruptError(
            f"{file}: schema_version {data['schema_version']} is not supported "
            f"(this station reads {SCHEMA_VERSION}); upgrade jujube-station"
        )
    _require(data, _REQUIRED_TOP, "manifest", file)
    if data["kind"] != KIND:
        raise SessionCorruptError(f"{file}: kind is {data['kind']!r}, not a station session")
    if not 0 < data["tree_id"] < 10**6:
        raise SessionCorruptError(f"{file}: tree_id {data['tree_id']} is not a tree id")
    if data["status"] not in STATUSES:
        raise SessionCorruptError(f"{file}: status {data['status']!r} is unknown")
    for key, kind in (("devices", dict), ("camera_params", dict), ("simulation", dict)):
        if data.get(key) is not None and not isinstance(data[key], kind):
            raise SessionCorruptError(f"{file}: {key} has the wrong type")
    planned = data["planned_views"]
    if not planned:
        raise SessionCorruptError(f"{file}: planned_views is empty")
    for i, view in enumerate(planned):
        if not isinstance(view, dict) or not isinstance(view.get("label"), str):
            raise SessionCorruptError(f"{file}: planned_views[{i}] is not a view")
        angle = _angle(view.get("angle_deg"), f"planned_views[{i}].angle_deg", file)
        if view_label(angle) != view["label"]:
            raise SessionCorruptError(f"{file}: planned_views[{i}] label and angle disagree")
    for i, run in enumerate(data["runs"]):
        if not isinstance(run, dict) or not (
            run.get("outcome") is None or isinstance(run.get("outcome"), str)
        ) or not isinstance(run.get("reason", ""), str):
            raise SessionCorruptError(f"{file}: runs[{i}] is not a run record")
    for label, view in data["views"].items():
        if not (len(label) == 3 and label.isdigit() and label.isascii()):
            raise SessionCorruptError(f"{file}: views has a key {label[:20]!r}, not a view label")
        _check_view(label, view, file)
