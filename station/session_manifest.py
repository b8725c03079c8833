"""The session manifest: its schema, records and validation (docs/session-format.md)."""

from __future__ import annotations

import datetime as dt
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


def view_label(angle_deg: float) -> str:
    """Three-digit label of a view angle, as in result names (view_180.ply)."""
    return f"{round(angle_deg) % 360:03d}"


def _require(obj: dict[str, Any], spec: dict[str, Any], where: str, file: str) -> None:
    for key, kind in spec.items():
        if key not in obj:
            raise SessionCorruptError(f"{file}: {where} lacks '{key}'")
        if not isinstance(obj[key], kind) or (isinstance(obj[key], bool) and kind is int):
            raise SessionCorruptError(f"{file}: {where}.{key} has the wrong type")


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
    for label, view in data["views"].items():
        if not isinstance(view, dict):
            raise SessionCorruptError(f"{file}: view {label} is not an object")
        _require(view, _REQUIRED_VIEW, f"views.{label}", file)
        for i, frame in enumerate(view["frames"]):
            for kind in FRAME_KINDS:
                entry = frame.get(kind) if isinstance(frame, dict) else None
                if not isinstance(entry, dict) or not {"file", "sha256"} <= entry.keys():
                    raise SessionCorruptError(
                        f"{file}: views.{label}.frames[{i}].{kind} lacks file/sha256"
                    )
