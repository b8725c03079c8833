"""The calibration store: one folder per camera serial, one versioned JSON file per kind.

    <root>/<serial>/<kind>.json                  the current calibration of that kind
    <root>/<serial>/<kind>-<YYYYmmddTHHMMSSZ>.json  earlier ones, kept, never overwritten

Every file is {"schema_version", "kind", "serial", "created_utc", "software", "payload"};
the payload's shape belongs to the kind (docs/calibration.md). Writes are atomic.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from calibration.errors import CalibrationError
from fileio.atomic_io import is_temporary, write_bytes_atomic

__all__ = [
    "CALIBRATION_SCHEMA_VERSION",
    "KINDS",
    "CalibrationError",
    "CalibrationRecord",
    "calibration_dir",
    "list_calibrations",
    "load_calibration",
    "save_calibration",
    "scan_calibrations",
]

CALIBRATION_SCHEMA_VERSION = 1
SOFTWARE_NAME = "jujube-station"
KINDS = ("intrinsics_ir", "intrinsics_color", "depth_offset", "ir_to_color", "platform")

log = logging.getLogger(__name__)


def _software_version() -> str:
    """The installed package's version (pyproject.toml), as the station reports it."""
    from importlib import metadata  # only when a calibration is written

    try:
        return metadata.version(SOFTWARE_NAME)
    except metadata.PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"


# A kind names a file and must not contain "-": that separates the history stamp.
_KIND = re.compile(r"[a-z][a-z0-9_]{0,63}")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


@dataclass(frozen=True)
class CalibrationRecord:
    kind: str
    serial: str
    created_utc: str
    software_version: str
    payload: dict
    path: Path


def calibration_dir(root: Path, serial: str) -> Path:
    """root / serial, with anything but letters, digits, ".", "_" and "-" replaced by "_"."""
    text = str(serial).strip()
    safe = _UNSAFE.sub("_", text).strip(".")
    if not safe:
        raise CalibrationError(f"camera serial {serial!r} cannot name a calibration folder")
    return Path(root) / safe


def save_calibration(root: Path, serial: str, kind: str, payload: dict) -> Path:
    """Write root/<serial>/<kind>.json atomically; the previous one goes to history first."""
    _check_kind(kind)
    if not isinstance(payload, dict):
        raise CalibrationError(f"{kind} payload must be a dict, not {type(payload).__name__}")
    directory = calibration_dir(root, serial)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CalibrationError(
            f"cannot create calibration folder {directory}: {exc.strerror}"
        ) from None
    path = directory / f"{kind}.json"
    doc = {
        "schema_version": CALIBRATION_SCHEMA_VERSION,
        "kind": kind,
        "serial": str(serial).strip(),
        "created_utc": _utc_now(),
        "software": {"name": SOFTWARE_NAME, "version": _software_version()},
        "payload": payload,
    }
    try:
        text = json.dumps(doc, indent=2, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"{kind} payload cannot be stored as JSON: {exc}") from None
    try:
        if path.exists():
            _keep_history(path, kind)
        write_bytes_atomic(path, (text + "\n").encode("utf-8"))
    except OSError as exc:
        raise CalibrationError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path


def load_calibration(root: Path, serial: str, kind: str) -> CalibrationRecord | None:
    """The current calibration of that kind, or None when there is none."""
    _check_kind(kind)
    path = calibration_dir(root, serial) / f"{kind}.json"
    if not path.is_file():
        return None
    record = _read(path)
    if record.kind != kind:
        raise CalibrationError(f"{path} holds kind {record.kind!r}, expected {kind!r}")
    if record.serial != str(serial).strip():
        raise CalibrationError(
            f"{path} belongs to camera {record.serial!r}, not {str(serial).strip()!r}"
        )
    return record


def list_calibrations(root: Path) -> list[CalibrationRecord]:
    """Every current calibration under root (history excluded), sorted by serial then kind.
    Damaged files are skipped with a warning; `scan_calibrations` reports them."""
    records, problems = scan_calibrations(root)
    for problem in problems:
        log.warning("%s", problem)
    return records


def scan_calibrations(root: Path) -> tuple[list[CalibrationRecord], list[CalibrationError]]:
    """The current calibrations under root, and one error per damaged file."""
    records: list[CalibrationRecord] = []
    problems: list[CalibrationError] = []
    root = Path(root)
    if not root.is_dir():
        return records, problems
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        for path in sorted(folder.glob("*.json")):
            if is_temporary(path) or not _KIND.fullmatch(path.stem):
                continue  # history files (kind-stamp.json) and half-written ones
            try:
                record = _read(path)
                if record.kind != path.stem:
                    raise CalibrationError(f"{path} holds kind {record.kind!r}")
                if calibration_dir(root, record.serial) != folder:
                    raise CalibrationError(
                        f"{path} belongs to camera {record.serial!r}, not to folder {folder.name}"
                    )
            except CalibrationError as exc:
                problems.append(exc)
                continue
            records.append(record)
    records.sort(key=lambda r: (r.serial, r.kind))
    return records, problems


def _check_kind(kind: str) -> None:
    if not isinstance(kind, str) or not _KIND.fullmatch(kind):
        raise CalibrationError(
            f"calibration kind {kind!r} must be lower-case letters, digits and '_' "
            f"(in use: {', '.join(KINDS)})"
        )


def _utc_now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="milliseconds").replace(
        "+00:00", "Z"
    )


def _compact(created_utc: str) -> str:
    """'2026-12-14T18:30:12.345Z' -> '20261214T183012Z'."""
    when = dt.datetime.fromisoformat(created_utc.replace("Z", "+00:00"))
    return when.astimezone(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")


def _keep_history(path: Path, kind: str) -> None:
    """Copy the current file to <kind>-<its date>.json (or -2, -3... when taken)."""
    data = path.read_bytes()
    try:
        stamp = _compact(_read(path).created_utc)
    except (CalibrationError, ValueError):
        # A damaged file is kept too (it is evidence), dated by its modification time.
        mtime = dt.datetime.fromtimestamp(path.stat().st_mtime, dt.timezone.utc)
        stamp = mtime.strftime("%Y%m%dT%H%M%SZ") + "-damaged"
    for n in range(1, 1000):
        candidate = path.with_name(f"{kind}-{stamp}{'' if n == 1 else f'-{n}'}.json")
        if not candidate.exists():
            write_bytes_atomic(candidate, data)
            return
    raise CalibrationError(f"too many history files for {path}")


_TOP: dict[str, type] = {
    "schema_version": int, "kind": str, "serial": str, "created_utc": str, "software": dict,
    "payload": dict,
}


def _read(path: Path) -> CalibrationRecord:
    try:
        doc: Any = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise CalibrationError(f"cannot read calibration file {path}: {exc.strerror}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CalibrationError(f"calibration file {path} is damaged (not JSON: {exc})") from None
    if not isinstance(doc, dict):
        raise CalibrationError(f"calibration file {path} is damaged (not a JSON object)")
    version = doc.get("schema_version")
    if isinstance(version, int) and version != CALIBRATION_SCHEMA_VERSION:
        newer = " (written by a newer version)" if version > CALIBRATION_SCHEMA_VERSION else ""
        raise CalibrationError(
            f"calibration file {path} has schema_version {version}{newer}; "
            f"this version reads {CALIBRATION_SCHEMA_VERSION}"
        )
    for key, kind in _TOP.items():
        if not isinstance(doc.get(key), kind) or isinstance(doc.get(key), bool):
            raise CalibrationError(
                f"calibration file {path} is damaged ({key} missing or not {kind.__name__})"
            )
    return CalibrationRecord(
        kind=doc["kind"], serial=doc["serial"], created_utc=doc["created_utc"],
        software_version=str(doc["software"].get("version", "")), payload=doc["payload"],
        path=path,
    )
